"""Level codes of level of detail (no bpy): every fiber, thinned fiber curves, volume
levels j >= 0, off screen and off the mesh."""

from __future__ import annotations

import math

EVERY_FIBER, OFFSCREEN, OFF_MESH = -1, -100, -101  # thinned curves: EVERY_FIBER - k (curve_level)
LOD_VERSION = 4  # part of the level VDBs' content keys: bump when what a level holds changes
OFFSCREEN_CHOICES = ("volume", "drop")


def curve_level(stride: int) -> int:
    """Level code of fiber curves keeping every ``stride``-th fiber (a power of 2;
    ``EVERY_FIBER`` for 1)."""
    return EVERY_FIBER - int(round(math.log2(stride)))


def is_curves(level: int) -> bool:
    """Whether ``level`` is built as fiber curves (every fiber or a thinned level)."""
    return OFFSCREEN < level <= EVERY_FIBER


def curve_stride(level: int) -> int:
    """Every how many fibers a curve ``level`` keeps."""
    return 2 ** (EVERY_FIBER - level)


def level_name(level: int) -> str:
    """'fibers 1/m' for a thinned curve level, 'volume j' for a volume level."""
    return f"fibers 1/{curve_stride(level)}" if is_curves(level) else f"volume {level}"
