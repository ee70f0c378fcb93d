"""Build the extension zip with Blender's tool, install it into a temporary user
resource folder in a fresh process, run an operator and disable it."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

from fibercloth_dev.extension_zip import build

ROOT = Path(__file__).resolve().parents[2]


def test_zip_builds_installs_runs_and_disables(tmp_path):
    zip_path = build(tmp_path / "dist")
    assert zip_path.name == "fibercloth-0.1.0.zip"
    names = zipfile.ZipFile(zip_path).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "presets/silk_thread_orange.json" in names and "shaders/gamma_volume.osl" in names
    assert not any("__pycache__" in n for n in names)

    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    done = subprocess.run(
        [sys.executable, str(Path(__file__).with_name("extension_roundtrip.py")), str(zip_path)],
        env=env,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["enabled"]
    assert result["module_file"].startswith(str(tmp_path / "user"))
    assert result["operator"] == ["FINISHED"]
    assert result["curves"] == [270]  # default yarn: 3 plies x 90 fibers
    assert result["panel_registered"]
    # A new user's path: the cache lives in the extension's user folder, a bundled
    # preset (shipped inside the zip) applies, and the swatch builds from it.
    assert result["cache"].startswith(str(tmp_path / "user"))
    assert result["quality_from_preferences"] == "default"  # the add-on preference applies
    assert result["preset"] == ["FINISHED"] and result["swatch"] == ["FINISHED"]
    assert result["swatch_objects"] == ["FiberSwatch_warp", "FiberSwatch_weft"]
    assert result["disabled"] and result["operator_gone"] and result["settings_gone"]
