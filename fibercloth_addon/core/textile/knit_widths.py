"""A knitted yarn's width in the fabric plane (no bpy): wide where nothing presses it,
narrowed where a neighbouring yarn lies beside it in the same layer.

A knitting yarn is bulky: its fibers pack loosely where the yarn is free and closer
where loops press it, so in a relaxed jersey face two legs fill a wale (the yarn about
half a wale wide) where the same fibers packed hard would be a third of that. The loop's
centreline is relaxed for the hard diameter d (``knit.Knit._relax``: the knit's
packing, its densities and jamming unchanged); here each centreline point gets an
elliptical section of height d (across the fabric) and half-width a in the fabric
plane, between d / 2 and the free half-width a_free = (d / 2) p / p_free (the section's
area at the free packing p_free, ``FREE_PACKING``: the fibers spread to it where the
loop leaves room).

The room at a point p comes from every other yarn near it: a neighbour at offset v,
v_xy in the plane and v_z along the normal, lies in p's layer when |v_z| < d_s, the hard
diameter as squeezed at a contact (``CONTACT_SQUEEZE``: the relaxation lets yarns come
that close). Two sections side by side, ellipses of half-axes (a_p, d_s / 2) and (a_q,
d_s / 2), do not overlap when (|v_xy| / (a_p + a_q))^2 + (v_z / d_s)^2 >= 1 (their
Minkowski sum lies inside the ellipse of summed half-axes, by the triangle inequality of
its support function), and each takes half: a_p <= |v_xy| / (2 sqrt(1 - (v_z / d_s)^2)),
over the nearest point of each neighbouring segment. In the plane the bound is that of
two strips round the centrelines - a_p + a_q <= |p - q| for every pair of points keeps
them apart - and a yarn that crosses over or under p (an interlock, |v| >= d_s by the
relaxation) leaves p at least d_s / 2.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..base.boxgrid import BoxGrid
from .paths import arc_lengths

# The packing a knitting yarn's fibers keep where nothing presses them: bulky, about
# 0.25 (woollen and lofty worsted knitting yarns; the hard yarn of the loop model packs
# 0.6). It makes the free yarn 2.4 x as wide as it is thick at the default packing.
FREE_PACKING = 0.25
PAIR_BLOCK = 1 << 20  # point-segment pairs tested at once


def free_half_width_m(thickness_m: float, packing: float, free_packing: float) -> float:
    """a_free (m): the half-width at which a section of height ``thickness_m`` holds the
    hard yarn's fibers (``packing``) at ``free_packing`` (never under a round section)."""
    return 0.5 * thickness_m * max(1.0, packing / free_packing)


def room_half_widths(
    paths: Sequence[np.ndarray],
    thickness_m: float,
    free_half_m: float,
    skip_arc_m: float,
    squeeze: float,
) -> list[np.ndarray]:
    """Per vertex of each path (m, (n, 3) in flat fabric coordinates, +z the normal):
    the half-width a in the fabric plane its yarn has room for (see the module
    docstring), in [thickness / 2, ``free_half_m``]; a path's own points within
    ``skip_arc_m`` along it are not its neighbours; yarns come ``squeeze`` of the
    thickness closer than it where they press."""
    points = np.concatenate(paths)
    path_of = np.concatenate([np.full(len(p), k) for k, p in enumerate(paths)])
    arc = np.concatenate([arc_lengths(p) for p in paths])
    last = np.cumsum([len(p) for p in paths]) - 1
    starts = np.setdiff1d(np.arange(len(points) - 1), last)  # segment k: points k, k + 1
    q0, q1 = points[starts], points[starts + 1]
    # Only a neighbour within 2 a_free in the plane (and d in height) can bound a.
    reach = 2.0 * free_half_m + thickness_m
    grid = BoxGrid(np.minimum(q0, q1) - reach, np.maximum(q0, q1) + reach, reach)
    point, segment = grid.candidates(points)
    layer_m = (1.0 - squeeze) * thickness_m
    half = np.full(len(points), free_half_m)
    for begin in range(0, len(point), PAIR_BLOCK):
        p, k = point[begin : begin + PAIR_BLOCK], segment[begin : begin + PAIR_BLOCK]
        own = (path_of[starts[k]] == path_of[p]) & (np.abs(arc[starts[k]] - arc[p]) <= skip_arc_m)
        p, k = p[~own], k[~own]
        along = q1[k] - q0[k]
        t = np.einsum("ij,ij->i", points[p] - q0[k], along) / np.einsum("ij,ij->i", along, along)
        v = q0[k] + np.clip(t, 0.0, 1.0)[:, None] * along - points[p]
        z = v[:, 2] / layer_m
        inside = np.abs(z) < 1.0
        bound = 0.5 * np.hypot(v[inside, 0], v[inside, 1]) / np.sqrt(1.0 - z[inside] ** 2)
        np.minimum.at(half, p[inside], bound)
    half = np.clip(half, 0.5 * thickness_m, free_half_m)
    return np.split(half, np.cumsum([len(p) for p in paths])[:-1])


class PeriodicWidths:
    """A knit's yarn width at any point of its flat courses, from one repeat of its
    stitch chart: the knit is periodic, ``period`` (m) in x and y from its first wale
    and course at 0, and its repeat's centreline ``points`` with their ``half_widths``
    start at ``origin`` (a patch with neighbours round the repeat). A point on a course
    takes the least width of the repeat's points within ``snap_m`` of it (under half
    the squeezed diameter: its own yarn's, none of another's; the hard thickness where
    none is, e.g. off the yarn). Called with points (n, 3) it returns
    the full widths (m), as a yarn section's width."""

    def __init__(
        self,
        points: np.ndarray,
        half_widths: np.ndarray,
        origin: tuple[float, float],
        period: tuple[float, float],
        thickness_m: float,
        snap_m: float,
    ) -> None:
        self.origin, self.period = np.asarray(origin), np.asarray(period)
        self.thickness_m, self.snap_m = thickness_m, snap_m
        # The repeat and a margin of snap_m round it, so a wrapped point finds its nearest.
        cell = (points[:, :2] - self.origin) / self.period
        margin = snap_m / self.period
        inside = np.all((cell >= -margin) & (cell <= 1.0 + margin), axis=1)
        self.points, self.half_widths = points[inside], half_widths[inside]
        self.grid = BoxGrid(self.points - snap_m, self.points + snap_m, 2.0 * snap_m)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, np.float64)
        wrapped = points.copy()
        wrapped[:, :2] = self.origin + np.mod(points[:, :2], self.period)
        query, reference = self.grid.candidates(wrapped)
        near = np.linalg.norm(wrapped[query] - self.points[reference], axis=1) <= self.snap_m
        half = np.full(len(points), np.inf)
        np.minimum.at(half, query[near], self.half_widths[reference[near]])
        return 2.0 * np.where(np.isfinite(half), half, 0.5 * self.thickness_m)
