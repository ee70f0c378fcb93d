"""Put the repository root on sys.path so tests import ``fibercloth_addon`` and
``fibercloth_dev`` from the tree, and this folder for the tests' ``support`` helpers;
give the suite one cache of its own.

The suite's cache (``$FIBERCLOTH_CACHE`` for every test and every process a test starts,
unless a test sets its own) is ``$FIBERCLOTH_TEST_CACHE`` when that is set - CI shares
one across its Blender lines - else a folder made for this run and removed after it.
Cache entries are keyed by their whole content, so tests that share one get what they
would have computed; a test about the cache itself (a hit, a miss, a corrupt entry, the
files it writes) sets a folder of its own. The user's cache is never touched."""

import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for folder in (ROOT, ROOT / "blender_tests"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

TEST_CACHE_ENV = "FIBERCLOTH_TEST_CACHE"


def pytest_configure(config):
    """Point $FIBERCLOTH_CACHE at the suite's cache (made here by the main process when
    none is named; parallel workers inherit its name)."""
    if not os.environ.get(TEST_CACHE_ENV):
        os.environ[TEST_CACHE_ENV] = tempfile.mkdtemp(prefix="fibercloth-test-cache-")
        config.fibercloth_made_cache = os.environ[TEST_CACHE_ENV]
    os.environ["FIBERCLOTH_CACHE"] = os.environ[TEST_CACHE_ENV]


def pytest_sessionfinish(session, exitstatus):
    session.config.fibercloth_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    """Remove a cache this process made; on the bpy 4.2 wheel, leave after the report
    without interpreter shutdown, which crashes there (``blender.compat.crashes_at_exit``)
    and would replace the suite's exit status with SIGSEGV."""
    made = getattr(config, "fibercloth_made_cache", None)
    if made:
        shutil.rmtree(made, ignore_errors=True)
    if "bpy" not in sys.modules:
        return
    from fibercloth_addon.blender.compat import crashes_at_exit, exit_process

    if crashes_at_exit():
        exit_process(getattr(config, "fibercloth_exitstatus", 1))
