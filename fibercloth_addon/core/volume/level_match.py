"""A volume level's light transmission matched to the fibers it stands for (no bpy).

A level's voxels hold the mean extinction of the real fibers exactly (its proxies are
an unbiased subset, ``core.lod``), but their variance is that of the proxies - fewer,
wider fibers than the real ones, at a sub-voxel scale of the proxies' diameter. Where
a proxy fills a voxel the scale reaches the voxel (one sub-voxel: no variance) and
the gamma law falls to Beer-Lambert: a wool twill 2/2 at 30 x 30 /cm passed 18 % of
the light through the cloth with its fibers (explicit rays) but 3 % and 0.2 % at its
levels 1 and 2 (192 and 384 um voxels), and rendered visibly brighter there - the
seam between levels.

Cycles shades a level with the effective extinction of the gamma law at the voxel
scale h, sigma_eff = (alpha / h) log1p(m h / alpha), alpha = m^2 / var
(``transmittance.effective_extinction``), of the mean and variance interpolated
trilinearly between voxel centres. A level is matched by one number, an offset c
added to every voxel's 1 / alpha (var' = max(var + c m^2, 0)): the transmittance
through the cloth, averaged over ``MATCH_DIRECTIONS`` (cosine-weighted over the
hemisphere) and computed as Cycles shades it, is monotone in c, and c is found by
regula falsi so that it equals the fibers' own - the fraction of straight rays that
pass every real fiber capsule (``transmittance.clearances``), an independent
reference. ``patches.MatchPatch`` lays the flat patch both are measured on.

A thinned curve level (every m-th fiber, widened m times: the same projected width)
blocks more light than the fibers it stands for - wider fibers overlap less, as a
ply's many fibers overlap - so it renders denser (the wool twill above: 9.6 % through
its fibers, 6.1 % and 2.2 % with every 2nd and 4th widened and sampled as ``lod``
thins them). Its radii are matched by one factor in [1 / m, 1] (1 / m: the fibers'
own radius) on the same rays (``match_width``): the transmittance falls as the
factor grows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..base.threads import thread_count, thread_map
from .transmittance import clearances, log1p_ratio, segment_spheres
from .voxelize import Segments, VoxelGrid

MATCH_RAYS = 2500  # rays per direction: binomial stderr <= 0.5 / sqrt(2500 x 8) = 0.0035
MATCH_STEPS = 60  # regula falsi steps at most (about 10 are taken)
MATCH_TOLERANCE = 1e-5  # transmittance: far below the reference's stderr
CLEARANCE_PAIRS = 4_000_000  # ray-capsule pairs a fiber trace holds at once (~0.5 GB of float64)
# Eight directions into the cloth, cosine-weighted over the hemisphere (stratified in
# cos^2 theta, golden-angle azimuths): light from all sides, as a diffuse sky gives.
_U = (np.arange(8) + 0.5) / 8.0
_PHI = np.arange(8) * math.pi * (3.0 - math.sqrt(5.0))
MATCH_DIRECTIONS = np.stack(
    [np.sqrt(1 - _U) * np.cos(_PHI), np.sqrt(1 - _U) * np.sin(_PHI), -np.sqrt(_U)], axis=1
)


@dataclass(frozen=True)
class TransmittanceMatch:
    """The fibers' transmittance a level is matched to (``fibers``, its binomial
    ``stderr``) and the level's before and after the match."""

    fibers: float
    stderr: float
    before: float
    after: float

    def as_dict(self) -> dict:
        return {k: float(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class LevelMatch(TransmittanceMatch):
    """A volume level's match: the ``offset`` c added to its 1 / alpha."""

    offset: float = 0.0


@dataclass(frozen=True)
class WidthMatch(TransmittanceMatch):
    """A thinned curve level's match: the ``factor`` on its widened radii (before:
    factor 1)."""

    factor: float = 1.0


def match_width(
    segments: Segments,
    fibers: tuple[float, float],
    stride: int,
    origins: list[np.ndarray],
    directions: np.ndarray,
    reach_m: float,
) -> WidthMatch:
    """The radius factor in [1 / ``stride``, 1] giving the thinned ``segments`` the
    ``fibers``' transmittance (fraction and stderr, on the same rays), to a quarter of
    its stderr; a target outside the range ends at the nearer bound. The rays'
    clearances are traced once: a ray passes the radii scaled by f iff its clearance
    exceeds f."""
    target = fibers[0]
    clear = fiber_clearances(segments, origins, directions, reach_m)

    def miss(factor: float) -> float:  # rises with the factor: less light passes
        return target - float(np.mean(clear > factor))

    low, high = 1.0 / stride, 1.0
    f_high = miss(high)
    factor, f = rising_root(miss, (low, miss(low)), (high, f_high), 0.25 * fibers[1])
    return WidthMatch(target, fibers[1], target - f_high, target - f, factor=factor)


def ray_origins(
    low: np.ndarray, high: np.ndarray, mid_m: float, top_m: float, directions, rays: int, seed: int
) -> list[np.ndarray]:
    """Per direction, ``rays`` origins on the plane z = ``top_m`` whose rays cross the
    plane z = ``mid_m`` uniformly over the rectangle ``low``-``high`` (x, y; m)."""
    rng = np.random.default_rng(seed)
    out = []
    for w in directions:
        target = np.c_[rng.uniform(low, high, (rays, 2)), np.full(rays, mid_m)]
        out.append(target - np.outer(np.full(rays, (top_m - mid_m) / -w[2]), w))
    return out


def fiber_clearances(
    segments: Segments, origins: list[np.ndarray], directions: np.ndarray, reach_m: float
) -> np.ndarray:
    """Every ray's clearance (``transmittance.clearances``) over every direction: it
    meets a fiber capsule within ``reach_m`` iff this is <= 1. Directions run in
    threads (the demo's silk patch, 1.5 M segments: 5.0 -> 3.0 s on 2 cores), each
    with its share of ``CLEARANCE_PAIRS`` ray-capsule pairs at once (the memory of one)."""
    pairs = list(zip(origins, directions, strict=True))
    chunk = CLEARANCE_PAIRS // thread_count(len(pairs))
    spheres = segment_spheres(segments)  # once for every direction
    return np.concatenate(
        thread_map(lambda pair: clearances(segments, *pair, reach_m, chunk, spheres), pairs)
    )


def fibers_transmittance(
    segments: Segments, origins: list[np.ndarray], directions: np.ndarray, reach_m: float
) -> tuple[float, float]:
    """Fraction of the rays that meet no fiber capsule within ``reach_m``, over every
    direction, and its binomial standard error."""
    passed = fiber_clearances(segments, origins, directions, reach_m) > 1.0
    fraction, count = float(np.mean(passed)), len(passed)
    return fraction, math.sqrt(max(fraction * (1.0 - fraction), 1.0 / count) / count)


@dataclass
class _Samples:
    """Per direction, the ray's sample points as Cycles reads the grid: each point's 8
    neighbouring voxel centres (``corner``: index into the occupied voxels, ``occupied``
    where empty) and trilinear ``weight``, the ``ray`` it belongs to and the step (m);
    the voxels' directional factor s(w) for each direction."""

    corner: list[np.ndarray]
    weight: list[np.ndarray]
    ray: list[np.ndarray]
    factor: list[np.ndarray]
    step_m: float
    rays: int


def _samples(grid: VoxelGrid, origins: list[np.ndarray], directions: np.ndarray) -> _Samples:
    """Rays marched through the grid's slab of voxels in steps of h / 4 (midpoint
    rule), values interpolated between voxel centres (``blender.volume`` places voxel
    ijk's value at origin + (ijk + 1/2) h, and Cycles interpolates trilinearly)."""
    h = grid.voxel_size_m
    step = h / 4.0
    shape = np.array(grid.shape)
    # Voxel -> its index among the occupied ones (``occupied``: empty), padded by one
    # empty voxel on every side so that the 8 corners of any point whose lower corner
    # lies in [-1, shape - 1] are read without a bounds test.
    lookup = np.pad(
        grid.dense(np.arange(grid.occupied, dtype=np.int64), fill=grid.occupied),
        1,
        constant_values=grid.occupied,
    ).ravel()
    strides = np.array([(shape[1] + 2) * (shape[2] + 2), shape[2] + 2, 1])
    offsets = np.array([(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)]) @ strides
    z_low, z_high = grid.origin_m[2], grid.origin_m[2] + shape[2] * h
    out = _Samples([], [], [], [], step, len(origins[0]))
    for o, w in zip(origins, directions, strict=True):
        near = max(0.0, (o[0, 2] - z_high) / -w[2])
        t = near + (np.arange(math.ceil((z_high - z_low) / -w[2] / step) + 1) + 0.5) * step
        f = (o[:, None, :] + t[None, :, None] * w - grid.origin_m) / h - 0.5
        base = np.floor(f).astype(np.int64)
        frac = (f - base).astype(np.float32)
        near_grid = np.all((base >= -1) & (base < shape), axis=-1)
        which = np.full(near_grid.shape + (8,), grid.occupied, dtype=np.int64)
        which[near_grid] = lookup[((base[near_grid] + 1) @ strides)[:, None] + offsets]
        fx, fy, fz = (np.stack([1 - frac[..., k], frac[..., k]], -1) for k in range(3))
        weight = (fx[..., :, None, None] * fy[..., None, :, None] * fz[..., None, None, :]).reshape(
            which.shape
        )
        used = np.any(which < grid.occupied, axis=-1)
        out.corner.append(which[used])
        out.weight.append(weight[used])
        out.ray.append(np.broadcast_to(np.arange(len(o))[:, None], used.shape)[used])
        out.factor.append(grid.directional_factor(w))
    return out


def _level_transmittance(grid: VoxelGrid, samples: _Samples, offset: float) -> float:
    """Mean over rays and directions of exp(-sum sigma_eff step), sigma_eff of the
    interpolated mean and variance (1 / alpha offset) at each sample."""
    mean = grid.sigma_mean.astype(np.float64)
    var = mean * mean * _inverse_alpha(grid, offset)
    h = grid.voxel_size_m
    total = 0.0
    for corner, weight, ray, s in zip(
        samples.corner, samples.weight, samples.ray, samples.factor, strict=True
    ):
        m = np.sum(weight * np.append(s * mean, 0.0)[corner], axis=1)
        v = np.sum(weight * np.append(s * s * var, 0.0)[corner], axis=1)
        x = np.where(m > 0, v * h / np.maximum(m, 1e-300), 0.0)  # m h / alpha
        depth = np.bincount(
            ray, weights=m * log1p_ratio(x) * samples.step_m, minlength=samples.rays
        )
        total += float(np.exp(-depth).mean())
    return total / len(samples.corner)


def level_transmittance(
    grid: VoxelGrid, origins: list[np.ndarray], directions: np.ndarray, offset: float = 0.0
) -> float:
    """Mean transmittance of ``grid`` (1 / alpha offset by ``offset``) over the rays
    from ``origins`` along ``directions``, as Cycles shades it (trilinear reads,
    effective extinction at the voxel scale)."""
    return _level_transmittance(grid, _samples(grid, origins, directions), offset)


def _inverse_alpha(grid: VoxelGrid, offset: float) -> np.ndarray:
    """var / m^2 + offset per voxel, at least 0 (0 where a voxel is empty)."""
    mean = grid.sigma_mean.astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        base = np.where(mean > 0, grid.sigma_var / np.maximum(mean * mean, 1e-300), 0.0)
    return np.maximum(base + offset, 0.0)


def match_level(
    grid: VoxelGrid, fibers: tuple[float, float], origins: list[np.ndarray], directions: np.ndarray
) -> LevelMatch:
    """The 1 / alpha offset giving ``grid`` the fibers' transmittance (``fibers``: the
    fraction and its stderr, from ``fibers_transmittance`` over the same directions).
    The offset is bracketed between Beer-Lambert everywhere (-max 1 / alpha) and a
    bound grown fourfold until it passes the target, then found by the Illinois
    variant of regula falsi to ``MATCH_TOLERANCE``; a target the law cannot reach
    ends at the nearer bound."""
    samples = _samples(grid, origins, directions)
    target = fibers[0]

    def miss(offset: float) -> float:
        return _level_transmittance(grid, samples, offset) - target

    before = miss(0.0) + target
    low = -float(_inverse_alpha(grid, 0.0).max(initial=0.0))
    high, f_low, f_high = 1.0, miss(low), miss(1.0)
    while f_high < 0.0 and high < 1e12:
        low, f_low = high, f_high
        high *= 4.0
        f_high = miss(high)
    offset, f = rising_root(miss, (low, f_low), (high, f_high), MATCH_TOLERANCE)
    return LevelMatch(target, fibers[1], before, f + target, offset=offset)


def rising_root(
    miss, low: tuple[float, float], high: tuple[float, float], tolerance: float
) -> tuple[float, float]:
    """Root of a non-decreasing ``miss`` between ``low`` and ``high`` ((x, miss(x))
    pairs) by the Illinois variant of regula falsi, to ``|miss| <= tolerance`` or
    ``MATCH_STEPS`` steps: (x, miss(x)). A bracket that holds no sign change ends at
    the nearer bound."""
    (a, f_a), (b, f_b) = low, high
    x, f = (a, f_a) if f_a >= 0.0 else (b, f_b)
    side = 0
    for _ in range(MATCH_STEPS):
        if f_a >= 0.0 or f_b <= 0.0 or abs(f) <= tolerance:
            break
        x = (a * f_b - b * f_a) / (f_b - f_a)
        f = miss(x)
        if f < 0.0:
            a, f_a = x, f
            f_b *= 0.5 if side == -1 else 1.0
            side = -1
        else:
            b, f_b = x, f
            f_a *= 0.5 if side == 1 else 1.0
            side = 1
    return x, f


def matched_grid(grid: VoxelGrid, offset: float) -> VoxelGrid:
    """``grid`` with var' = m^2 (var / m^2 + offset), at least 0 (float32, finite)."""
    mean = grid.sigma_mean.astype(np.float64)
    var = (mean * mean * _inverse_alpha(grid, offset)).astype(np.float32)
    return replace(grid, sigma_var=np.nan_to_num(var, nan=0.0, posinf=0.0))
