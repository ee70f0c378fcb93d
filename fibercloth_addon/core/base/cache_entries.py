"""Cache entries that must not be used: the error a reader raises, and the warning and
removal that make the caller rebuild the entry (no bpy)."""

from __future__ import annotations

import warnings
from pathlib import Path


class CorruptEntry(Exception):
    """A cache entry that exists but must not be used (unreadable, altered, foreign)."""


def discard_entry(path: Path, reason: str) -> None:
    """Report a cache entry that cannot be used and remove it (it will be rebuilt)."""
    warnings.warn(f"FiberCloth cache: {reason}; rebuilding it", CacheWarning, stacklevel=3)
    try:
        path.unlink()
    except OSError:
        pass


class CacheWarning(UserWarning):
    """A cache entry was corrupt or foreign and is being rebuilt."""
