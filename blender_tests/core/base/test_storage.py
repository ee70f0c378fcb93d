"""Atomic writes: what replaces a file is whole, and readable as a plain write's would be."""

import os
import stat

import pytest

from fibercloth_addon.core.base.storage import atomic_write_path, current_umask


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_written_files_get_the_umasks_mode_not_mkstemps(tmp_path, mask):
    """A farm worker running as another user must read what a build wrote: the mode is
    0666 less the umask, as ``open`` would make it (mkstemp alone gives 0600)."""
    previous = os.umask(mask)
    try:
        assert current_umask() == mask
        path = atomic_write_path(tmp_path / "out.bin", lambda tmp: tmp.write_bytes(b"x"))
        plain = tmp_path / "plain.bin"
        plain.write_bytes(b"x")
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
