"""Fibers -> a sparse voxel grid of extinction statistics (no bpy).

Extinction of a bundle of fibers (cylinders of radius r) for light travelling along a
unit direction w is their projected width per volume: a fiber piece of length L and
unit tangent t inside a volume V adds sigma = 2 r L |w x t| / V (1/m). Per voxel of
size h the grid stores, over its k^3 sub-voxels of size h/k:

* ``sigma_mean``, ``sigma_var``: mean and variance of the sub-voxel extinction (1/m,
  1/m^2) - the inputs of the gamma transmittance law (Aliaga et al. poster [AL16]).
  With ``direction=None`` they are for light perpendicular to the fibers (|w x t| = 1);
  with a direction they are exact for that direction.
* ``orientation``: the length-weighted orientation tensor M = sum L t t^T / sum L
  (Mxx, Myy, Mzz, Mxy, Mxz, Myz). The shader's directional factor is
  s(w) = sqrt(1 - w^T M w): exact when the voxel's fibers are parallel, and by
  Jensen's inequality an upper bound of the true mean |w x t| otherwise (+4 % for
  isotropic fibers: sqrt(2/3) against pi/4). mean(w) = s sigma_mean, var(w) = s^2
  sigma_var, so alpha = mean^2/var does not depend on w.
* ``volume_fraction`` (fiber volume pi r^2 L / V) and, derived from M, the mean fiber
  direction (its principal axis).
* ``look_share`` where the segments carry looks (a designed cloth: ``FiberBundle.look``):
  per look, its fraction of the voxel's extinction perpendicular to the fibers (sum
  2 r L of its pieces over all), so a shader mixes the looks' albedos voxel by voxel.

The sub-voxel scale h/k sets what the variance sees. Below about a fiber diameter the
centreline model puts a fiber's whole width into one sub-voxel and the variance grows
without bound (too transparent); at k = 1 there is no variance (Beer-Lambert). At
about one fiber diameter a sub-voxel holds a fiber or a gap, which is the structure
the gamma law needs: ``subvoxels_for`` picks k = round(h / d) and
``scripts/bench_volume.py`` tabulates the effect. Fibers are cut into pieces no longer
than a sub-voxel, each assigned to the sub-voxel holding its midpoint.
Only occupied voxels are stored (``ijk`` and per-voxel values): empty space costs nothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..base.errors import InputError
from ..base.validation import check_int, check_real
from ..textile.yarn import FiberBundle

ORIENTATION_COMPONENTS = ("xx", "yy", "zz", "xy", "xz", "yz")
ORIENTATION_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # axes of each component
VOXELIZER_VERSION = 2  # part of cache keys: bump when the voxelization changes


@dataclass(frozen=True)
class Segments:
    """Straight fiber pieces: ``start``, ``end`` (n, 3) float64 (or float32) in m,
    ``radius`` (n,) m
    and, for a cloth of several looks, each piece's ``look`` (n,) int32."""

    start: np.ndarray
    end: np.ndarray
    radius: np.ndarray
    look: Optional[np.ndarray] = None

    @property
    def count(self) -> int:
        return int(len(self.radius))

    def select(self, keep: np.ndarray) -> "Segments":
        """The segments ``keep`` picks (a mask or indices)."""
        look = None if self.look is None else self.look[keep]
        return Segments(self.start[keep], self.end[keep], self.radius[keep], look)


def fiber_segments(bundles: Sequence[FiberBundle], dtype: type = np.float64) -> Segments:
    """All consecutive point pairs of every fiber of the bundles as segments (with their
    looks where some fiber's look is not the first), their ends and radii in ``dtype``
    (float32 holds the bundles' own float32 points exactly, in half the memory)."""
    designed = any(bundle.look.any() for bundle in bundles)
    starts, ends, radii, looks = [], [], [], []
    for bundle in bundles:
        pts = bundle.points.astype(dtype)
        starts.append(pts[:, :-1].reshape(-1, 3))
        ends.append(pts[:, 1:].reshape(-1, 3))
        radii.append(np.repeat(bundle.radius_m.astype(dtype), pts.shape[1] - 1))
        if designed:
            looks.append(np.repeat(bundle.look, pts.shape[1] - 1))
    if not starts:
        raise InputError("bundles is empty: give at least one fiber bundle")
    start, end = np.concatenate(starts), np.concatenate(ends)
    look = np.concatenate(looks).astype(np.int32) if designed else None
    segments = Segments(start, end, np.concatenate(radii), look)
    return segments.select(np.any(start != end, axis=1))


@dataclass(frozen=True)
class VoxelGrid:
    """Sparse per-voxel extinction statistics. Voxel (i, j, k) spans
    ``origin_m + [i, i+1] * voxel_size_m`` (and so on); values are per occupied voxel,
    listed in ``ijk`` (n, 3) int32."""

    origin_m: np.ndarray
    voxel_size_m: float
    shape: tuple[int, int, int]
    subvoxels: int
    ijk: np.ndarray
    sigma_mean: np.ndarray
    sigma_var: np.ndarray
    volume_fraction: np.ndarray
    orientation: np.ndarray
    direction: Optional[tuple[float, float, float]] = None
    look_share: Optional[np.ndarray] = None

    @property
    def occupied(self) -> int:
        return int(len(self.ijk))

    def dense(self, values: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Per-voxel ``values`` (n, ...) scattered into a dense (nx, ny, nz, ...) array."""
        out = np.full(self.shape + values.shape[1:], fill, dtype=values.dtype)
        out[tuple(self.ijk.T)] = values
        return out

    def directional_factor(self, direction: Sequence[float]) -> np.ndarray:
        """s(w) = sqrt(1 - w^T M w) per voxel for a unit ``direction`` w."""
        w = unit_direction(direction)
        m = self.orientation.astype(np.float64)
        quad = (
            m[:, 0] * w[0] ** 2
            + m[:, 1] * w[1] ** 2
            + m[:, 2] * w[2] ** 2
            + 2.0 * (m[:, 3] * w[0] * w[1] + m[:, 4] * w[0] * w[2] + m[:, 5] * w[1] * w[2])
        )
        return np.sqrt(np.clip(1.0 - quad, 0.0, 1.0))

    def statistics_for(self, direction: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """(mean, variance) of extinction along ``direction`` from the stored
        perpendicular values and the orientation tensor (the shader's approximation)."""
        if self.direction is not None:
            raise InputError(
                "this grid was voxelized for one direction; voxelize with direction=None"
            )
        s = self.directional_factor(direction)
        return self.sigma_mean * s, self.sigma_var * s * s

    def mean_direction(self) -> np.ndarray:
        """Principal axis of each voxel's orientation tensor (n, 3), unit, sign arbitrary."""
        m = self.orientation.astype(np.float64)
        tensor = np.stack(
            [
                np.stack([m[:, 0], m[:, 3], m[:, 4]], -1),
                np.stack([m[:, 3], m[:, 1], m[:, 5]], -1),
                np.stack([m[:, 4], m[:, 5], m[:, 2]], -1),
            ],
            -2,
        )
        _, vectors = np.linalg.eigh(tensor)
        return vectors[:, :, -1]


# Work bounds: 2^44 voxels in the fibers' bounds (sub-voxel keys of up to 64^3 per voxel
# then fit int64; only occupied voxels are stored or written) and 6e7 pieces (~2.5 GB
# of intermediate arrays).
MAX_VOXELS = 2**44
MAX_PIECES = 60_000_000
# Pieces cut and keyed at once (their per-piece arrays, ~0.1 KB each, bound the peak);
# the chunks' sub-voxel and voxel sums are then merged.
CHUNK_PIECES = 2_000_000


def subvoxels_for(voxel_size_m: float, fiber_diameter_m: float) -> int:
    """Sub-voxels per axis putting the sub-voxel scale at about one fiber diameter."""
    h = check_real("voxel_size_m", voxel_size_m, 0.0, 1.0, low_open=True)
    d = check_real("fiber_diameter_m", fiber_diameter_m, 0.0, 1.0, low_open=True)
    return max(1, min(64, round(h / d)))


def voxelize(
    segments: Segments,
    voxel_size_m: Optional[float] = None,
    resolution: Optional[int] = None,
    subvoxels: Optional[int] = None,
    padding_voxels: int = 1,
    direction: Optional[Sequence[float]] = None,
    frame: "tuple[np.ndarray, tuple[int, int, int]] | None" = None,
) -> VoxelGrid:
    """Voxelize fiber segments (see the module docstring).

    Give either ``voxel_size_m`` or ``resolution`` (voxels along the longest side of
    the fibers' bounds). ``subvoxels`` k per axis sets the variance scale h/k; by
    default ``subvoxels_for`` (about one fiber diameter, from the median radius).
    ``padding_voxels`` empty voxels surround the fibers. Zero-length segments carry no
    extinction and are dropped. Work is bounded: at most ``MAX_VOXELS`` voxels in the
    bounds and
    ``MAX_PIECES`` sub-voxel pieces. Vectorized over pieces. ``frame`` (origin in m,
    shape in voxels; with ``voxel_size_m``) fixes the grid in place of the fibers'
    padded bounds - a grid aligned with another (``finer_frame``); a piece outside it
    counts in the voxel of its edge nearest it.
    """
    if segments.count == 0:
        raise InputError("segments is empty: nothing to voxelize")
    for name, arr in (
        ("segments.start", segments.start),
        ("segments.end", segments.end),
        ("segments.radius", segments.radius),
    ):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name} contains NaN or infinite values")
    if np.any(segments.radius <= 0):
        raise InputError("segments.radius must be > 0 m")
    keep = np.any(segments.end != segments.start, axis=1)
    if not np.any(keep):
        raise InputError("segments all have zero length: nothing to voxelize")
    if not np.all(keep):
        segments = segments.select(keep)
    pad = check_int("padding_voxels", padding_voxels, 0, 64)
    r_max = float(segments.radius.max())
    low = np.minimum(segments.start.min(0), segments.end.min(0)).astype(np.float64) - r_max
    high = np.maximum(segments.start.max(0), segments.end.max(0)).astype(np.float64) + r_max
    if (voxel_size_m is None) == (resolution is None):
        raise InputError("give exactly one of voxel_size_m or resolution")
    if frame is not None and voxel_size_m is None:
        raise InputError("a frame needs voxel_size_m")
    if resolution is not None:
        check_int("resolution", resolution, 1, 4096)
        h = float(np.max(high - low)) / resolution
    else:
        h = check_real("voxel_size_m", voxel_size_m, 0.0, 1.0, low_open=True)
    k = check_int(
        "subvoxels",
        subvoxels
        if subvoxels is not None
        else subvoxels_for(h, 2.0 * float(np.median(segments.radius))),
        1,
        64,
    )
    cells = np.maximum(1.0, np.ceil((high - low) / h - 1e-9)) + 2 * pad
    if frame is not None:
        cells = np.array(frame[1], dtype=np.float64)
    if float(np.prod(cells)) > MAX_VOXELS:
        raise InputError(
            f"voxel_size_m = {h:.3g} m gives {int(cells[0])} x {int(cells[1])} x "
            f"{int(cells[2])} voxels, over the limit of {MAX_VOXELS:.3g} "
            f"(voxelize.MAX_VOXELS); use larger voxels"
        )
    shape = tuple(int(n) for n in cells)
    origin = low - pad * h if frame is None else np.asarray(frame[0], dtype=np.float64)
    w = None if direction is None else unit_direction(direction)

    h_sub = h / k
    pieces = _pieces(segments, h_sub)
    total = int(pieces.sum())
    if total > MAX_PIECES:
        raise InputError(
            f"{total:.3g} sub-voxel pieces (fiber length / sub-voxel size) exceed the "
            f"limit of {MAX_PIECES:.3g} (voxelize.MAX_PIECES); use larger voxels or "
            f"fewer fibers"
        )
    looks = 0 if segments.look is None else int(segments.look.max()) + 1
    dims = np.array(shape, dtype=np.int64) * k
    parts = [
        _chunk_sums(segments.select(chunk), pieces[chunk], origin, h_sub, dims, k, shape, w, looks)
        for chunk in _piece_chunks(pieces, CHUNK_PIECES)
    ]
    sub_ids, sub_of = np.unique(np.concatenate([p[0] for p in parts]), return_inverse=True)
    sigma_sub = np.bincount(sub_of, np.concatenate([p[1] for p in parts])) / h_sub**3  # 1/m
    vox_ids, sub_vox = np.unique(_voxel_keys(sub_ids, dims, k, shape), return_inverse=True)
    n_sub = float(k**3)
    mean = np.bincount(sub_vox, sigma_sub) / n_sub
    occupied_subs = np.bincount(sub_vox).astype(np.float64)
    # Variance over all k^3 sub-voxels, empty ones (sigma = 0) included, without the
    # cancellation of E[s^2] - E[s]^2.
    var = (
        np.bincount(sub_vox, (sigma_sub - mean[sub_vox]) ** 2) + (n_sub - occupied_subs) * mean**2
    ) / n_sub
    sums = np.zeros((len(vox_ids), 8 + looks + (looks > 0)))
    for ids, values in ((p[2], p[3]) for p in parts):  # a chunk's voxels: occupied, each once
        sums[np.searchsorted(vox_ids, ids)] += values
    volume = sums[:, 0] / h**3
    orientation = sums[:, 2:8] / sums[:, 1:2]
    share = None
    if looks:
        share = (sums[:, 8 : 8 + looks] / sums[:, 8 + looks :]).astype(np.float32)
    ijk = np.stack(np.unravel_index(vox_ids, shape), axis=1).astype(np.int32)
    return VoxelGrid(
        origin_m=origin,
        voxel_size_m=h,
        shape=shape,
        subvoxels=k,
        ijk=ijk,
        sigma_mean=mean.astype(np.float32),
        sigma_var=var.astype(np.float32),
        volume_fraction=volume.astype(np.float32),
        orientation=orientation.astype(np.float32),
        direction=None if w is None else tuple(float(x) for x in w),
        look_share=share,
    )


def finer_frame(grid: VoxelGrid, factor: int) -> tuple[np.ndarray, tuple[int, int, int]]:
    """The ``frame`` of a grid ``factor`` times finer than ``grid`` over its bounds:
    its voxel factor i + (0 .. factor - 1) per axis subdivides ``grid``'s voxel i."""
    check_int("factor", factor, 1, 64)
    return grid.origin_m.copy(), tuple(int(n) * factor for n in grid.shape)


def _pieces(segments: Segments, h_sub: float, block: int = 1_000_000) -> np.ndarray:
    """Pieces per segment, each no longer than ``h_sub`` (m), at least one (int64): the
    lengths found ``block`` segments at a time in float64 (the float32 difference of a
    segment's close ends is exact)."""
    pieces = np.empty(segments.count, dtype=np.int64)
    for i in range(0, segments.count, block):
        part = slice(i, i + block)
        vec = (segments.end[part] - segments.start[part]).astype(np.float64)
        pieces[part] = np.ceil(np.linalg.norm(vec, axis=1) / h_sub)
    return np.maximum(pieces, 1)


def _piece_chunks(pieces: np.ndarray, most: int) -> list[slice]:
    """Consecutive runs of segments whose ``pieces`` sum to at most ``most`` (a segment
    of more pieces alone)."""
    ends = np.cumsum(pieces)
    bounds, start = [], 0
    while start < len(pieces):
        stop = int(np.searchsorted(ends, ends[start] - pieces[start] + most, "right"))
        bounds.append(slice(start, max(start + 1, stop)))
        start = max(start + 1, stop)
    return bounds


def _voxel_keys(sub_ids: np.ndarray, dims: np.ndarray, k: int, shape: tuple) -> np.ndarray:
    """The flat key in ``shape`` of the voxel holding each flat sub-voxel key (sub-voxel
    grid ``dims``, ``k`` sub-voxels per voxel axis)."""
    vox = np.stack(np.unravel_index(sub_ids, tuple(dims)), axis=1) // k
    return (vox[:, 0] * shape[1] + vox[:, 1]) * shape[2] + vox[:, 2]


def _chunk_sums(
    segments: Segments,
    pieces: np.ndarray,
    origin: np.ndarray,
    h_sub: float,
    dims: np.ndarray,
    k: int,
    shape: tuple,
    w: "np.ndarray | None",
    looks: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One chunk of segments cut into its ``pieces`` per segment, each no longer than
    a sub-voxel (so in at most two; per-piece values are per-segment constants
    repeated, positions float32 in sub-voxel units): its occupied sub-voxel keys and
    their projected width sums (m^2, along ``w`` where given), and its voxel keys with
    their per-voxel sums - fiber volume (m^3), length (m), the six length-weighted
    tangent products (m) and, with ``looks``, each look's projected width and all of
    it (m^2). Sums over chunks are the sums over all segments."""
    vec = (segments.end - segments.start).astype(np.float64)
    length = np.linalg.norm(vec, axis=1)
    tangent = vec / length[:, None]
    total = int(pieces.sum())
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    frac = ((np.arange(total) - first).astype(np.float32) + np.float32(0.5)) / np.repeat(
        pieces.astype(np.float32), pieces
    )
    del first
    start_q = ((segments.start.astype(np.float64) - origin) / h_sub).astype(np.float32)
    vec_q = (vec / h_sub).astype(np.float32)
    sub_key = np.zeros(total, dtype=np.int64)
    for axis in range(3):
        coord = np.repeat(start_q[:, axis], pieces) + frac * np.repeat(vec_q[:, axis], pieces)
        cell = np.clip(np.floor(coord), 0, dims[axis] - 1).astype(np.int64)
        sub_key = sub_key * dims[axis] + cell
    del frac, coord, cell
    piece_len = length / pieces  # m, per segment
    radius = segments.radius.astype(np.float64)
    width_seg = 2.0 * radius * piece_len  # m^2 per piece
    if w is not None:
        width_dir = width_seg * np.linalg.norm(np.cross(tangent, w), axis=1)
    else:
        width_dir = width_seg
    sub_ids, piece_sub = np.unique(sub_key, return_inverse=True)
    del sub_key
    width_sub = np.bincount(piece_sub, np.repeat(width_dir, pieces))
    vox_ids, sub_vox = np.unique(_voxel_keys(sub_ids, dims, k, shape), return_inverse=True)
    piece_vox = sub_vox[piece_sub]
    del piece_sub
    columns = [math.pi * radius**2 * piece_len, piece_len]
    columns += [piece_len * tangent[:, a] * tangent[:, b] for a, b in ORIENTATION_PAIRS]
    if looks:
        columns += [np.where(segments.look == j, width_seg, 0.0) for j in range(looks)]
        columns.append(width_seg)
    values = np.stack(
        [np.bincount(piece_vox, np.repeat(c, pieces), minlength=len(vox_ids)) for c in columns],
        axis=1,
    )
    return sub_ids, width_sub, vox_ids, values


def unit_direction(direction: Sequence[float]) -> np.ndarray:
    """``direction`` normalized; a clear error for a zero, non-finite or non-3-vector."""
    w = np.asarray(direction, dtype=np.float64)
    norm = float(np.linalg.norm(w)) if w.shape == (3,) else 0.0
    if not np.isfinite(norm) or norm == 0.0:
        raise InputError(f"direction must be a finite, non-zero 3-vector, got {direction!r}")
    return w / norm
