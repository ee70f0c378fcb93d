"""Fiber cross-section profiles: closed smooth curves with optional holes (lumens).

Every boundary is a closed chain of (rational) quadratic Bezier segments, so it is
smooth (tangent-continuous) where the fiber is smooth and its normals are exact: a
polygon would reflect a parallel beam into one discrete direction per edge (false
caustics). Circles and ellipses use rational arcs and are exact; other shapes are
closed uniform quadratic B-splines through a polar radius function.

Coordinates are normalized: the outer boundary encloses the area of a unit-diameter
disc (the fiber's "diameter" is its equivalent-circle diameter) and the centroid of the
outer boundary is the origin. Outer loops run counter-clockwise, holes clockwise, so
the right-hand normal (t_y, -t_x) of every segment points from fiber material to air.

Shapes are modelled after the SEM cross-sections shown in [AL16] (Aliaga et al. 2016
poster, "Cross-section and structure") and in Hearle & Morton 2008 [HM08]; the numeric
shape parameters below are our reading of those images, not measurements.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..base.errors import InputError
from ..base.validation import lookup


def segment_points_and_normals(
    p0x: np.ndarray,
    p0y: np.ndarray,
    p1x: np.ndarray,
    p1y: np.ndarray,
    p2x: np.ndarray,
    p2y: np.ndarray,
    w: np.ndarray,
    u: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points B(u) and unit normals (material -> air) of rational quadratic segments
    given column by column (control points' x and y, middle weight ``w``; arrays of
    one shape): x, y, normal x, normal y."""
    a = 1.0 - u
    aa, ab2, bb = a * a, 2.0 * a * u, u * u
    inv = 1.0 / (aa + w * ab2 + bb)
    x = (aa * p0x + ab2 * w * p1x + bb * p2x) * inv
    y = (aa * p0y + ab2 * w * p1y + bb * p2y) * inv
    # Tangent of the rational curve: N'(u) - B(u) W'(u) (up to the factor 1/W).
    dw = 2.0 * (w - 1.0) * (1.0 - 2.0 * u)
    tx = 2.0 * (a * (w * p1x - p0x) + u * (p2x - w * p1x)) - x * dw
    ty = 2.0 * (a * (w * p1y - p0y) + u * (p2y - w * p1y)) - y * dw
    norm = 1.0 / np.hypot(tx, ty)
    return x, y, ty * norm, -tx * norm


@dataclass(frozen=True, eq=False)
class CrossSection:
    """A profile as quadratic segments (p0, p1, p2 each (S, 2); middle weights w (S,)).

    ``hole[s]`` marks segments of hole boundaries; ``rotation_order`` k > 0 means the
    profile is invariant under rotation by 2 pi / k (0: rotation-invariant, a circle);
    ``mirror`` means it is symmetric under y -> -y. ``cuticle_tilt_deg`` tilts the
    outer surface normals along the fiber axis (wool scales).
    """

    name: str
    p0: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    w: np.ndarray
    hole: np.ndarray
    rotation_order: int
    mirror: bool
    cuticle_tilt_deg: float = 0.0
    source: str = field(default="", compare=False)

    @property
    def segment_count(self) -> int:
        return int(self.p0.shape[0])

    def points_and_normals(
        self, u: np.ndarray, segments: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Curve points B(u) and unit normals (material -> air) on ``segments``, (..., 2)."""
        p0, p1, p2 = self.p0[segments], self.p1[segments], self.p2[segments]
        columns = (p0[..., 0], p0[..., 1], p1[..., 0], p1[..., 1], p2[..., 0], p2[..., 1])
        x, y, nx, ny = segment_points_and_normals(*columns, self.w[segments], u)
        return np.stack([x, y], axis=-1), np.stack([nx, ny], axis=-1)

    def points(self, u: np.ndarray, segments: np.ndarray) -> np.ndarray:
        """Curve points B(u) on ``segments`` (arrays of equal shape), (..., 2)."""
        return self.points_and_normals(u, segments)[0]

    def polyline(self, per_segment: int = 16) -> list[np.ndarray]:
        """Dense closed polylines, one (n, 2) array per loop (last point = first)."""
        u = np.linspace(0.0, 1.0, per_segment, endpoint=False)
        loops, start = [], 0
        ends = _loop_ends(self)
        for end in ends:
            seg = np.repeat(np.arange(start, end), per_segment)
            pts = self.points(np.tile(u, end - start), seg)
            loops.append(np.vstack([pts, pts[:1]]))
            start = end
        return loops

    @cached_property
    def bounding_radius(self) -> float:
        """Radius about the origin of a disc containing every control point."""
        return float(np.max(np.linalg.norm(np.concatenate([self.p0, self.p1, self.p2]), axis=1)))

    def area(self) -> float:
        """Material area (outer minus holes), in units of the normalized diameter^2."""
        return float(sum(_signed_area(loop) for loop in self.polyline(32)))

    def bounding_ellipse(self) -> dict[str, float]:
        """Ellipse aligned with the outline's principal axes that contains the outline:
        semi-axes (major, minor), angle of the major axis (rad) and aspect ratio."""
        outer = self.polyline(32)[0][:-1]
        centred = outer - outer.mean(axis=0)
        evals, evecs = np.linalg.eigh(np.cov(centred.T))
        coords = centred @ evecs  # columns: minor, major
        scale = np.sqrt(np.max(coords[:, 0] ** 2 / evals[0] + coords[:, 1] ** 2 / evals[1]))
        minor, major = scale * np.sqrt(evals)
        angle = math.atan2(evecs[1, 1], evecs[0, 1])
        return {
            "major": float(major),
            "minor": float(minor),
            "angle_rad": float(angle),
            "aspect_ratio": float(minor / major),
        }

    def digest(self) -> str:
        """Content hash of the geometry and symmetry (for bake caches)."""
        h = hashlib.sha256()
        for array in (self.p0, self.p1, self.p2, self.w, self.hole):
            h.update(np.ascontiguousarray(array).tobytes())
        h.update(f"{self.rotation_order}|{self.mirror}|{self.cuticle_tilt_deg!r}".encode())
        return h.hexdigest()

    def validate(self) -> None:
        """Raise ``ValueError`` unless the profile is a valid fiber outline: finite, outer
        loop counter-clockwise, holes clockwise and inside the outer loop, and no
        boundary crossing itself or another."""
        arrays = (self.p0, self.p1, self.p2, self.w)
        if not all(np.all(np.isfinite(a)) for a in arrays) or np.any(self.w <= 0.0):
            raise InputError(f"cross-section {self.name!r}: non-finite points or weights")
        loops = self.polyline(12)
        if _signed_area(loops[0]) <= 0.0:
            raise InputError(f"cross-section {self.name!r}: outer loop is not counter-clockwise")
        for k, loop in enumerate(loops[1:], start=1):
            if _signed_area(loop) >= 0.0:
                raise InputError(f"cross-section {self.name!r}: hole {k} is not clockwise")
            if not np.all(_points_inside(loop[:-1], loops[0])):
                raise InputError(f"cross-section {self.name!r}: hole {k} is not inside the outline")
        if _has_crossing(loops):
            raise InputError(f"cross-section {self.name!r}: boundary intersects itself")


def _loop_ends(section: CrossSection) -> list[int]:
    """Exclusive end index of each loop: a loop ends where p2 meets the loop's first p0."""
    ends, start = [], 0
    for s in range(section.segment_count):
        if np.allclose(section.p2[s], section.p0[start], atol=1e-12):
            ends.append(s + 1)
            start = s + 1
    return ends


def _signed_area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def _points_inside(points: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test of (n, 2) points against a closed polyline."""
    a, b = loop[:-1], loop[1:]
    px, py = points[:, 0:1], points[:, 1:2]
    crosses = (a[:, 1] > py) != (b[:, 1] > py)
    x_at = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / np.where(
        b[:, 1] == a[:, 1], 1.0, b[:, 1] - a[:, 1]
    )
    return np.sum(crosses & (px < x_at), axis=1) % 2 == 1


def _has_crossing(loops: list[np.ndarray]) -> bool:
    """Whether any two non-adjacent edges of the closed polylines touch or cross."""
    edges = np.concatenate([np.stack([lp[:-1], lp[1:]], axis=1) for lp in loops])
    sizes = [len(lp) - 1 for lp in loops]
    first = np.repeat(np.cumsum(sizes) - sizes, sizes)
    index = np.arange(len(edges))
    size = np.repeat(sizes, sizes)
    nxt = first + (index - first + 1) % size
    prv = first + (index - first - 1) % size
    a, d = edges[:, 0], edges[:, 1] - edges[:, 0]

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    tol = 1e-12
    for start in range(0, len(edges), 512):
        rows = index[start : start + 512, None]
        ai, di = a[rows], d[rows]
        denom = cross(di, d[None])
        ok = np.abs(denom) > 1e-15
        rel = a[None] - ai
        t = np.where(ok, cross(rel, d[None]) / np.where(ok, denom, 1.0), -1.0)
        u = np.where(ok, cross(rel, di) / np.where(ok, denom, 1.0), -1.0)
        adjacent = (index[None] == rows) | (index[None] == nxt[rows]) | (index[None] == prv[rows])
        touch = (t >= -tol) & (t <= 1 + tol) & (u >= -tol) & (u <= 1 + tol) & ~adjacent
        if np.any(touch):
            return True
    return False


# ---------------------------------------------------------------- construction


def _bspline_segments(control: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closed uniform quadratic B-spline of (M, 2) control points as M Bezier segments."""
    nxt = np.roll(control, -1, axis=0)
    prv = np.roll(control, 1, axis=0)
    return 0.5 * (prv + control), control.copy(), 0.5 * (control + nxt), np.ones(len(control))


def _ellipse_segments(a: float, b: float, center=(0.0, 0.0), arcs: int = 8):
    """Exact ellipse x = a cos t, y = b sin t as ``arcs`` rational quadratic arcs (CCW)."""
    t = np.linspace(0.0, 2.0 * np.pi, arcs + 1)
    half = np.pi / arcs
    mid = t[:-1] + half
    c = np.asarray(center, dtype=np.float64)
    p0 = np.stack([a * np.cos(t[:-1]), b * np.sin(t[:-1])], axis=1) + c
    p2 = np.stack([a * np.cos(t[1:]), b * np.sin(t[1:])], axis=1) + c
    p1 = np.stack([a * np.cos(mid), b * np.sin(mid)], axis=1) / math.cos(half) + c
    return p0, p1, p2, np.full(arcs, math.cos(half))


def _reverse(segments):
    """The same loop traversed the other way (for clockwise holes)."""
    p0, p1, p2, w = segments
    return p2[::-1].copy(), p1[::-1].copy(), p0[::-1].copy(), w[::-1].copy()


def _polar_control(radius_fn, count: int, scale_y: float = 1.0) -> np.ndarray:
    theta = 2.0 * np.pi * np.arange(count) / count
    r = radius_fn(theta)
    return np.stack([r * np.cos(theta), scale_y * r * np.sin(theta)], axis=1)


def build_section(
    name: str,
    outer,
    holes=(),
    rotation_order: int = 1,
    mirror: bool = True,
    cuticle_tilt_deg: float = 0.0,
    source: str = "",
) -> CrossSection:
    """Assemble loops (each (p0, p1, p2, w); holes given counter-clockwise), normalize to
    unit equivalent diameter about the outer centroid, and validate."""
    loops = [outer] + [_reverse(h) for h in holes]
    p0, p1, p2, w = (np.concatenate([lp[i] for lp in loops]) for i in range(4))
    hole = np.concatenate([np.full(len(lp[0]), k > 0) for k, lp in enumerate(loops)])
    raw = CrossSection(name, p0, p1, p2, w, hole, rotation_order, mirror, cuticle_tilt_deg, source)
    raw.validate()  # normalization below is a similarity: it keeps the profile valid
    outline = raw.polyline(64)[0]
    area = _signed_area(outline)
    x, y = outline[:-1, 0], outline[:-1, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y1 - x1 * y
    centroid = np.array([np.sum((x + x1) * cr), np.sum((y + y1) * cr)]) / (6.0 * area)
    if mirror:
        centroid[1] = 0.0  # keep the mirror axis exact
    scale = math.sqrt((math.pi / 4.0) / area)
    section = CrossSection(
        name,
        (p0 - centroid) * scale,
        (p1 - centroid) * scale,
        (p2 - centroid) * scale,
        w,
        hole,
        rotation_order,
        mirror,
        cuticle_tilt_deg,
        source,
    )
    return section


TRILOBAL_SEGMENTS = 96  # the library's trilobal profile


def trilobal_profile(segments: int = TRILOBAL_SEGMENTS) -> CrossSection:
    """The trilobal polyester outline with a chosen number of spline segments.

    Melt-spun trilobal polyester: three rounded lobes (SEM in [AL16]; modification
    ratio ~1.6, typical of trilobal filaments).
    """
    control = _polar_control(lambda t: 1.0 + 0.3 * np.cos(3.0 * t), segments)
    name = (
        "polyester_trilobal" if segments == TRILOBAL_SEGMENTS else f"polyester_trilobal_{segments}"
    )
    return build_section(
        name,
        _bspline_segments(control),
        rotation_order=3,
        mirror=True,
        source="[AL16] SEM: three rounded lobes",
    )


def _polyester_round() -> CrossSection:
    return build_section(
        "polyester_round",
        _ellipse_segments(1.0, 1.0),
        rotation_order=0,
        mirror=True,
        source="[AL16] SEM: round melt-spun filament (exact circle)",
    )


# Silk brins are rounded triangles, some flattened (the two [AL16] silk sections).
def _silk_triangular() -> CrossSection:
    return build_section(
        "silk_triangular",
        _bspline_segments(_polar_control(lambda t: 1.0 + 0.14 * np.cos(3.0 * t), 72, 0.85)),
        rotation_order=1,
        mirror=True,
        source="[AL16] SEM: rounded triangle",
    )


def _silk_flat() -> CrossSection:
    return build_section(
        "silk_flat",
        _bspline_segments(
            _polar_control(lambda t: 1.0 + 0.18 * np.cos(3.0 * t) + 0.06 * np.cos(t), 72, 0.6)
        ),
        rotation_order=1,
        mirror=True,
        source="[AL16] SEM: flattened rounded triangle",
    )


def _cotton_bean() -> CrossSection:
    """Raw cotton: collapsed bean/kidney with a slit lumen; the dent faces +x ([AL16]
    cotton sections; [HM08] ch. 1 cotton morphology)."""
    t = 2.0 * np.pi * np.arange(96) / 96
    dent = 0.24 * np.exp(-((np.sin(t) / 0.45) ** 2)) * (0.5 * (1.0 + np.cos(t))) ** 2
    bean = np.stack([0.62 * np.cos(t) - dent, np.sin(t)], axis=1)
    return build_section(
        "cotton_bean",
        _bspline_segments(bean),
        holes=[_ellipse_segments(0.04, 0.45, center=(-0.08, 0.0))],
        rotation_order=1,
        mirror=True,
        source="[AL16] SEM: bean with collapsed lumen",
    )


def _cotton_mercerized() -> CrossSection:
    """Mercerized cotton: swollen, rounder, small round lumen ([AL16] "cotton merc.")."""
    return build_section(
        "cotton_mercerized",
        _bspline_segments(_polar_control(lambda t: 1.0 - 0.08 * np.cos(2.0 * t), 64)),
        holes=[_ellipse_segments(0.1, 0.1)],
        rotation_order=2,
        mirror=True,
        source="[AL16] SEM: mercerized cotton, near-round with small lumen",
    )


def _wool() -> CrossSection:
    """Wool: low-eccentricity ellipse; cuticle scales tilt the surface ~3.5 degrees
    along the axis (scale angle of keratin fibers, cf. Marschner et al. 2003)."""
    return build_section(
        "wool",
        _ellipse_segments(1.0, 0.9),
        rotation_order=2,
        mirror=True,
        cuticle_tilt_deg=3.5,
        source="[AL16] SEM: wool, near-elliptic with scales",
    )


class SectionLibrary(Mapping):
    """The profile library by name: each profile built (and validated) when first
    asked for, so listing the names (the panel's menu, a preset's check) builds none
    (building all seven took 0.3 s of every Blender start that loads the add-on)."""

    def __init__(self, builders: "dict[str, Callable[[], CrossSection]]") -> None:
        self._builders, self._built = builders, {}

    def __getitem__(self, name: str) -> CrossSection:
        if name not in self._built:
            self._built[name] = self._builders[name]()
        return self._built[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._builders)

    def __len__(self) -> int:
        return len(self._builders)


_LIBRARY = SectionLibrary(
    {
        "polyester_round": _polyester_round,
        "polyester_trilobal": trilobal_profile,
        "silk_triangular": _silk_triangular,
        "silk_flat": _silk_flat,
        "cotton_bean": _cotton_bean,
        "cotton_mercerized": _cotton_mercerized,
        "wool": _wool,
    }
)


def cross_sections() -> SectionLibrary:
    """The profile library (``SectionLibrary``: profiles built on first use)."""
    return _LIBRARY


def get_cross_section(section: "str | CrossSection") -> CrossSection:
    """A library profile by name, or ``section`` itself."""
    if isinstance(section, CrossSection):
        return section
    return lookup("cross_section", cross_sections(), section)
