"""Monte-Carlo light transport through an infinitely long fiber extruded from a profile.

Geometry is 2-D (the profile, ``crosssection.CrossSection``) while directions stay 3-D:
a ray with unit direction d = (dx, dy, dz) moves in the profile plane along
(dx, dy) / c, c = |(dx, dy)|, and a 2-D distance t is a 3-D path length t / c.

Boundary model. Every boundary is a rough dielectric V-cavity microsurface (the
poster's V-cavity model; Heitz & d'Eon 2014) whose facet normals follow the Beckmann
distribution of RMS slope m = tan(beta) ([AL16]; Walter et al. 2007). A ray meets a
visible facet (sample m ~ D(m)(m.n), pair it with its mirror image about n, pick one
in proportion to its projected area), reflects with the exact unpolarized Fresnel
probability F or refracts by Snell's law, and leaves unless the cavity's other facet
masks it (probability 1 - G1); a masked ray meets that other facet and scatters again.
Every path leaves the microsurface with its full throughput (energy is conserved
exactly) and masking on the way in and out makes the interface reciprocal.

Birefringence. Each path is born in one of the two linear polarization modes with
probability 1/2 and keeps it: the mode polarized along the fiber axis sees
eta_1 (eta_parallel), the other eta_2 (eta_perpendicular). This ignores the angular
dependence of the extraordinary index and mode mixing at interfaces, and is exact in
the isotropic limit eta_1 = eta_2 (then both modes are the same path).

Absorption mu_a (per unit of the normalized diameter, per RGB channel) acts on every
segment inside fiber material; lumens are air. Cuticle tilt (wool) tilts the outer
surface's normals by alpha toward +z. Paths end when they leave the fiber; after
``rr_start`` interface events Russian roulette with survival probability
min(1, max RGB throughput) (the weight divided by it, so it stays <= 1) ends absorbed
paths without bias; ``max_events`` caps paths trapped by total internal reflection in a
non-absorbing fiber, and the energy it drops is counted in ``TraceStats.capped``. Rays
that cuticle tilt ratchets toward the axis (each internal reflection off a tilted
scale turns them further) become guided along the fiber and end (``GUIDED_SIGMAS``).

Scattering order of a path = (number of interface events) - 1, so R = 0, TT = 1,
TRT = 2 for a simple fiber, and orders >= 3 are pooled in bin 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from ..fiber.crosssection import CrossSection, segment_points_and_normals
from .fresnel import fresnel_dielectric

EPS_T = 1e-7  # minimum 2-D distance to a next hit (normalized diameters)
# With cuticle tilt alpha, every internal reflection lowers d_z (the -2 alpha shift per
# internal reflection of Marschner et al. 2003), so light moving toward -z turns ever
# closer to the axis. Inside, |d.m| <= |d_xy| + sin(alpha) for facets m within
# GUIDED_SIGMAS RMS slopes of the mean normal; once that bound is below cos(theta_c +
# GUIDED_SIGMAS * atan(m_rms)) every wall hit is a total internal reflection and the ray
# is guided along the fiber, out of the local far field: it ends there and its energy
# is counted (a facet beyond 3 sigma, probability ~1e-4 per event, is ignored).
GUIDED_SIGMAS = 3.0
MICROSURFACE_TRIES = 16
ORDERS = 4  # R, TT, TRT, higher


@dataclass(frozen=True)
class Optics:
    """Optical inputs of a trace: the two principal IORs, the Beckmann RMS slope and the
    RGB absorption per unit normalized diameter (mu_a [1/m] * diameter [m])."""

    eta_parallel: float
    eta_perpendicular: float
    roughness: float
    mu_a: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rr_start: int = 12
    max_events: int = 2048


@dataclass
class TraceStats:
    """Counters of one trace (paths, hits, queried segments, numerical losses)."""

    rays: int = 0
    hits: int = 0
    segments: int = 0
    lost: int = 0
    capped: int = 0
    microsurface_capped: int = 0
    guided: int = 0
    guided_energy: float = 0.0
    extent: float = 0.0

    def add(self, other: "TraceStats") -> None:
        for name in (
            "rays",
            "hits",
            "segments",
            "lost",
            "capped",
            "microsurface_capped",
            "guided",
            "guided_energy",
        ):
            setattr(self, name, getattr(self, name) + getattr(other, name))


# ------------------------------------------------------------ line-space acceleration


@dataclass(frozen=True)
class LineGrid:
    """Candidate segments per cell of oriented-line space (angle alpha, offset rho).

    A 2-D ray lies on the line {x : n(alpha).x = rho}, n = (-sin alpha, cos alpha). A
    segment can meet any line of a cell only if its control hull's projection on n,
    widened by R * d_alpha / 2 for the angle spread, overlaps the cell's rho range; so
    each cell lists a conservative superset of the segments its lines can hit, and a
    ray tests only those (O(K) per segment instead of O(S)). The curve lies inside its
    control hull because all weights are positive.
    """

    n_angle: int
    n_offset: int
    radius: float
    cell_start: np.ndarray  # (n_angle * n_offset,) int32 offsets into ``segments``
    cell_count: np.ndarray  # (n_angle * n_offset,) int32 candidates per cell
    segments: np.ndarray  # flat candidate segment indices, cell by cell
    segment_data: np.ndarray  # (S, 7): p0, p1, p2, w

    @cached_property
    def segment_columns(self) -> tuple[np.ndarray, ...]:
        """p0x, p0y, p1x, p1y, p2x, p2y, w as separate contiguous arrays."""
        return tuple(np.ascontiguousarray(self.segment_data[:, k]) for k in range(7))

    @property
    def mean_candidates(self) -> float:
        return float(self.cell_count.mean())


def build_line_grid(section: CrossSection, n_angle: int = 1024, n_offset: int = 1024) -> LineGrid:
    """Rasterize every segment into line space (vectorized over angle bins)."""
    radius = section.bounding_radius * 1.0001
    d_alpha = 2.0 * np.pi / n_angle
    d_rho = 2.0 * radius / n_offset
    alpha = (np.arange(n_angle) + 0.5) * d_alpha - np.pi
    normal = np.stack([-np.sin(alpha), np.cos(alpha)], axis=1)  # (A, 2)
    hull = np.stack([section.p0, section.p1, section.p2], axis=1)  # (S, 3, 2)
    proj = np.einsum("ad,skd->ask", normal, hull)  # (A, S, 3)
    pad = radius * d_alpha / 2.0 + 1e-12
    lo = np.floor((proj.min(axis=2) - pad + radius) / d_rho).astype(np.int64)
    hi = np.floor((proj.max(axis=2) + pad + radius) / d_rho).astype(np.int64)
    lo, hi = np.clip(lo, 0, n_offset - 1), np.clip(hi, 0, n_offset - 1)
    span = (hi - lo + 1).ravel()
    a_idx = np.repeat(np.repeat(np.arange(n_angle), section.segment_count), span)
    s_idx = np.repeat(np.tile(np.arange(section.segment_count), n_angle), span)
    start = np.repeat(lo.ravel(), span)
    offset_in_run = np.arange(span.sum()) - np.repeat(np.cumsum(span) - span, span)
    cell = a_idx * n_offset + start + offset_in_run
    order = np.argsort(cell, kind="stable")
    counts = np.bincount(cell, minlength=n_angle * n_offset)
    data = np.concatenate([section.p0, section.p1, section.p2, section.w[:, None]], axis=1)
    return LineGrid(
        n_angle,
        n_offset,
        radius,
        (np.cumsum(counts) - counts).astype(np.int32),
        counts.astype(np.int32),
        s_idx[order].astype(np.int32),
        np.ascontiguousarray(data),
    )


_GRIDS: dict[str, LineGrid] = {}


def line_grid(section: CrossSection) -> LineGrid:
    """The (memoized) line grid of a profile."""
    key = section.digest()
    if key not in _GRIDS:
        _GRIDS[key] = build_line_grid(section)
    return _GRIDS[key]


def intersect(
    grid: LineGrid, origin: np.ndarray, direction: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest boundary hit ahead of each 2-D ray (unit ``direction``).

    Returns (t, segment, u): 2-D distance (inf where the ray leaves), segment index and
    curve parameter. Solves the quadratic n.(B(u) - o) = 0 of each candidate
    (rational quadratic Bezier B) in closed form, on the flat list of (ray, candidate)
    pairs so padding costs nothing.
    """
    n = len(origin)
    dx, dy = direction[:, 0], direction[:, 1]
    ox, oy = origin[:, 0], origin[:, 1]
    alpha = np.arctan2(dy, dx) + np.pi  # the grid's angle bins start at -pi
    a = np.minimum((alpha * (grid.n_angle / (2.0 * np.pi))).astype(np.int64), grid.n_angle - 1)
    rho = dx * oy - dy * ox
    i = np.floor((rho + grid.radius) * (grid.n_offset / (2.0 * grid.radius))).astype(np.int64)
    inside = (i >= 0) & (i < grid.n_offset)
    cell = a * grid.n_offset + np.clip(i, 0, grid.n_offset - 1)
    count = np.where(inside, np.take(grid.cell_count, cell), 0)
    best_t = np.full(n, np.inf)
    best_seg = np.zeros(n, dtype=np.int64)
    best_u = np.zeros(n)
    ray = np.repeat(np.arange(n), count)
    if len(ray) == 0:
        return best_t, best_seg, best_u
    first = np.cumsum(count) - count
    slot = np.repeat(np.take(grid.cell_start, cell) - first, count) + np.arange(len(ray))
    seg = np.take(grid.segments, slot)
    p0x, p0y, p1x, p1y, p2x, p2y, w = (np.take(column, seg) for column in grid.segment_columns)
    ox, oy, ddx, ddy = (np.take(v, ray) for v in (ox, oy, dx, dy))
    for px in (p0x, p1x, p2x):
        px -= ox
    for py in (p0y, p1y, p2y):
        py -= oy
    c0 = ddx * p0y - ddy * p0x
    c1 = w * (ddx * p1y - ddy * p1x)
    c2 = ddx * p2y - ddy * p2x
    s0 = ddx * p0x + ddy * p0y
    s1 = w * (ddx * p1x + ddy * p1y)
    s2 = ddx * p2x + ddy * p2y
    qa = c0 - 2.0 * c1 + c2
    qb = 2.0 * (c1 - c0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        disc = qb * qb - 4.0 * qa * c0
        real = disc >= 0.0
        root = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (qb + np.copysign(root, qb))
        linear = np.abs(qa) <= 1e-12 * (np.abs(qb) + np.abs(c0))
        roots = (np.where(linear, -c0 / qb, q / qa), np.where(linear, np.inf, c0 / q))
        # t(u) = N(u) / W(u) in the power basis; W = 1 + 2 (w - 1) u (1 - u) > 0, and a
        # root in [0, 1] (never NaN) gives a finite t.
        n1, n2 = 2.0 * (s1 - s0), s0 - 2.0 * s1 + s2
        w1 = 2.0 * (w - 1.0)
        ts = []
        for u in roots:
            t = (s0 + u * (n1 + u * n2)) / (1.0 + w1 * (u * (1.0 - u)))
            ok = real & (u >= 0.0) & (u <= 1.0) & (t > EPS_T)
            ts.append(np.where(ok, t, np.inf))
    second = ts[1] < ts[0]
    t_pair = np.where(second, ts[1], ts[0])
    u_pair = np.where(second, roots[1], roots[0])
    rays_with_pairs = np.flatnonzero(count)
    best_t[rays_with_pairs] = np.minimum.reduceat(t_pair, np.take(first, rays_with_pairs))
    winner = np.flatnonzero(np.isfinite(t_pair) & (t_pair == np.take(best_t, ray)))
    hit_ray = np.take(ray, winner)
    best_seg[hit_ray] = np.take(seg, winner)
    best_u[hit_ray] = np.take(u_pair, winner)
    return best_t, best_seg, best_u


def boundary_points(
    grid: LineGrid, segment: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Points B(u) (N, 2) on ``segment`` and their unit normals (material -> air) as
    3-D vectors (N, 3) with z = 0, from the grid's segment columns
    (``crosssection.segment_points_and_normals``)."""
    columns = (np.take(c, segment) for c in grid.segment_columns)
    x, y, nx, ny = segment_points_and_normals(*columns, u)
    point = np.empty((len(u), 2))
    point[:, 0], point[:, 1] = x, y
    normal = np.zeros((len(u), 3))
    normal[:, 0], normal[:, 1] = nx, ny
    return point, normal


# ------------------------------------------------------------------ interface physics


def _orthonormal_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing n (N, 3) to an orthonormal frame (Duff et al. 2017)."""
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t1 = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    t2 = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t1, t2


def sample_visible_facet(
    n: np.ndarray, d: np.ndarray, roughness: float, rng: np.random.Generator
) -> np.ndarray:
    """V-cavity visible microfacet normals (Beckmann, RMS slope ``roughness``) for rays
    ``d`` arriving at a surface whose normal ``n`` faces them (d.n < 0)."""
    if roughness <= 0.0:
        return n
    u = rng.random((len(n), 3))
    tan2 = -roughness * roughness * np.log1p(-u[:, 0])
    cos_t = 1.0 / np.sqrt(1.0 + tan2)
    sin_t = np.sqrt(tan2) * cos_t
    phi = 2.0 * np.pi * u[:, 1]
    t1, t2 = _orthonormal_basis(n)
    lat1, lat2 = sin_t * np.cos(phi), sin_t * np.sin(phi)
    # The facet m = cos_t n + lateral and its mirror cos_t n - lateral, seen by d:
    normal_part = cos_t * np.einsum("ij,ij->i", d, n)
    lateral_part = lat1 * np.einsum("ij,ij->i", d, t1) + lat2 * np.einsum("ij,ij->i", d, t2)
    seen = np.maximum(-(normal_part + lateral_part), 0.0)
    seen_mirror = np.maximum(-(normal_part - lateral_part), 0.0)
    # A distribution centred off the geometric normal (cuticle tilt) can leave a grazing
    # ray no visible facet of the pair: it then meets the mean surface (no lateral part).
    hidden = (seen + seen_mirror) <= 0.0
    sign = np.where(u[:, 2] * (seen + seen_mirror) < seen, 1.0, -1.0)
    sign[hidden] = 0.0
    cos_t[hidden] = 1.0
    lat1 *= sign
    lat2 *= sign
    return cos_t[:, None] * n + lat1[:, None] * t1 + lat2[:, None] * t2


def vcavity_escape(o: np.ndarray, m: np.ndarray, n: np.ndarray) -> np.ndarray:
    """V-cavity masking G1(o, m) = min(1, 2 (m.n)(o.n) / (o.m)) (Heitz & d'Eon 2014):
    the probability that a ray leaving facet m in direction o clears the cavity's
    other facet; 0 when o points below the mean surface n."""
    o_n = np.einsum("ij,ij->i", o, n)
    o_m = np.einsum("ij,ij->i", o, m)
    m_n = np.einsum("ij,ij->i", m, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        g1 = np.where(o_m > 0.0, 2.0 * m_n * o_n / o_m, 1.0)
    return np.where(o_n > 0.0, np.clip(g1, 0.0, 1.0), 0.0)


def scatter_at_interface(
    d: np.ndarray,
    n_facing: np.ndarray,
    g_facing: np.ndarray,
    eta_rel: np.ndarray,
    in_material: np.ndarray,
    roughness: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, int]:
    """One interface event on a V-cavity microsurface: the ray meets a visible facet,
    reflects (Fresnel probability) or refracts, and leaves if the cavity's other facet
    does not mask it (``vcavity_escape``); otherwise it meets that other facet (the
    facet's mirror image about the mean normal) and scatters again. Escape in both
    directions makes the interface reciprocal, and every path leaves with its full
    weight, so it conserves energy.

    ``n_facing`` (the mean facet normal, tilted by cuticle scales) and ``g_facing``
    (the profile's geometric normal) face the side the ray is on; ``eta_rel`` =
    n_other / n_this. A ray also stays until it moves away from the geometric surface,
    so a tilted mean normal never sends it to the wrong side.

    Returns the new directions, the new in-material flags and the number of rays forced
    out after ``MICROSURFACE_TRIES`` bounces.
    """
    facet = sample_visible_facet(n_facing, d, roughness, rng)
    event = _facet_event(d, n_facing, g_facing, eta_rel, in_material, facet, roughness, rng)
    d, n_f, g_f, eta, inside, m_side, done = event
    pending = np.flatnonzero(~done)
    for _ in range(MICROSURFACE_TRIES - 1):
        if len(pending) == 0:
            return d, inside, 0
        # Masked rays meet the cavity's other facet, seen from their side; if that one
        # faces away (tilted mean normal), they meet the geometric surface instead.
        dp, ns, gs = d[pending], n_f[pending], g_f[pending]
        if roughness > 0.0:
            ms = m_side[pending]
            other = 2.0 * np.einsum("ij,ij->i", ms, ns)[:, None] * ns - ms
            faces = np.einsum("ij,ij->i", dp, other) < 0.0
            other = np.where(faces[:, None], other, gs)
        else:
            other = gs
        event = _facet_event(dp, ns, gs, eta[pending], inside[pending], other, roughness, rng)
        d[pending], n_f[pending], g_f[pending], eta[pending], inside[pending] = event[:5]
        m_side[pending] = event[5]
        pending = pending[~event[6]]
    # Still trapped: mirror about the geometric normal (energy kept; counted, ~0).
    dp, gfp = d[pending], g_f[pending]
    d[pending] = dp - (2.0 * np.einsum("ij,ij->i", dp, gfp))[:, None] * gfp
    return d, inside, len(pending)


def _facet_event(
    d: np.ndarray,
    n_facing: np.ndarray,
    g_facing: np.ndarray,
    eta_rel: np.ndarray,
    in_material: np.ndarray,
    facet: np.ndarray,
    roughness: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, ...]:
    """One facet of a V-cavity: Fresnel choice of reflection or refraction, then whether
    the ray leaves the cavity. Returns the new direction, the facing normals (mean,
    geometric) and relative IOR of the side it is on, its in-material flag, the facet
    as seen from that side, and whether it left."""
    cos_i = np.clip(-np.einsum("ij,ij->i", d, facet), 0.0, 1.0)
    reflectance, cos_t = fresnel_dielectric(cos_i, eta_rel)
    crossed = rng.random(len(d)) >= reflectance
    inv_eta = 1.0 / eta_rel
    # reflected d + 2 cos_i m; refracted d / eta + (cos_i / eta - cos_t) m
    along_d = np.where(crossed, inv_eta, 1.0)
    along_m = np.where(crossed, cos_i * inv_eta - cos_t, 2.0 * cos_i)
    new_d = along_d[:, None] * d + along_m[:, None] * facet
    new_d /= np.sqrt(np.einsum("ij,ij->i", new_d, new_d))[:, None]
    side = np.where(crossed, -1.0, 1.0)[:, None]
    n_new, g_new, m_side = side * n_facing, side * g_facing, side * facet
    done = np.einsum("ij,ij->i", new_d, g_new) > 0.0
    if roughness > 0.0:
        done &= rng.random(len(d)) < vcavity_escape(new_d, m_side, n_new)
    eta_new = np.where(crossed, inv_eta, eta_rel)
    return new_d, n_new, g_new, eta_new, in_material ^ crossed, m_side, done


# ------------------------------------------------------------------------- tracing


@dataclass
class ExitRecords:
    """Directions (world frame), RGB weights and orders of paths leaving the fiber."""

    direction: list = field(default_factory=list)
    weight: list = field(default_factory=list)
    order: list = field(default_factory=list)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.direction:
            return np.zeros((0, 3)), np.zeros((0, 3), np.float32), np.zeros(0, np.int64)
        return (
            np.concatenate(self.direction),
            np.concatenate(self.weight),
            np.concatenate(self.order),
        )


@lru_cache(maxsize=32)
def _outline_points(section: CrossSection) -> np.ndarray:
    return np.concatenate(section.polyline(8))


def projected_extent(section: CrossSection, normal2: np.ndarray) -> tuple[float, float]:
    """[lo, hi] of the profile's projection on a 2-D unit normal (slightly widened)."""
    proj = _outline_points(section) @ normal2
    pad = 1e-3 * (proj.max() - proj.min())
    return float(proj.min() - pad), float(proj.max() + pad)


def _rotate_z(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=1)


@dataclass
class _Paths:
    """State of the paths in flight: 2-D position, 3-D direction, RGB weight, whether
    inside fiber material, interface events so far, and the path's IOR (its mode)."""

    pos: np.ndarray
    d: np.ndarray
    weight: np.ndarray
    inside: np.ndarray
    events: np.ndarray
    eta: np.ndarray

    def __len__(self) -> int:
        return len(self.pos)

    def _fields(self) -> tuple[np.ndarray, ...]:
        return self.pos, self.d, self.weight, self.inside, self.events, self.eta

    def select(self, rows: np.ndarray) -> "_Paths":
        """The paths at indices ``rows``."""
        return _Paths(*(np.take(a, rows, axis=0) for a in self._fields()))

    def join(self, other: "_Paths") -> "_Paths":
        pairs = zip(self._fields(), other._fields(), strict=True)
        return _Paths(*(np.concatenate([a, b]) for a, b in pairs))


def trace_incidence(
    section: CrossSection,
    optics: Optics,
    theta_i: float,
    psi: float,
    n_rays: int,
    rng: np.random.Generator,
    batch: int = 32768,
) -> tuple[ExitRecords, TraceStats]:
    """Trace ``n_rays`` paths of light arriving from direction
    omega_i = (cos theta_i, 0, sin theta_i) at a fiber rotated by ``psi`` about its
    axis (z), with offsets stratified over the fiber's projected width.

    Paths are traced as a stream: whenever fewer than half a ``batch`` are in flight,
    new ones are started, so long paths never leave the vectorized loop nearly empty.
    """
    grid = line_grid(section)
    stats = TraceStats(rays=n_rays)
    records = ExitRecords()
    travel_world = -np.array([[math.cos(theta_i), 0.0, math.sin(theta_i)]])
    travel = _rotate_z(travel_world, -psi)[0]
    c = math.hypot(travel[0], travel[1])
    if c < 1e-12:
        return records, stats
    d2 = travel[:2] / c
    normal2 = np.array([-d2[1], d2[0]])
    lo, hi = projected_extent(section, normal2)
    stats.extent = hi - lo

    def launch(first: int, count: int) -> _Paths:
        h = lo + (hi - lo) * (first + np.arange(count) + rng.random(count)) / n_rays
        eta = np.where(rng.random(count) < 0.5, optics.eta_parallel, optics.eta_perpendicular)
        return _Paths(
            h[:, None] * normal2 - d2 * (grid.radius + 1.0),
            np.repeat(travel[None], count, axis=0),
            np.ones((count, 3), np.float32),
            np.zeros(count, bool),
            np.zeros(count, np.int64),
            eta,
        )

    step = _Stepper(section, grid, optics, psi, rng, records, stats)
    paths, launched = launch(0, 0), 0
    while True:
        if len(paths) < batch // 2 and launched < n_rays:
            count = min(batch - len(paths), n_rays - launched)
            paths = paths.join(launch(launched, count))
            launched += count
        if len(paths) == 0:
            return records, stats
        paths = step(paths)


class _Stepper:
    """Advances every path in flight by one boundary event."""

    def __init__(self, section, grid, optics, psi, rng, records, stats):
        self.section, self.grid, self.optics = section, grid, optics
        self.psi, self.rng, self.records, self.stats = psi, rng, records, stats
        self.mu = np.asarray(optics.mu_a, dtype=np.float64)
        self.absorbs = bool(np.any(self.mu > 0.0))
        tilt = math.radians(section.cuticle_tilt_deg)
        self.tilt, self.cos_tilt, self.sin_tilt = tilt, math.cos(tilt), math.sin(tilt)

    def __call__(self, p: _Paths) -> _Paths:
        section, stats = self.section, self.stats
        c = np.maximum(np.hypot(p.d[:, 0], p.d[:, 1]), 1e-300)
        t, seg, u = intersect(self.grid, p.pos, p.d[:, :2] / c[:, None])
        stats.segments += len(p)
        miss = ~np.isfinite(t)
        leave = miss & ~p.inside & (p.events > 0)
        if np.any(leave):
            self.records.direction.append(_rotate_z(p.d[leave], self.psi))
            self.records.weight.append(p.weight[leave])
            self.records.order.append(np.minimum(p.events[leave] - 1, ORDERS - 1))
        stats.lost += int(np.count_nonzero(miss & p.inside))
        if miss.any():
            hit = np.flatnonzero(~miss)
            p = p.select(hit)
            t, seg, u, c = (np.take(a, hit) for a in (t, seg, u, c))
        stats.hits += int(np.count_nonzero(p.events == 0))
        if self.absorbs:
            rows = np.flatnonzero(p.inside)
            length = np.take(t, rows) / np.take(c, rows)
            p.weight[rows] *= np.exp(-length[:, None] * self.mu[None]).astype(np.float32)
        p.pos, geometric = boundary_points(self.grid, seg, u)
        shading = geometric
        if self.tilt:
            outer = ~section.hole[seg]
            shading = geometric.copy()
            shading[outer, :2] *= self.cos_tilt
            shading[outer, 2] = self.sin_tilt
        side = np.where(p.inside, -1.0, 1.0)[:, None]
        eta_rel = np.where(p.inside, 1.0 / p.eta, p.eta)
        g_facing = side * geometric
        n_facing = g_facing if shading is geometric else side * shading
        p.d, p.inside, forced = scatter_at_interface(
            p.d, n_facing, g_facing, eta_rel, p.inside, self.optics.roughness, self.rng
        )
        stats.microsurface_capped += forced
        p.events += 1
        if self.tilt:
            critical = np.arcsin(1.0 / p.eta) + GUIDED_SIGMAS * math.atan(self.optics.roughness)
            bound = np.cos(np.minimum(critical, math.pi / 2)) - self.sin_tilt
            guided = (
                p.inside
                & (p.d[:, 2] * self.sin_tilt < 0.0)
                & (np.hypot(p.d[:, 0], p.d[:, 1]) < bound)
            )
            if np.any(guided):
                stats.guided += int(np.count_nonzero(guided))
                stats.guided_energy += float(p.weight[guided].mean(axis=1).sum())
                p = p.select(np.flatnonzero(~guided))
        # Russian roulette after rr_start events; hard cap at max_events.
        roulette = p.events > self.optics.rr_start
        if np.any(roulette):
            survive = np.minimum(1.0, p.weight.max(axis=1)).astype(np.float64)
            alive = ~roulette | (self.rng.random(len(p)) < survive)
            boost = roulette & alive
            p.weight[boost] /= survive[boost, None].astype(np.float32)
            capped = p.events >= self.optics.max_events
            stats.capped += int(np.count_nonzero(capped & alive))
            p = p.select(np.flatnonzero(alive & ~capped))
        return p
