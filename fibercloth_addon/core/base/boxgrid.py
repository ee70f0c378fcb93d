"""A uniform grid over axis-aligned boxes (no bpy): for each query point, the boxes
whose cell it falls in, so exact tests run on a few candidates instead of all boxes.
Used by the mesh surface (triangles' UV boxes) and the reference renderer (fiber
segments' boxes)."""

from __future__ import annotations

import numpy as np


def ranges(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """The indices start[i], ..., start[i] + count[i] - 1 of every i, concatenated."""
    offsets = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    return np.repeat(start, count) + offsets


EDGE = 1e-9  # cells: a box this near a cell boundary stays out of the cell beyond it
# Grids of at most this many cells keep each cell's first entry in a dense table (8 bytes
# a cell), so a query reads its cell's boxes without a binary search.
DENSE_CELLS = 1 << 23


class BoxGrid:
    """Boxes ``low``..``high`` (N, D) listed in every cell (size ``cell``, a number or
    one per axis) their extent overlaps."""

    def __init__(self, low: np.ndarray, high: np.ndarray, cell) -> None:
        low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
        self.cell = np.broadcast_to(np.asarray(cell, np.float64), low.shape[1:]).copy()
        self.origin = low.min(axis=0)
        first = np.floor((low - self.origin) / self.cell + EDGE).astype(np.int64)
        # A box starting or ending on a cell boundary stays out of the cell beyond it
        # (aligned boxes, e.g. a regular UV grid, would otherwise be in 2^D cells each).
        last = np.maximum(
            first, np.ceil((high - self.origin) / self.cell - EDGE).astype(np.int64) - 1
        )
        self.dims = last.max(axis=0) + 1
        self.high = high.max(axis=0)
        span = last - first + 1
        count = span.prod(axis=1)
        owner = np.repeat(np.arange(len(low)), count)
        rest = ranges(np.zeros(len(low), np.int64), count)  # index within the box's cells
        cells = first[owner].copy()
        for axis in range(low.shape[1]):
            cells[:, axis] += rest % span[owner, axis]
            rest = rest // span[owner, axis]
        ids = np.ravel_multi_index(cells.T, self.dims)
        order = np.argsort(ids, kind="stable")
        self.ids, self.boxes = ids[order], owner[order]
        size = int(np.prod(self.dims))
        self.first = (
            np.searchsorted(self.ids, np.arange(size + 1), "left") if size <= DENSE_CELLS else None
        )

    def candidates(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point index, box index) pairs: every box listed in each point's cell
        (points outside the boxes' bounds have none; those on the far bound count in
        the last cell)."""
        points = np.asarray(points, np.float64)
        c = np.floor((points - self.origin) / self.cell).astype(np.int64)
        inside = np.all((points >= self.origin) & (points <= self.high), axis=1)
        ids = np.ravel_multi_index(np.clip(c, 0, self.dims - 1).T, self.dims)
        if self.first is not None:
            start = self.first[ids]
            count = np.where(inside, self.first[ids + 1] - start, 0)
        else:
            start = np.searchsorted(self.ids, ids, "left")
            count = np.where(inside, np.searchsorted(self.ids, ids, "right") - start, 0)
        return np.repeat(np.arange(len(c)), count), self.boxes[ranges(start, count)]
