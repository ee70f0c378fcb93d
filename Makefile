# FiberCloth: `make demo` renders the draped demo cloth, `make test` runs the whole suite
# (lint first), `make test-lts` runs it again on bpy 4.2 and 4.5 (the version matrix).
# They create the virtual environment first if it is missing; set FIBERCLOTH_VENV (or
# VENV) to keep it elsewhere, PYTHON to build it from another python3.11.
VENV ?= $(or $(FIBERCLOTH_VENV),.venv)
export FIBERCLOTH_VENV := $(VENV)
PY := $(VENV)/bin/python
DEMO_OUT ?= out/drape.png

LTS ?= 4.2.23,4.5.15
# test processes: one per core (pytest-xdist); a test file stays on one worker (its module
# fixtures built once; --dist loadgroup left one of two workers idle here)
WORKERS ?= auto

.PHONY: env demo test test-lts lint zip bytecode
env:
	@bash scripts/setup_env.sh

# Byte-compile the tree once: where PYTHONDONTWRITEBYTECODE is set (these machines) every
# process a test starts would compile the add-on from source (0.2 s of a 1 s CLI run).
bytecode: env
	$(PY) -m compileall -q fibercloth_addon fibercloth_dev scripts blender_tests

demo: env
	$(PY) scripts/demo.py --output $(DEMO_OUT)

lint: env
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: lint bytecode
	$(PY) -m pytest blender_tests -q -n $(WORKERS) --dist worksteal --durations=10

# The Blender tests on the LTS lines too (one environment per pinned bpy; see the
# README's table). Core and dev tests import no bpy: `make test` runs them once.
test-lts: bytecode
	$(PY) scripts/version_matrix.py --versions $(LTS) --tests blender_tests/blender --workers $(WORKERS)

zip: env
	$(PY) scripts/build_extension.py
