# FiberCloth: `make demo` renders the draped demo cloth, `make test` runs the whole suite
# (lint first). Both create the virtual environment first if it is missing; set
# FIBERCLOTH_VENV (or VENV) to keep it elsewhere, PYTHON to build it from another python3.11.
VENV ?= $(or $(FIBERCLOTH_VENV),.venv)
export FIBERCLOTH_VENV := $(VENV)
PY := $(VENV)/bin/python
DEMO_OUT ?= out/drape.png

.PHONY: env demo test lint zip
env:
	@bash scripts/setup_env.sh

demo: env
	$(PY) scripts/demo.py --output $(DEMO_OUT)

lint: env
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: lint
	$(PY) -m pytest blender_tests -q

zip: env
	$(PY) scripts/build_extension.py
