"""The headless CLI run as a TD runs it: a fresh process per command."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "scripts" / "fibercloth_cli.py"


def run_cli(*args, cwd, env=None):
    return subprocess.run(
        [sys.executable, str(CLI), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )


def build_on_saved_mesh(tmp_path, scene: str, mesh: str, *options) -> Path:
    """Save a .blend made by the python ``scene`` (statements after a factory reset),
    run ``build --input it --mesh mesh *options``; returns the written .blend."""
    garment = tmp_path / "garment.blend"
    script = (
        "import bpy, math; bpy.ops.wm.read_factory_settings(use_empty=True);"
        f"{scene}; bpy.ops.wm.save_as_mainfile(filepath={str(garment)!r})"
    )
    made = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert made.returncode == 0, made.stderr[-1500:]
    out = tmp_path / "shot" / "woven.blend"
    done = run_cli(
        "build", *options, "--input", garment, "--mesh", mesh, "--output", out, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return out


def read_back(out: Path, expression: str) -> str:
    """The last line ``expression`` prints in a process that opened ``out``."""
    check = f"import bpy, json; bpy.ops.wm.open_mainfile(filepath={str(out)!r}); {expression}"
    read = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True)
    return read.stdout.strip().splitlines()[-1]
