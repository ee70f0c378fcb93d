"""Procedural yarn geometry after Zhao, Luan and Bala 2016, "Fitting procedural yarn
models for realistic cloth rendering" (ACM TOG 35(4)) [ZLB16].

N plies twist about the yarn axis (ply twist 2 pi s / ply_pitch, handedness S or Z);
each ply is a bundle of fibers twisting about the ply axis (2 pi s / fiber_pitch, in
the ply's own frame). Fiber i gets a rest radius R_i drawn from the radial density
    p(R) = (1 - 2 eps) [(e - e^R) / (e - 1)]^beta + eps,   R in [0, 1] of the ply,
by rejection from points uniform in the disc, and migrates radially as its angle theta
advances: r(theta) = R_i [rho_min + (rho_max - rho_min) (cos(s_i theta + phase_i) + 1) / 2].
The ply cross-section is compressed to an ellipse (factors along and across the
yarn-radial direction). Ply radius follows from the fiber count and a packing
fraction: R_ply = r_fiber * sqrt(n / packing). Loop flyaways [ZLB16]: per ply, a
Poisson number of loops (``loop_density_per_m`` per metre of yarn) each lifts one
random fiber to ``loop_reach`` ply radii over ``loop_length_m`` of yarn (a cos^2
bump). Hair flyaways [ZLB16] (loose fiber ends): per ply a Poisson number
(``hair_density_per_m`` per metre) of short extra fibers, each starting inside the ply
surface and leaving it: its radius grows linearly from ``hair_start`` to ``hair_reach``
ply radii and its angle advances by ``hair_turn_rad`` over ``hair_length_m`` of yarn.

Defaults lie in the ranges [ZLB16] fitted on real yarns (eps 0-0.033, beta 0.2-0.46,
s_i 1.1-1.9, rho_min 0.85-0.95, rho_max 1); the silk thread of [AL16] has 3 x 90 fibers.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields, replace
from typing import Optional

import numpy as np

from ..base.errors import InputError
from ..base.validation import check_int, check_real
from ..fiber.fibers import FIBER_TYPES
from .paths import as_polyline, fabric_frames, is_closed, resample, rotation_minimizing_frames

# The most yarn-to-yarn spread of diameter (standard deviation of its logarithm): a
# few % is an even commercial yarn, 10 % a slubby hand-spun one.
MAX_DIAMETER_SPREAD = 0.3


@dataclass(frozen=True)
class YarnSpec:
    """Ply and fiber counts, twist pitches (m per turn) and handedness ('S' or 'Z');
    ``diameter_spread``: the yarn-to-yarn spread of diameter in a cloth (standard
    deviation of its logarithm, the set's mean tex kept; ``yarn_sets``).

    Defaults: the poster's silk thread has 3 plies x 90 fibers [AL16]; pitches are
    typical of sewing threads (ply twist ~ 400 turns/m, fibers ~ 3x that).
    """

    plies: int = 3
    fibers_per_ply: int = 90
    ply_pitch_m: float = 2.5e-3
    fiber_pitch_m: float = 0.8e-3
    handedness: str = "S"
    packing_fraction: float = 0.6
    samples_per_pitch: int = 24
    density_epsilon: float = 0.02
    density_beta: float = 0.3
    migration_rho_min: float = 0.9
    migration_rho_max: float = 1.0
    migration_s_min: float = 1.1
    migration_s_max: float = 1.9
    compression_radial: float = 1.0
    compression_tangential: float = 1.0
    loop_density_per_m: float = 200.0
    loop_reach: float = 1.4
    loop_length_m: float = 0.6e-3
    hair_density_per_m: float = 100.0
    hair_start: float = 0.9
    hair_reach: float = 2.5
    hair_length_m: float = 1.0e-3
    hair_turn_rad: float = 1.0
    hair_points: int = 8
    diameter_spread: float = 0.0

    def __post_init__(self) -> None:
        check_int("plies", self.plies, 1, 16)
        check_int("fibers_per_ply", self.fibers_per_ply, 1, 2000)
        check_real("ply_pitch_m", self.ply_pitch_m, 0.0, 1.0, low_open=True)
        check_real("fiber_pitch_m", self.fiber_pitch_m, 0.0, 1.0, low_open=True)
        check_real("packing_fraction", self.packing_fraction, 0.05, 0.9)
        check_int("samples_per_pitch", self.samples_per_pitch, 4, 256)
        if self.handedness not in ("S", "Z"):
            raise InputError(f"handedness must be 'S' or 'Z', got {self.handedness!r}")
        check_real("density_epsilon", self.density_epsilon, 0.0, 0.5)
        check_real("density_beta", self.density_beta, 0.0, 10.0)
        check_real("migration_rho_max", self.migration_rho_max, 0.0, 1.0, low_open=True)
        check_real("migration_rho_min", self.migration_rho_min, 0.0, self.migration_rho_max)
        check_real("migration_s_min", self.migration_s_min, 0.0, 100.0)
        check_real("migration_s_max", self.migration_s_max, self.migration_s_min, 100.0)
        check_real("compression_radial", self.compression_radial, 0.2, 1.0)
        check_real("compression_tangential", self.compression_tangential, 0.2, 1.0)
        check_real("loop_density_per_m", self.loop_density_per_m, 0.0, 1e5)
        check_real("loop_reach", self.loop_reach, 1.0, 10.0)
        check_real("loop_length_m", self.loop_length_m, 0.0, 1.0, low_open=True)
        check_real("hair_density_per_m", self.hair_density_per_m, 0.0, 1e5)
        check_real("hair_start", self.hair_start, 0.0, 1.0)
        check_real("hair_reach", self.hair_reach, self.hair_start, 20.0)
        check_real("hair_length_m", self.hair_length_m, 0.0, 1.0, low_open=True)
        check_real("hair_turn_rad", self.hair_turn_rad, -20.0, 20.0)
        check_int("hair_points", self.hair_points, 2, 64)
        check_real("diameter_spread", self.diameter_spread, 0.0, MAX_DIAMETER_SPREAD)

    def radial_density(self, r: np.ndarray) -> np.ndarray:
        """p(R) of [ZLB16] for R in [0, 1] of the ply radius (density per unit area)."""
        e = math.e
        core = np.clip((e - np.exp(r)) / (e - 1.0), 0.0, 1.0)
        return (1.0 - 2.0 * self.density_epsilon) * core**self.density_beta + self.density_epsilon

    def ply_radius_m(self, fiber_radius_m: float) -> float:
        """Radius of one ply's fiber bundle (m)."""
        return fiber_radius_m * math.sqrt(self.fibers_per_ply / self.packing_fraction)

    def ply_offset_m(self, fiber_radius_m: float) -> float:
        """Distance of each ply axis from the yarn axis: touching circles (m)."""
        if self.plies == 1:
            return 0.0
        return self.ply_radius_m(fiber_radius_m) / math.sin(math.pi / self.plies)

    def yarn_radius_m(self, fiber_radius_m: float) -> float:
        """Radius of the yarn envelope (m)."""
        return self.ply_offset_m(fiber_radius_m) + self.ply_radius_m(fiber_radius_m)

    def as_dict(self) -> dict[str, object]:
        """Plain-dict form (for presets and hashing)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def default_yarn(fiber_name: str, **overrides: object) -> YarnSpec:
    """The typical yarn for a fiber type (``fibers.FIBER_TYPES``), with ``overrides``."""
    if fiber_name not in FIBER_TYPES:
        raise InputError(f"fiber_type must be one of {sorted(FIBER_TYPES)}, got {fiber_name!r}")
    return YarnSpec(**{**dict(FIBER_TYPES[fiber_name].yarn), **overrides})


@dataclass(frozen=True)
class FiberBundle:
    """Fiber centerlines: ``points`` (n_fibers, n_points, 3) float32 in m, ``radius_m``
    (n_fibers,) float32, ``ply`` (n_fibers,) int32, a per-fiber ``random`` in [0, 1),
    ``flyaway`` (n_fibers,) int32: 0 regular, 1 a fiber with a loop, 2 a hair, and
    ``look`` (n_fibers,) int32: the fiber's look among its set's (its material slot;
    0 where the cloth has one look); on a surface, ``surface_uvh`` (n_fibers, n_points,
    3) float32: each point's UV and height (m) along the surface normal, what it is
    bound to (``surface.bundles_on_surface``; None for fibers not on a surface)."""

    points: np.ndarray
    radius_m: np.ndarray
    ply: np.ndarray
    random: np.ndarray
    flyaway: np.ndarray
    look: np.ndarray
    surface_uvh: "np.ndarray | None" = None

    def select(self, which: "np.ndarray | slice") -> "FiberBundle":
        """The bundle of the fibers ``which`` picks (a mask, indices or a slice)."""
        return FiberBundle(
            *(
                None if getattr(self, f.name) is None else getattr(self, f.name)[which]
                for f in fields(FiberBundle)
            )
        )

    def with_look(self, slot: int) -> "FiberBundle":
        """The bundle with every fiber of look ``slot``."""
        return replace(self, look=np.full(self.fiber_count, slot, dtype=np.int32))

    @property
    def fiber_count(self) -> int:
        return int(self.points.shape[0])

    @property
    def point_count(self) -> int:
        return int(self.points.shape[0] * self.points.shape[1])


@dataclass(frozen=True)
class _YarnAxis:
    """The yarn axis resampled along arc length s (m) with its frames, and the spec
    actually used (pitches rounded to whole turns on a closed path)."""

    points: np.ndarray
    s: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray
    spec: YarnSpec
    length: float
    closed: bool


# Points one yarn may hold (~20 bytes each while it is built, 16 in Blender): 2e7 is
# ~400 MB, a 30 cm silk thread at the default construction.
MAX_YARN_POINTS = 20_000_000


def axis_samples(polyline: np.ndarray, spec: YarnSpec) -> tuple[int, float]:
    """(samples along the yarn axis, axis length in m) for a validated polyline:
    ``spec.samples_per_pitch`` per shortest twist pitch."""
    length = float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
    pitch = min(spec.ply_pitch_m, spec.fiber_pitch_m)
    return max(2, int(math.ceil(length / pitch * spec.samples_per_pitch)) + 1), length


def estimated_points(polyline: np.ndarray, spec: YarnSpec) -> int:
    """Points of the regular fibers of a yarn along ``polyline`` (flyaways aside)."""
    return axis_samples(polyline, spec)[0] * spec.plies * spec.fibers_per_ply


def _yarn_axis(path: object, spec: YarnSpec) -> _YarnAxis:
    """The yarn axis of ``path`` (a polyline, or an axis already made for ``spec``)."""
    if isinstance(path, _YarnAxis):
        return path
    polyline = as_polyline(path)
    count, length = axis_samples(polyline, spec)
    points = estimated_points(polyline, spec)
    if points > MAX_YARN_POINTS:
        raise InputError(
            f"a yarn of {length:.3g} m at {min(spec.ply_pitch_m, spec.fiber_pitch_m):.3g} m "
            f"twist pitch x {spec.samples_per_pitch} samples and {spec.plies} x "
            f"{spec.fibers_per_ply} fibers needs {points:.3g} points, over the limit of "
            f"{MAX_YARN_POINTS:.3g} (yarn.MAX_YARN_POINTS); shorten the path or raise the pitch"
        )
    axis, s = resample(polyline, count)
    tangent, normal, binormal = rotation_minimizing_frames(axis)
    closed = is_closed(polyline)
    if closed:
        # A closed yarn must meet itself: whole numbers of ply and fiber turns and of
        # migration periods, and the frame's holonomy spread evenly along the loop.
        spec = closed_loop_spec(spec, length)
        normal, binormal = _close_frames(tangent, normal, binormal, s / length)
    return _YarnAxis(axis, s, normal, binormal, spec, length, closed)


def _ply_angle(spec: YarnSpec, ply: np.ndarray, s: np.ndarray) -> np.ndarray:
    """phi_j(s) = 2 pi j / N + h 2 pi s / ply_pitch: angle of ply j's axis (rad)."""
    h = 1.0 if spec.handedness == "S" else -1.0
    return 2.0 * np.pi * ply / spec.plies + h * 2.0 * np.pi * s / spec.ply_pitch_m


def _place(
    axis: np.ndarray,
    normal: np.ndarray,
    binormal: np.ndarray,
    phi: np.ndarray,
    local_x: np.ndarray,
    local_y: np.ndarray,
    offset: float,
) -> np.ndarray:
    """World points of fiber offsets (local_x, local_y) (m) in the frame of a ply whose
    axis sits ``offset`` m from the yarn axis at angle ``phi``; x is yarn-radial."""
    cos_p, sin_p = np.cos(phi), np.sin(phi)
    u = (offset + local_x) * cos_p - local_y * sin_p
    v = (offset + local_x) * sin_p + local_y * cos_p
    return axis + u[..., None] * normal + v[..., None] * binormal


def yarn_fibers(
    path: object,
    spec: YarnSpec,
    fiber_radius_m: float,
    seed: int = 0,
    section: Optional[tuple[float, float]] = None,
    every: int = 1,
) -> FiberBundle:
    """Fibers of a plied yarn whose axis follows the polyline ``path`` (m), loop
    flyaways included (hair flyaways: ``yarn_hairs``); with ``every`` = m > 1 only
    every m-th fiber (the same fibers, a subset: level-of-detail proxies), each as
    much wider as keeps the bundle's projected width (radius x n / kept).

    Ply j turns by phi_j(s) about the yarn axis; fiber i by theta_i(s) = theta_i0 +
    h * 2 pi s / fiber_pitch about its ply axis, at the migrating radius r_i(theta) of
    [ZLB16]; h = +1 for S twist, -1 for Z, s arc length. Deterministic for a ``seed``.
    ``section`` = (width, height) in m squeezes the round envelope into that ellipse
    (a yarn in a fabric: height along +z made perpendicular to the yarn, width across
    it), scaling each fiber's offset from the axis (``flatten_offsets``); in place of
    the width, a function of the axis points (n_s, 3) may give each point's reaches (l,
    r) (n_s, 2) along -X and +X (``paths.fabric_frames``): a section l + r wide, off the
    axis by (r - l) / 2, which the fibers fill at every turn of the plies (a knitted
    yarn's, ``knit_widths``; ``fill_section``).
    """
    radius = check_real("fiber_radius_m", fiber_radius_m, 0.0, 1e-3, low_open=True)
    yarn = _yarn_axis(path, spec)
    spec, s, length = yarn.spec, yarn.s, yarn.length
    h = 1.0 if spec.handedness == "S" else -1.0
    n_ply, n_fib = spec.plies, spec.fibers_per_ply
    rng = np.random.default_rng(seed)
    ply_radius = spec.ply_radius_m(radius)
    r_max = max(ply_radius - radius, 0.0)  # fiber centres stay inside
    n = n_ply * n_fib
    rest = _sample_rest_radii(spec, n, rng)  # R_i in [0, 1]
    theta0 = rng.uniform(0.0, 2.0 * np.pi, n)
    s_i = rng.uniform(spec.migration_s_min, spec.migration_s_max, n)
    if yarn.closed:  # whole migration periods per loop (closed_loop_spec made the pitch exact)
        turns = round(length / spec.fiber_pitch_m)
        s_i = np.round(s_i * turns) / turns
    phase = rng.uniform(0.0, 2.0 * np.pi, n)

    ply = np.repeat(np.arange(n_ply), n_fib)
    loops = _draw_loops(spec, s, ply, ply_radius, length, rng)
    chosen = np.arange(0, n, check_int("every", every, 1, n))
    rest, theta0, s_i, phase, ply = (a[chosen] for a in (rest, theta0, s_i, phase, ply))
    theta = theta0[:, None] + h * 2.0 * np.pi * s[None] / spec.fiber_pitch_m  # (n, n_s)
    span = spec.migration_rho_max - spec.migration_rho_min
    r = (
        r_max
        * rest[:, None]
        * (
            spec.migration_rho_min
            + span * 0.5 * (np.cos(s_i[:, None] * theta + phase[:, None]) + 1.0)
        )
    )
    flyaway = loops.lift(r, chosen)
    # Ply frame: x along the yarn-radial direction (compressed), y across it; the fiber
    # angle is measured in this frame, which turns with the ply [ZLB16].
    points = _place(
        yarn.points[None],
        yarn.normal[None],
        yarn.binormal[None],
        _ply_angle(spec, ply[:, None], s[None]),
        spec.compression_radial * r * np.cos(theta),
        spec.compression_tangential * r * np.sin(theta),
        spec.ply_offset_m(radius),
    )
    if section is not None and callable(section[0]):  # reaches (l, r): a knitted yarn's
        points = fill_section(points, yarn, radius, section[0](yarn.points), section[1])
    elif section is not None:
        envelope = 2.0 * spec.yarn_radius_m(radius)
        points = flatten_offsets(points, yarn.points, section[0] / envelope, section[1] / envelope)
    return FiberBundle(
        points=points.astype(np.float32),
        radius_m=np.full(len(chosen), radius * n / len(chosen), dtype=np.float32),
        ply=ply.astype(np.int32),
        random=rng.random(n)[chosen].astype(np.float32),
        flyaway=flyaway,
        look=np.zeros(len(chosen), dtype=np.int32),
    )


def flatten_offsets(
    points: np.ndarray, axis: np.ndarray, width_scale: float, height_scale: float
) -> np.ndarray:
    """Fiber points (n, n_s, 3) with their offsets from the ``axis`` samples (n_s, 3)
    scaled by ``height_scale`` along the fabric normal (+z made perpendicular to the
    axis) and by ``width_scale`` across the yarn in the fabric plane; along the axis
    unchanged."""
    tangent, up, across = fabric_frames(axis)
    offset = points - axis[None]
    along, height, width = (np.einsum("fsk,sk->fs", offset, e) for e in (tangent, up, across))
    return axis[None] + (
        along[..., None] * tangent[None]
        + height_scale * height[..., None] * up[None]
        + width_scale * width[..., None] * across[None]
    )


def ply_centres(
    yarn: "_YarnAxis", fiber_radius_m: float, across: np.ndarray, up: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """The ply axes' offsets from the yarn axis (m, each (plies, n_s)) along ``across``
    and ``up`` (unit, (n_s, 3): the yarn's ``fabric_frames``) at each axis sample, and
    the farthest a fiber centre sits from its ply's axis (m). They turn with the plies:
    two plies side by side at one sample stand one over the other a quarter turn on."""
    spec = yarn.spec
    phi = _ply_angle(spec, np.arange(spec.plies)[:, None], yarn.s[None])  # (plies, n_s)
    offset = spec.ply_offset_m(fiber_radius_m)
    inner = max(spec.ply_radius_m(fiber_radius_m) - fiber_radius_m, 0.0) * max(
        spec.compression_radial, spec.compression_tangential
    )
    offsets = []
    for e in (across, up):
        cos_e = np.einsum("sk,sk->s", yarn.normal, e)
        sin_e = np.einsum("sk,sk->s", yarn.binormal, e)
        offsets.append(offset * (np.cos(phi) * cos_e + np.sin(phi) * sin_e))
    return offsets[0], offsets[1], max(inner, fiber_radius_m)


_NODES = np.linspace(-1.0, 1.0, 513)


@functools.lru_cache(maxsize=16)
def _disc_projection_cdf(epsilon: float, beta: float) -> np.ndarray:
    """At ``_NODES`` x in [-1, 1]: the share of a ply's fiber centres (areal density
    p(R) of [ZLB16] in the unit disc, ``YarnSpec.radial_density`` with ``epsilon`` and
    ``beta``) at most x across."""
    x, y = np.meshgrid(_NODES, _NODES, indexing="ij")
    r = np.hypot(x, y)
    density = YarnSpec(density_epsilon=epsilon, density_beta=beta).radial_density
    column = np.where(r <= 1.0, density(np.minimum(r, 1.0)), 0.0).sum(axis=1)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (column[1:] + column[:-1]))])
    return cdf / cdf[-1]


# At _NODES x: the share of an ellipse's area at most x semi-axes across it.
_ELLIPSE_CDF = 0.5 + (_NODES * np.sqrt(1.0 - _NODES**2) + np.arcsin(_NODES)) / np.pi


def fill_section(
    points: np.ndarray,
    yarn: "_YarnAxis",
    fiber_radius_m: float,
    reaches: np.ndarray,
    height_m: float,
) -> np.ndarray:
    """Fiber points (n, n_s, 3) of the round yarn moved into a section of ``height_m``
    across the fabric that reaches (l, r) (m, (n_s, 2)) along -X and +X (a knitted
    yarn's: half-ellipses of half-height h / 2, ``knit_widths``), filling its width
    evenly at every turn of the plies, as a bulky yarn's fibers fill the room a loop
    leaves them.

    Across the yarn, each fiber keeps its rank: at each axis sample the share F(u) of
    the plies' fiber centres at most u across (each ply a disc of [ZLB16]'s density
    about its turning axis, ``ply_centres``) goes to the place the same share of an
    ellipse of semi-axes (l + r) / 2 and h / 2 (less a fiber radius) lies at (the map
    is monotone, so no fiber jumps past another), then (r - l) / 2 across; up, the
    fiber keeps its place within the plies' height, scaled to the ellipse's chord
    there. An affine scaling of the round envelope instead leaves the section half
    empty where the plies stand one over the other (the preset's relaxed jersey then
    passed 34 % of the light, filled 22 %: ``bench_knit_cover``). A loop flyaway's lift
    beyond the plies keeps the envelope's affine scaling."""
    _, up, across = fabric_frames(yarn.points)
    centre_u, centre_v, inner = ply_centres(yarn, fiber_radius_m, across, up)
    width = reaches.sum(axis=1)
    semi_u = np.maximum(0.5 * width - fiber_radius_m, 0.5 * fiber_radius_m)
    semi_v = max(0.5 * height_m - fiber_radius_m, 0.5 * fiber_radius_m)
    envelope = 2.0 * yarn.spec.yarn_radius_m(fiber_radius_m)
    offset = points - yarn.points[None]
    u, v = (np.einsum("fsk,sk->fs", offset, e) for e in (across, up))
    disc = _disc_projection_cdf(yarn.spec.density_epsilon, yarn.spec.density_beta)
    share = np.mean([np.interp((u - c) / inner, _NODES, disc) for c in centre_u], axis=0)
    place = np.interp(share, _ELLIPSE_CDF, _NODES)  # in semi-axes, monotone in u
    low_u, high_u = centre_u.min(axis=0) - inner, centre_u.max(axis=0) + inner
    low_v, high_v = centre_v.min(axis=0) - inner, centre_v.max(axis=0) + inner
    within_v = np.clip(v, low_v, high_v)
    height = (2.0 * within_v - (low_v + high_v)) / (high_v - low_v)  # in [-1, 1]
    mapped_u = semi_u * place + (u - np.clip(u, low_u, high_u)) * width / envelope
    mapped_v = semi_v * np.sqrt(np.maximum(1.0 - place**2, 0.0)) * height
    mapped_v = mapped_v + (v - within_v) * height_m / envelope
    mapped_u = mapped_u + 0.5 * (reaches[:, 1] - reaches[:, 0])
    # Along the yarn nothing moves (orthonormal frames): each point moves across and up.
    return points + (mapped_u - u)[..., None] * across[None] + (mapped_v - v)[..., None] * up[None]


def yarn_hairs(
    path: object, spec: YarnSpec, fiber_radius_m: float, seed: int = 0, every: int = 1
) -> FiberBundle:
    """Hair flyaways of the yarn along ``path`` (m): short fibers (``flyaway`` = 2) of
    ``spec.hair_points`` points each, rooted in the ply and leaving it [ZLB16]; with
    ``every`` = m > 1 only every m-th (the same hairs, a subset), each as much wider as
    keeps the bundle's projected width.

    Per ply, a Poisson number of hairs with mean ``hair_density_per_m`` x length; each
    starts at a uniform arc length and angle, its radius growing linearly from
    ``hair_start`` to ``hair_reach`` ply radii (reach jittered by +-20 %) while its
    angle turns by ``hair_turn_rad`` over ``hair_length_m`` (jittered by +-50 %).
    Deterministic for a ``seed``; the bundle may hold no fibers.
    """
    radius = check_real("fiber_radius_m", fiber_radius_m, 0.0, 1e-3, low_open=True)
    yarn = _yarn_axis(path, spec)
    spec, length = yarn.spec, yarn.length
    rng = np.random.default_rng([seed, 1])
    counts = rng.poisson(spec.hair_density_per_m * length, spec.plies)
    ply = np.repeat(np.arange(spec.plies), counts)
    n, m = len(ply), spec.hair_points
    extent = np.minimum(spec.hair_length_m * rng.uniform(0.5, 1.5, n), length)
    start = rng.uniform(0.0, 1.0, n) * (length if yarn.closed else length - extent)
    reach = spec.hair_reach * rng.uniform(0.8, 1.2, n)
    turn = rng.uniform(0.0, 2.0 * np.pi, n)
    random = rng.random(n)
    # Every draw made (the kept hairs are those of every build), then the subset placed.
    kept = slice(None, None, check_int("every", every, 1, 1 << 30))
    ply, extent, start, reach, turn, random = (
        a[kept] for a in (ply, extent, start, reach, turn, random)
    )
    width = radius * n / max(len(ply), 1)
    n = len(ply)
    t = np.linspace(0.0, 1.0, m)
    s = start[:, None] + extent[:, None] * t[None]  # (n, m)
    if yarn.closed:
        s = np.mod(s, length)
    ply_radius = spec.ply_radius_m(radius)
    r = ply_radius * (spec.hair_start + (reach - spec.hair_start)[:, None] * t[None])
    theta = turn[:, None] + spec.hair_turn_rad * t[None]
    axis, normal, binormal = (
        _interpolate_along(yarn.s, a, s) for a in (yarn.points, yarn.normal, yarn.binormal)
    )
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    binormal -= np.sum(binormal * normal, axis=-1, keepdims=True) * normal
    binormal /= np.linalg.norm(binormal, axis=-1, keepdims=True)
    points = _place(
        axis,
        normal,
        binormal,
        _ply_angle(spec, ply[:, None], s),
        r * np.cos(theta),
        r * np.sin(theta),
        spec.ply_offset_m(radius),
    )
    return FiberBundle(
        points=points.reshape(n, m, 3).astype(np.float32),
        radius_m=np.full(n, width, dtype=np.float32),
        ply=ply.astype(np.int32),
        random=random.astype(np.float32),
        flyaway=np.full(n, 2, dtype=np.int32),
        look=np.zeros(n, dtype=np.int32),
    )


def yarn_bundles(
    path: object,
    spec: YarnSpec,
    fiber_radius_m: float,
    seed: int = 0,
    section: Optional[tuple[float, float]] = None,
    every: int = 1,
) -> list[FiberBundle]:
    """The yarn's fibers (flattened to ``section``, see ``yarn_fibers``) and, when it
    has any, its hair flyaways; every ``every``-th of each only, widened to the same
    projected width."""
    axis = _yarn_axis(path, spec)  # shared by the fibers and the hairs
    bundles = [yarn_fibers(axis, spec, fiber_radius_m, seed, section, every)]
    hairs = yarn_hairs(axis, spec, fiber_radius_m, seed, every)
    return bundles + ([hairs] if hairs.fiber_count else [])


def _interpolate_along(s: np.ndarray, values: np.ndarray, s_query: np.ndarray) -> np.ndarray:
    """Per-component linear interpolation of (n_s, 3) ``values`` sampled at arc lengths
    ``s`` to ``s_query`` (any shape) -> s_query.shape + (3,)."""
    return np.stack([np.interp(s_query, s, values[:, k]) for k in range(3)], axis=-1)


def closed_loop_spec(spec: YarnSpec, length_m: float) -> YarnSpec:
    """``spec`` with its pitches rounded to whole turns over a loop of ``length_m``."""
    ply_turns = max(1, round(length_m / spec.ply_pitch_m))
    fiber_turns = max(1, round(length_m / spec.fiber_pitch_m))
    # Migration phase s_i * theta must also wrap: s_i * fiber_turns integer.
    s_min = max(1, math.ceil(spec.migration_s_min * fiber_turns)) / fiber_turns
    s_max = max(s_min * fiber_turns, math.floor(spec.migration_s_max * fiber_turns)) / fiber_turns
    return replace(
        spec,
        ply_pitch_m=length_m / ply_turns,
        fiber_pitch_m=length_m / fiber_turns,
        migration_s_min=s_min,
        migration_s_max=s_max,
    )


def _close_frames(tangent, normal, binormal, fraction):
    """Rotate rotation-minimizing frames about the tangent by a share of the holonomy
    growing linearly along the loop, so the last frame equals the first."""
    end = normal[-1]
    mismatch = math.atan2(
        float(np.dot(np.cross(end, normal[0]), tangent[0])), float(np.dot(end, normal[0]))
    )
    angle = (mismatch * fraction)[:, None]
    return (
        np.cos(angle) * normal + np.sin(angle) * binormal,
        np.cos(angle) * binormal - np.sin(angle) * normal,
    )


@dataclass(frozen=True)
class _Loops:
    """Loop flyaways drawn for a yarn of ``count`` fibers sampled at arc lengths ``s``
    (m): (fiber, centre in m) pairs, the loop length and reach (m)."""

    fibers: np.ndarray
    centres: np.ndarray
    length_m: float
    reach_m: float
    count: int
    s: np.ndarray

    def lift(self, r: np.ndarray, chosen: np.ndarray) -> np.ndarray:
        """Lift the chosen fibers' radii (r: (len(chosen), n_s), m) into their loops in
        place; returns their flyaway flags (1 where a loop was lifted). A loop of window
        w takes r to r + (reach - r) w, so loops that overlap on a fiber, in any order,
        leave reach - (reach - r) prod(1 - w): all loops are applied at once."""
        flags = np.zeros(self.count, dtype=np.int32)
        row = np.full(self.count, -1)
        row[chosen] = np.arange(len(chosen))
        half = 0.5 * self.length_m
        lifted = row[self.fibers] >= 0
        fibers, centres = self.fibers[lifted], self.centres[lifted]
        lo = np.searchsorted(self.s, centres - half)  # s ascends
        counts = np.searchsorted(self.s, centres + half) - lo
        loop = np.repeat(np.arange(len(fibers)), counts)
        column = np.arange(len(loop)) - np.repeat(np.cumsum(counts) - counts, counts) + lo[loop]
        x = (self.s[column] - centres[loop]) / self.length_m
        kept = np.ones(r.shape)
        np.multiply.at(kept, (row[fibers][loop], column), 1.0 - np.cos(np.pi * x) ** 2)
        touched = kept != 1.0
        r[touched] = self.reach_m - (self.reach_m - r[touched]) * kept[touched]
        flags[fibers] = 1
        return flags[chosen]


def _draw_loops(
    spec: YarnSpec,
    s: np.ndarray,
    ply: np.ndarray,
    ply_radius: float,
    length: float,
    rng: np.random.Generator,
) -> _Loops:
    """Draw the yarn's loop flyaways: per ply a Poisson number of (random member,
    uniform centre) pairs."""
    fibers, centres = [], []
    for p in range(spec.plies):
        members = np.flatnonzero(ply == p)
        count = rng.poisson(spec.loop_density_per_m * length)
        fibers.append(members[rng.integers(len(members), size=count)])
        centres.append(rng.uniform(0.0, length, count))
    return _Loops(
        np.concatenate(fibers).astype(np.int64),
        np.concatenate(centres),
        spec.loop_length_m,
        spec.loop_reach * ply_radius,
        len(ply),
        s,
    )


def _sample_rest_radii(spec: YarnSpec, count: int, rng: np.random.Generator) -> np.ndarray:
    """Rest radii R_i (fraction of the ply radius) with areal density p(R): points
    uniform in the unit disc, kept with probability p(R) <= 1 - eps (rejection)."""
    accepted: list[np.ndarray] = []
    total = 0
    while total < count:
        r = np.sqrt(rng.random(2 * count + 16))
        keep = r[rng.random(len(r)) < spec.radial_density(r)]
        accepted.append(keep)
        total += len(keep)
    return np.concatenate(accepted)[:count]
