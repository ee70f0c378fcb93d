"""The extension zip, built and validated with Blender's own extension tool.

The manifest and the preset library live at the repository root; the zip needs them
inside the package (beside ``__init__.py``), so the package is staged with them in a
temporary folder and
``bl_pkg/cli/blender_ext.py build`` + ``validate`` (shipped in the bpy wheel) run there.

``scripts/build_extension.py`` (``make zip``) runs it.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fibercloth_addon"
MANIFEST = ROOT / "blender_manifest.toml"


def blender_ext_tool() -> Path:
    """Path of ``blender_ext.py`` inside the installed bpy wheel."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("bpy is not installed: run `make env` first")
    tools = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not tools:
        raise SystemExit(f"blender_ext.py not found under {Path(spec.origin).parent}")
    return tools[-1]


def _run(args: list[str]) -> str:
    done = subprocess.run(
        [sys.executable, str(blender_ext_tool()), *args], capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"blender_ext {args[0]} failed:\n{done.stdout}{done.stderr}")
    return done.stdout.strip()


def build(output_dir: Path) -> Path:
    """Stage, build and validate the extension zip; return its path."""
    version = tomllib.loads(MANIFEST.read_text())["version"]
    output_dir.mkdir(parents=True, exist_ok=True)
    target = output_dir / f"fibercloth-{version}.zip"
    with tempfile.TemporaryDirectory(prefix="fibercloth-stage-") as stage_root:
        stage = Path(stage_root) / "fibercloth"
        shutil.copytree(PACKAGE, stage, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        shutil.copy2(MANIFEST, stage / "blender_manifest.toml")
        shutil.copytree(ROOT / "presets", stage / "presets")  # the bundled preset library
        _run(["validate", str(stage)])
        _run(["build", "--source-dir", str(stage), "--output-filepath", str(target)])
    _run(["validate", str(target)])
    return target
