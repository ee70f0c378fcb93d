"""Put the repository root on sys.path so tests import ``fibercloth_addon`` and
``fibercloth_dev`` from the tree, and this folder for the tests' ``support`` helpers."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for folder in (ROOT, ROOT / "blender_tests"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))


def pytest_sessionfinish(session, exitstatus):
    session.config.fibercloth_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    """On the bpy 4.2 wheel, leave after the report without interpreter shutdown,
    which crashes there (``blender.compat.crashes_at_exit``) and would replace the
    suite's exit status with SIGSEGV."""
    if "bpy" not in sys.modules:
        return
    from fibercloth_addon.blender.compat import crashes_at_exit, exit_process

    if crashes_at_exit():
        exit_process(getattr(config, "fibercloth_exitstatus", 1))
