"""Transmittance laws for fiber volumes, and the explicit ground truth (no bpy).

If the extinction mu seen along a path is Gamma distributed with mean m and variance
v (shape alpha = m^2 / v, rate m / v), the expected transmittance over a distance d is
    T(d) = E[exp(-mu d)] = (1 + m d / alpha)^(-alpha)
(the Aliaga et al. poster prints the rate as m v^(-1/2), which does not return
Beer-Lambert as v -> 0: with shape alpha and rate alpha / m the Laplace transform of
the Gamma law gives the form above). Paths that start at a scattering event
inside the medium use the shape alpha + 1 (Davis & Xu 2014; Bitterli et al. 2018:
T_medium = -T'(d) / m). Cycles multiplies exp(-sigma dt), so over a voxel of size h
the law is matched by sigma_eff = (alpha / h) log1p(m h / alpha).

Everything is evaluated through log1p in float64, so v -> 0 gives exp(-m d) to
rounding, and no input in [0, 1e12] yields NaN or inf.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from .voxelize import Segments, VoxelGrid, unit_direction


def _arrays(**named: object) -> list[np.ndarray]:
    out = []
    for name, value in named.items():
        array = np.asarray(value, dtype=np.float64)
        if np.any(np.isnan(array)) or np.any(array < 0):
            raise InputError(f"{name} must be >= 0 and not NaN")
        out.append(array)
    return out


def beer_lambert(mean: object, d: object) -> np.ndarray:
    """exp(-mean d): mean extinction in 1/m, distance d in m."""
    m, dist = _arrays(mean=mean, d=d)
    with np.errstate(invalid="ignore"):
        tau = m * dist
    return np.exp(-np.where(np.isnan(tau), 0.0, tau))


# Below this x, log1p(x)/x is taken from its series 1 - x/2 + x^2/3 (truncation error
# x^3/4 <= 2.5e-10); above it, directly. One cut-off for this module, the native node
# group and the OSL shader (float32 there: log(1 + x)/x loses ~1e-7/x relative, 1e-4 at
# the cut-off, so it must not go lower), compared at the cut-off by a render test.
SERIES_CUTOFF = 1e-3


def log1p_ratio(x: np.ndarray) -> np.ndarray:
    """log1p(x) / x for x >= 0 (1 at x = 0), through the series below ``SERIES_CUTOFF``."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        direct = np.log1p(x) / x
    return np.where(x < SERIES_CUTOFF, 1.0 - x * (0.5 - x / 3.0), direct)


def _gamma_depth(m: np.ndarray, v: np.ndarray, d: np.ndarray, extra_shape: float) -> np.ndarray:
    """-log T = (alpha + extra) log1p(m d / alpha) with alpha = m^2 / v, written as
    m d (1 + extra / alpha) log1p(x) / x with x = v d / m, stable for every regime."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = v * d / m  # = m d / alpha
        ratio = log1p_ratio(np.where(np.isfinite(x), x, 0.0))
        ratio = np.where(np.isfinite(x), ratio, 0.0)
        base = m * d * ratio  # alpha log1p(x)
        base = np.where(np.isfinite(x), base, (m * m / v) * np.log1p(x))
        extra = extra_shape * np.log1p(x)  # the +1 of the in-medium shape
        depth = base + extra
    positive = (m > 0) & (d > 0)
    depth = np.where(positive, depth, 0.0)
    return np.where(np.isnan(depth), np.inf, depth)


def gamma_transmittance(
    mean: object, var: object, d: object, from_medium: bool = False
) -> np.ndarray:
    """(1 + m d / alpha)^(-alpha), alpha = m^2 / var (shape alpha + 1 when the path
    starts inside the medium). m in 1/m, var in 1/m^2, d in m; broadcasts."""
    m, v, dist = _arrays(mean=mean, var=var, d=d)
    m, v, dist = np.broadcast_arrays(m, v, dist)
    return np.exp(-_gamma_depth(m, v, dist, 1.0 if from_medium else 0.0))


def effective_extinction(mean: object, var: object, h: object) -> np.ndarray:
    """sigma_eff = (alpha / h) log1p(m h / alpha) (1/m): the exponential extinction that
    reproduces the gamma law over a step of h m; -> mean as var -> 0."""
    m, v, step = _arrays(mean=mean, var=var, h=h)
    m, v, step = np.broadcast_arrays(m, v, step)
    if np.any(step <= 0):
        raise InputError("h must be > 0 m")
    depth = _gamma_depth(m, v, step, 0.0)
    return np.where(np.isfinite(depth), depth / step, m)


# --- Ground truth: explicit rays through the fiber capsules -------------------------------


def _frame_along(direction: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) whose first row is ``direction``: x' = R x puts it on +x."""
    helper = np.array([0.0, 0.0, 1.0]) if abs(direction[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(direction, helper)
    u /= np.linalg.norm(u)
    return np.stack([direction, u, np.cross(direction, u)])


@dataclass(frozen=True)
class SegmentSpheres:
    """Each segment's bounding sphere (``segment_spheres``): ``centre`` (n, 3) and
    ``radius`` (n,) float32, m, the radius padded past float32's rounding of the
    centre; ``cell`` (m) the radii's 99th percentile and ``wide`` the segments whose
    sphere is wider; made once for the rays of many directions."""

    centre: np.ndarray
    radius: np.ndarray
    cell: float
    wide: np.ndarray


def segment_spheres(segments: Segments) -> SegmentSpheres:
    """The spheres about each segment's midpoint holding its capsule: half its length
    plus its radius, padded by 4 float32 ulps of the centre's largest coordinate."""
    start = np.asarray(segments.start, dtype=np.float64)
    end = np.asarray(segments.end, dtype=np.float64)
    centre = 0.5 * (start + end)
    reach = 0.5 * np.linalg.norm(end - start, axis=1) + segments.radius
    pad = 4.0 * np.finfo(np.float32).eps * np.abs(centre).max(initial=0.0) + 1e-12
    radius = (reach + pad).astype(np.float32)
    k = int(0.99 * (len(radius) - 1))
    cell = float(np.partition(radius, k)[k]) if len(radius) else 1.0
    return SegmentSpheres(centre.astype(np.float32), radius, cell, np.flatnonzero(radius > cell))


def _near_some_ray(
    spheres: SegmentSpheres, rot: np.ndarray, o: np.ndarray, max_distance: float
) -> np.ndarray:
    """Indices of the segments whose sphere some ray (rotated origins ``o`` along +x,
    ``max_distance`` long) may pass within: across the rays, the sphere's square
    (half-side its radius) holding a ray's (y, z); along them, within their reach. The
    rays are marked on cells of the spheres' ``cell``, dilated by one cell, and each
    sphere reads its centre's cell (the ``wide`` ones are kept). A superset of what
    ``_along_x`` and ``_column_pairs`` keep, at a float32 product per segment (a knit
    patch's 1.9 M segments against 2500 rays a direction, 8 directions on 2 threads:
    3.65 -> 1.85 s, 17 % of the segments left to them)."""
    cell = spheres.cell
    across = o[:, 1:]
    base = across.min(0) - 2.0 * cell
    cells = np.floor((across.max(0) - base) / cell).astype(np.int64) + 3
    if cells.prod() > _FILTER_CELLS:  # rays spread far wider than the segments: no filter
        candidates = np.arange(len(spheres.radius))
    else:
        occupied = np.zeros(cells, dtype=bool)
        at = np.floor((across - base) / cell).astype(np.int64)
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                occupied[at[:, 0] + dy, at[:, 1] + dz] = True
        g = (spheres.centre @ rot[1:].T.astype(np.float32) - base.astype(np.float32)) / np.float32(
            cell
        )
        inside = np.flatnonzero(
            (g[:, 0] >= 0) & (g[:, 0] < cells[0]) & (g[:, 1] >= 0) & (g[:, 1] < cells[1])
        )
        at_centre = g[inside].astype(np.int32)
        near = inside[occupied[at_centre[:, 0], at_centre[:, 1]]]
        candidates = np.union1d(near, spheres.wide)
    x = spheres.centre[candidates] @ rot[0].astype(np.float32)
    reach = spheres.radius[candidates]
    along = (x + reach >= o[:, 0].min()) & (x - reach <= o[:, 0].max() + max_distance)
    return candidates[along]


def _along_x(
    segments: Segments,
    origins: np.ndarray,
    direction: Sequence[float],
    max_distance: float,
    spheres: "SegmentSpheres | None" = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Origins and capsule ends rotated so that ``direction`` is +x, and the radii,
    keeping only the segments some ray can reach within ``max_distance`` (first the
    ones near a ray, ``_near_some_ray``, from ``spheres`` or the segments' own)."""
    rot = _frame_along(unit_direction(direction))
    o = np.asarray(origins, dtype=np.float64) @ rot.T
    near = _near_some_ray(spheres or segment_spheres(segments), rot, o, max_distance)
    a, b, r = segments.start[near] @ rot.T, segments.end[near] @ rot.T, segments.radius[near]
    lo_x, hi_x = np.minimum(a[:, 0], b[:, 0]) - r, np.maximum(a[:, 0], b[:, 0]) + r
    keep = (hi_x >= o[:, 0].min()) & (lo_x <= o[:, 0].max() + max_distance)
    return o, a[keep], b[keep], r[keep]


def _column_pairs(
    o: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray, chunk_pairs: int
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Candidate (ray, capsule) pairs for rays along +x: capsules are binned into
    columns of the (y, z) plane covering their extent, and each ray is paired with its
    column's capsules (every capsule a ray comes within its radius of is among them).
    Yields chunks of about ``chunk_pairs`` pairs, grouped by ray: the rays, their pair
    counts, and per pair its ray and capsule index."""
    seg_lo = np.minimum(a[:, 1:], b[:, 1:]) - r[:, None]
    seg_hi = np.maximum(a[:, 1:], b[:, 1:]) + r[:, None]
    near = np.flatnonzero(_boxes_holding_a_point(seg_lo, seg_hi, o[:, 1:]))
    seg_lo, seg_hi = seg_lo[near], seg_hi[near]
    cell = max(float(np.median(seg_hi - seg_lo)), 1e-12) if len(near) else 1.0
    base = np.minimum(seg_lo.min(0, initial=np.inf), o[:, 1:].min(0))
    c_lo = np.floor((seg_lo - base) / cell).astype(np.int64)
    c_hi = np.floor((seg_hi - base) / cell).astype(np.int64)
    ray_cell = np.floor((o[:, 1:] - base) / cell).astype(np.int64)
    ny = int(max(c_hi[:, 0].max(initial=0), ray_cell[:, 0].max())) + 1
    span = c_hi - c_lo + 1
    counts = span[:, 0] * span[:, 1]
    seg_of = np.repeat(np.arange(len(near)), counts)
    local = np.arange(len(seg_of)) - np.repeat(np.cumsum(counts) - counts, counts)
    cy = c_lo[seg_of, 0] + local % span[seg_of, 0]
    cz = c_lo[seg_of, 1] + local // span[seg_of, 0]
    cell_key = cz * ny + cy
    order = np.argsort(cell_key, kind="stable")
    cell_key, seg_of = cell_key[order], seg_of[order]
    ray_key = ray_cell[:, 1] * ny + ray_cell[:, 0]
    begin = np.searchsorted(cell_key, ray_key, "left")
    per_ray = np.searchsorted(cell_key, ray_key, "right") - begin
    start = 0
    while start < len(o):
        cum = np.cumsum(per_ray[start:])
        stop = start + max(1, int(np.searchsorted(cum, chunk_pairs)))
        rays = np.arange(start, stop)
        n_pairs = per_ray[rays]
        ray_of = np.repeat(rays, n_pairs)
        offset = np.arange(len(ray_of)) - np.repeat(np.cumsum(n_pairs) - n_pairs, n_pairs)
        yield rays, n_pairs, ray_of, near[seg_of[begin[ray_of] + offset]]
        start = stop


_FILTER_CELLS = 1 << 22  # cells of the point-count grid at most (16 MiB of counts)


def _boxes_holding_a_point(lo: np.ndarray, hi: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which boxes (2D, rows of ``lo``-``hi``) may hold one of ``points``: the points
    counted on a grid of cells about a box's median size (coarser where that grid
    would pass ``_FILTER_CELLS``), and each box's count over the cells it touches read
    from the counts' summed-area table. Conservative: a box holding a point is never
    dropped. Most fiber segments pass between sparse rays, so this keeps few."""
    if len(lo) == 0:
        return np.zeros(0, dtype=bool)
    base = np.minimum(lo.min(0), points.min(0))
    span = np.maximum(hi.max(0), points.max(0)) - base
    cell = max(float(np.median(hi - lo)), float(np.sqrt(np.prod(span) / _FILTER_CELLS)), 1e-12)
    cells = np.floor(span / cell).astype(np.int64) + 1
    at = np.floor((points - base) / cell).astype(np.int64)
    table = np.zeros(cells + 1, dtype=np.int32)
    np.add.at(table, (at[:, 0] + 1, at[:, 1] + 1), 1)
    table = table.cumsum(0).cumsum(1)
    c_lo = np.floor((lo - base) / cell).astype(np.int64)
    c_hi = np.floor((hi - base) / cell).astype(np.int64) + 1
    count = (
        table[c_hi[:, 0], c_hi[:, 1]]
        - table[c_lo[:, 0], c_hi[:, 1]]
        - table[c_hi[:, 0], c_lo[:, 1]]
        + table[c_lo[:, 0], c_lo[:, 1]]
    )
    return count > 0


def _least_over_pairs(
    segments: Segments,
    origins: np.ndarray,
    direction: Sequence[float],
    max_distance: float,
    chunk_pairs: int,
    value: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    spheres: "SegmentSpheres | None" = None,
) -> np.ndarray:
    """Per ray the least ``value(o, a, b, r)`` (rows of ray origins and capsules, in
    the frame where the rays run along +x) over its candidate capsules
    (``_column_pairs``); inf for a ray with none. ``spheres``: the segments' own
    (``segment_spheres``), when made once for many calls."""
    o, a, b, r = _along_x(segments, origins, direction, max_distance, spheres)
    least = np.full(len(o), np.inf)
    for rays, n_pairs, ray_of, seg in _column_pairs(o, a, b, r, chunk_pairs):
        values = value(o[ray_of], a[seg], b[seg], r[seg])
        busy = n_pairs > 0
        if np.any(busy):  # pairs are grouped by ray: one reduction per ray
            least[rays[busy]] = np.minimum.reduceat(values, (np.cumsum(n_pairs) - n_pairs)[busy])
    return least


def first_hits(
    segments: Segments,
    origins: np.ndarray,
    direction: Sequence[float],
    max_distance: float,
    chunk_pairs: int = 4_000_000,
) -> np.ndarray:
    """Distance (m) from each origin along ``direction`` to the first fiber capsule it
    meets (0 if it starts inside one, inf if none within ``max_distance``).

    Capsules are the segments swept by their radius (cylinder plus end spheres)."""
    hits = _least_over_pairs(
        segments, origins, direction, max_distance, chunk_pairs, _ray_capsule_x
    )
    return np.where(hits <= max_distance, hits, np.inf)


def clearances(
    segments: Segments,
    origins: np.ndarray,
    direction: Sequence[float],
    max_distance: float,
    chunk_pairs: int = 4_000_000,
    spheres: "SegmentSpheres | None" = None,
) -> np.ndarray:
    """Per ray (from each origin along ``direction``, ``max_distance`` long) the least
    over the capsules of (distance from the ray to the capsule's axis segment) /
    (its radius): the ray meets a capsule iff this is <= 1, and meets the capsules
    with radii scaled by f <= 1 iff it is <= f - so one pass answers every f. Values
    above 1 are lower bounds only (capsules beyond their radius are not all seen);
    inf where no capsule is near."""
    return _least_over_pairs(
        segments,
        origins,
        direction,
        max_distance,
        chunk_pairs,
        lambda o, a, b, r: _ray_segment_distance_x(o, a, b, max_distance) / r,
        spheres,
    )


def _ray_segment_distance_x(
    o: np.ndarray, a: np.ndarray, b: np.ndarray, length: float
) -> np.ndarray:
    """Least distance (m) between the segments o + s e_x (0 <= s <= ``length``) and
    a + t (b - a) (0 <= t <= 1), row by row: the unclamped closest pair of the two
    lines (s, t from the zero gradient of the squared distance), s clamped, then t,
    and s again against a clamped t."""
    n = b - a
    rel = o - a
    e = np.maximum(np.einsum("ij,ij->i", n, n), 1e-300)
    nx, f, c = n[:, 0], np.einsum("ij,ij->i", n, rel), rel[:, 0]
    denom = e - nx * nx  # >= 0: |e_x x n|^2
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * e, (nx * f - c * e) / denom, 0.0)
    s = np.clip(s, 0.0, length)
    t = (f + s * nx) / e
    s = np.where(t < 0.0, np.clip(-c, 0.0, length), s)
    s = np.where(t > 1.0, np.clip(nx - c, 0.0, length), s)
    t = np.clip(t, 0.0, 1.0)
    gap = rel - t[:, None] * n
    gap[:, 0] += s
    return np.sqrt(np.einsum("ij,ij->i", gap, gap))


def _ray_capsule_x(o: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    """First t >= 0 where o + t e_x enters the capsule (a, b, r); 0 if o is inside, inf
    if never. Cylinder: |perp(o + t e_x - a)|^2 = r^2 with the axial parameter in
    [0, 1]; caps: spheres at a and b."""
    n = b - a
    m = o - a
    nn = np.einsum("ij,ij->i", n, n)
    nd, md = n[:, 0], np.einsum("ij,ij->i", m, n)
    mm = np.einsum("ij,ij->i", m, m)
    qa = nn - nd * nd  # t^2 coefficient (times nn)
    qb = nn * m[:, 0] - md * nd  # half the t coefficient
    qc = nn * (mm - r * r) - md * md
    best = np.full(len(o), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = qb * qb - qa * qc
        t_cyl = (-qb - np.sqrt(np.maximum(disc, 0.0))) / qa
        t_cyl = np.where((disc >= 0) & (qa > 0), np.maximum(t_cyl, 0.0), np.inf)
        s = (md + t_cyl * nd) / nn
        t_exit = (-qb + np.sqrt(np.maximum(disc, 0.0))) / qa
        ok = np.isfinite(t_cyl) & (s >= 0) & (s <= 1) & (t_exit >= 0)
    best = np.where(ok, t_cyl, best)
    for centre in (a, b):
        c = o - centre
        cb = c[:, 0]
        cc = np.einsum("ij,ij->i", c, c) - r * r
        disc = cb * cb - cc
        root = np.sqrt(np.maximum(disc, 0.0))
        t_in, t_out = -cb - root, -cb + root
        t = np.where((disc >= 0) & (t_out >= 0), np.maximum(t_in, 0.0), np.inf)
        best = np.minimum(best, t)
    return best


def explicit_transmittance(hits: np.ndarray, distances: object) -> np.ndarray:
    """Fraction of rays unblocked at each distance (m), from ``first_hits``."""
    d = np.asarray(distances, dtype=np.float64)
    return (hits[None, :] > d[:, None]).mean(axis=1)


def void_origins(
    segments: Segments, grid: VoxelGrid, count: int, rng: np.random.Generator, min_mean: float = 0.0
) -> np.ndarray:
    """``count`` ray origins uniform in the occupied voxels whose mean extinction
    exceeds ``min_mean``, outside every fiber (rejection against the capsules)."""
    eligible = grid.ijk[grid.sigma_mean > min_mean]
    if len(eligible) == 0:
        raise InputError("no occupied voxel to start rays in")
    kept: list[np.ndarray] = []
    total = 0
    while total < count:
        n = 2 * (count - total) + 16
        cells = eligible[rng.integers(len(eligible), size=n)]
        points = grid.origin_m + (cells + rng.random((n, 3))) * grid.voxel_size_m
        inside = first_hits(segments, points, (1.0, 0.0, 0.0), 0.0) == 0.0
        kept.append(points[~inside])
        total += int(np.sum(~inside))
    return np.concatenate(kept)[:count]


# --- Model transmittance along the same rays through the voxel grid -----------------------


def grid_transmittance(
    mean: np.ndarray,
    var: np.ndarray,
    grid: VoxelGrid,
    origins: np.ndarray,
    direction: Sequence[float],
    distances: object,
    steps_per_voxel: int = 16,
) -> dict[str, np.ndarray]:
    """Mean transmittance over the rays at each distance under three laws, with
    per-voxel (``mean``, ``var``) aligned with ``grid.ijk`` (piecewise constant):

    * ``beer_lambert``: exp(-sum m l);
    * ``gamma``: product over the voxels crossed of the gamma law for the chord l
      through each (the extinction of one voxel is one Gamma variable);
    * ``gamma_cycles``: exp(-sum sigma_eff(h) l), what Cycles computes with the
      effective extinction at the voxel scale h.
    Rays are marched in steps of h / ``steps_per_voxel`` (midpoint rule).
    """
    w = unit_direction(direction)
    d = np.asarray(distances, dtype=np.float64)
    h = grid.voxel_size_m
    step = h / steps_per_voxel
    n_steps = int(np.ceil(d.max() / step))
    m_dense = grid.dense(mean.astype(np.float64))
    v_dense = grid.dense(var.astype(np.float64))
    s_eff = grid.dense(effective_extinction(mean, var, h).astype(np.float64))
    out = {key: np.zeros(len(d)) for key in ("beer_lambert", "gamma", "gamma_cycles")}
    t_mid = (np.arange(n_steps) + 0.5) * step
    for chunk in np.array_split(np.arange(len(origins)), max(1, len(origins) // 512)):
        pos = origins[chunk, None, :] + t_mid[None, :, None] * w
        idx = np.floor((pos - grid.origin_m) / h).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < np.array(grid.shape)), axis=-1)
        idx = np.clip(idx, 0, np.array(grid.shape) - 1)
        key = (idx[..., 0] * grid.shape[1] + idx[..., 1]) * grid.shape[2] + idx[..., 2]
        key = np.where(inside, key, -1)
        flat = tuple(idx[..., a] for a in range(3))
        m = np.where(inside, m_dense[flat], 0.0)
        v = np.where(inside, v_dense[flat], 0.0)
        se = np.where(inside, s_eff[flat], 0.0)
        depth_bl = np.cumsum(m * step, axis=1)
        depth_eff = np.cumsum(se * step, axis=1)
        # Gamma per voxel run: chord so far in the current voxel, completed runs summed.
        new_run = np.ones_like(key, dtype=bool)
        new_run[:, 1:] = key[:, 1:] != key[:, :-1]
        run_start = np.maximum.accumulate(np.where(new_run, np.arange(n_steps)[None], 0), axis=1)
        chord = (np.arange(n_steps)[None] - run_start + 1) * step
        f = _gamma_depth(m, v, chord, 0.0)
        run_end = np.ones_like(new_run)
        run_end[:, :-1] = new_run[:, 1:]
        completed = np.cumsum(np.where(run_end, f, 0.0), axis=1) - np.where(run_end, f, 0.0)
        depth_gamma = completed + f
        at = np.clip(np.round(d / step).astype(int) - 1, 0, n_steps - 1)
        for name, depth in (
            ("beer_lambert", depth_bl),
            ("gamma", depth_gamma),
            ("gamma_cycles", depth_eff),
        ):
            tau = np.where(d[None] > 0, depth[:, at], 0.0)
            out[name] += np.exp(-tau).sum(axis=0)
    return {name: total / len(origins) for name, total in out.items()}
