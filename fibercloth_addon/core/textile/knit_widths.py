"""A knitted yarn's width in the fabric plane (no bpy): wide where nothing presses it,
narrowed on the side where a neighbouring yarn presses it.

A knitting yarn is bulky: its fibers pack loosely where the yarn is free and closer
where loops press it, so in a relaxed jersey face two legs fill a wale (the yarn about
half a wale wide) where the same fibers packed hard would be a third of that. The loop's
centreline is relaxed for the hard diameter d (``knit.Knit._relax``: the knit's
packing, its densities and jamming unchanged); here each centreline point p gets a
section of height d across the fabric that reaches l to one side in the fabric plane
and r to the other (along -X and +X, ``paths.fabric_frames``: X = T x U, T the tangent,
U the fabric normal made perpendicular to it): half-ellipses of half-height d / 2, each
reach between d / 2 and the room on its side. The free section is 2 a_free wide, a_free
= (d / 2) p / p_free (the hard yarn's fibers at the free packing p_free,
``FREE_PACKING``); a side pressed below a_free gives the other what it cannot take, up
to that side's room: the fibers keep their section's area where the loop leaves room.

The room on each side comes from every other yarn near p: the nearest point q of each
neighbouring segment, at v = q - p. The sections of p and q are apart when their
extents along v (their support functions: sqrt(e^2 (X . v^)^2 + (d_s / 2)^2 (U .
v^)^2) for the reach e on the side v points to, d_s the diameter squeezed at a contact,
``CONTACT_SQUEEZE``: the relaxation lets yarns come that close) sum to at most |v| (a
separating axis); each takes half, so on the side of v

    e <= sqrt(|v|^2 / 4 - (d_s / 2)^2 (U . v^)^2) / |X . v^|.

A neighbour beside p (v along X) leaves e <= |v| / 2; one ahead along p's tangent, or
crossing over or under it (an interlock, v along U), does not bound the reach.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..base.boxgrid import BoxGrid
from .paths import arc_lengths, fabric_frames

# The packing a knitting yarn's fibers keep where nothing presses them: bulky, about
# 0.25 (woollen and lofty worsted knitting yarns; the hard yarn of the loop model packs
# 0.6). It makes the free yarn 2.4 x as wide as it is thick at the default packing.
FREE_PACKING = 0.25
POINT_BLOCK = 4096  # points whose neighbouring segments are tested at once


def free_half_width_m(thickness_m: float, packing: float, free_packing: float) -> float:
    """a_free (m): the half-width at which a section of height ``thickness_m`` holds the
    hard yarn's fibers (``packing``) at ``free_packing`` (never under a round section)."""
    return 0.5 * thickness_m * max(1.0, packing / free_packing)


def room_reaches(
    paths: Sequence[np.ndarray],
    thickness_m: float,
    free_half_m: float,
    skip_arc_m: float,
    squeeze: float,
    slope: float = 0.5,
) -> list[np.ndarray]:
    """Per vertex of each path (m, (n, 3) in flat fabric coordinates, +z the normal):
    the reaches (l, r) (m, (n, 2)) of its yarn's section along -X and +X (see the
    module docstring), each at least thickness / 2, together at most 2
    ``free_half_m``; a path's own points within ``skip_arc_m`` along it are not its
    neighbours; yarns come ``squeeze`` of the thickness closer than it where they
    press. A reach changes along the yarn by at most ``slope`` times the length it
    changes over (``lipschitz_below``: it never exceeds the room, and a yarn spreads
    and narrows over a stretch of itself, not from one sample to the next)."""
    points = np.concatenate(paths)
    path_of = np.concatenate([np.full(len(p), k) for k, p in enumerate(paths)])
    arc = np.concatenate([arc_lengths(p) for p in paths])
    _, up, across = (np.concatenate(f) for f in zip(*map(fabric_frames, paths), strict=True))
    last = np.cumsum([len(p) for p in paths]) - 1
    starts = np.setdiff1d(np.arange(len(points) - 1), last)  # segment k: points k, k + 1
    q0, q1 = points[starts], points[starts + 1]
    # Only a neighbour within the widest reach and a height can bound a side.
    reach = 2.0 * free_half_m + thickness_m
    grid = BoxGrid(np.minimum(q0, q1) - reach, np.maximum(q0, q1) + reach, reach)
    half_height = 0.5 * (1.0 - squeeze) * thickness_m
    room = np.full((len(points), 2), 2.0 * free_half_m)
    for begin in range(0, len(points), POINT_BLOCK):
        p, k = grid.candidates(points[begin : begin + POINT_BLOCK])
        p = p + begin
        own = (path_of[starts[k]] == path_of[p]) & (np.abs(arc[starts[k]] - arc[p]) <= skip_arc_m)
        p, k = p[~own], k[~own]
        along = q1[k] - q0[k]
        t = np.einsum("ij,ij->i", points[p] - q0[k], along) / np.einsum("ij,ij->i", along, along)
        v = q0[k] + np.clip(t, 0.0, 1.0)[:, None] * along - points[p]
        distance = np.maximum(np.linalg.norm(v, axis=1), 1e-15)
        x = np.einsum("ij,ij->i", v, across[p]) / distance
        z = np.einsum("ij,ij->i", v, up[p]) / distance
        sideways = np.abs(x) > 1e-9
        spare = np.maximum(0.25 * distance**2 - (half_height * z) ** 2, 0.0)
        bound = np.sqrt(spare[sideways]) / np.abs(x[sideways])
        np.minimum.at(room, (p[sideways], (x[sideways] > 0).astype(np.int64)), bound)
    room = np.split(np.maximum(room, 0.5 * thickness_m), np.cumsum([len(p) for p in paths])[:-1])
    out = []
    for sides, path in zip(room, paths, strict=True):
        sides = lipschitz_below(sides, arc_lengths(path), slope)
        # Each side takes a_free and what the other side has no room for, within its room.
        unused = np.maximum(free_half_m - sides, 0.0)[:, ::-1]
        out.append(np.minimum(sides, free_half_m + unused))
    return out


def lipschitz_below(values: np.ndarray, s: np.ndarray, slope: float) -> np.ndarray:
    """The largest function under ``values`` (n, k) along arc length ``s`` (n,) whose
    change over a length is at most ``slope`` times it: min_j values[j] + slope |s_i -
    s_j|, by a forward and a backward running minimum."""
    lifted = slope * s[:, None]
    forward = np.minimum.accumulate(values - lifted, axis=0) + lifted
    backward = np.minimum.accumulate((forward + lifted)[::-1], axis=0)[::-1] - lifted
    return backward


class PeriodicReaches:
    """A knit's yarn section at any point of its flat courses, from one repeat of its
    stitch chart: the knit is periodic, ``period`` (m) in x and y from its first wale
    and course at 0, and its repeat's centreline ``points`` with their ``reaches`` (l,
    r) start at ``origin`` (a patch with neighbours round the repeat). A point on a
    course takes the least reach on each side of the repeat's points within ``snap_m``
    of it (under half the squeezed diameter: its own yarn's, none of another's; the
    hard thickness where none is, e.g. off the yarn). Called with points (n, 3) it
    returns their reaches (n, 2) (m), as a yarn section's width (``yarn.yarn_fibers``)."""

    def __init__(
        self,
        points: np.ndarray,
        reaches: np.ndarray,
        origin: tuple[float, float],
        period: tuple[float, float],
        thickness_m: float,
        snap_m: float,
    ) -> None:
        self.origin, self.period = np.asarray(origin), np.asarray(period)
        self.thickness_m, self.snap_m = thickness_m, snap_m
        # The repeat and a margin of snap_m round it, so a wrapped point finds its own.
        cell = (points[:, :2] - self.origin) / self.period
        margin = snap_m / self.period
        inside = np.all((cell >= -margin) & (cell <= 1.0 + margin), axis=1)
        self.points, self.reaches = points[inside], reaches[inside]
        self.grid = BoxGrid(self.points - snap_m, self.points + snap_m, 2.0 * snap_m)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, np.float64)
        wrapped = points.copy()
        wrapped[:, :2] = self.origin + np.mod(points[:, :2], self.period)
        query, reference = self.grid.candidates(wrapped)
        near = np.linalg.norm(wrapped[query] - self.points[reference], axis=1) <= self.snap_m
        reaches = np.full((len(points), 2), np.inf)
        for side in range(2):
            np.minimum.at(reaches[:, side], query[near], self.reaches[reference[near], side])
        return np.where(np.isfinite(reaches), reaches, 0.5 * self.thickness_m)
