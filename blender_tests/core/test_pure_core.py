"""The core must import without bpy (checked in a clean interpreter)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_core_imports_no_bpy():
    code = (
        "import sys, pkgutil, importlib, fibercloth_addon.core as c\n"
        "for m in pkgutil.iter_modules(c.__path__):\n"
        "    importlib.import_module('fibercloth_addon.core.' + m.name)\n"
        "import fibercloth_addon\n"
        "assert 'bpy' not in sys.modules, 'bpy imported'\n"
        "print(len(list(pkgutil.iter_modules(c.__path__))))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) >= 7
