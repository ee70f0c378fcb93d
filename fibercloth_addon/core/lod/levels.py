"""Level codes of level of detail (no bpy): every fiber, thinned fiber curves, volume
levels j >= 0, off screen and off the mesh. Codes are ints (a tile plan is a grid of
them); what a code means is asked of the predicates here, never of its value."""

from __future__ import annotations

import math

import numpy as np

EVERY_FIBER, OFFSCREEN, OFF_MESH = -1, -100, -101  # thinned curves: EVERY_FIBER - k (curve_level)
LOD_VERSION = 9  # part of the level VDBs' content keys: bump when what a level holds changes
OFFSCREEN_CHOICES = ("volume", "drop")
VOLUME_RANK = 1000  # detail_rank of volume level 0: past every thinned curve level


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


def is_built(level: int) -> bool:
    """Whether ``level`` is built at all (fiber curves or a volume, not off screen or
    off the mesh)."""
    return level not in (OFFSCREEN, OFF_MESH)


def is_volume(level: int) -> bool:
    """Whether ``level`` is a volume level j >= 0."""
    return level >= 0


def level_name(level: int) -> str:
    """'fibers', 'fibers 1/m' for a thinned curve level, 'volume j' for a volume level,
    'offscreen' or 'off mesh'."""
    if level in (EVERY_FIBER, OFFSCREEN, OFF_MESH):
        return {EVERY_FIBER: "fibers", OFFSCREEN: "offscreen", OFF_MESH: "off mesh"}[level]
    return f"fibers 1/{curve_stride(level)}" if is_curves(level) else f"volume {level}"


def detail_rank(levels: np.ndarray) -> np.ndarray:
    """Each level code's place from the most detail (0: every fiber) to the least:
    thinned curves by their stride, then volume levels from the finest, off screen
    (dropped), off the mesh - so the finest of several plans is the least rank."""
    levels = np.asarray(levels)
    return np.select(
        [levels == OFF_MESH, levels == OFFSCREEN, levels >= 0],
        [2 * VOLUME_RANK, 2 * VOLUME_RANK - 1, VOLUME_RANK + levels],
        EVERY_FIBER - levels,
    )


def finest_levels(plans: "list[np.ndarray]") -> np.ndarray:
    """Per tile, the level of most detail any of ``plans`` (level grids of one shape,
    e.g. one per frame of a shot) asks for."""
    stack = np.stack([np.asarray(p) for p in plans])
    return np.take_along_axis(stack, detail_rank(stack).argmin(axis=0)[None], axis=0)[0]
