"""Woven fabric in textile units (no bpy): thread densities in ends and picks per cm,
yarn linear density in tex (denier / 9 for filaments), the yarn diameter and fiber
count they give, the yarns' flattened cross-sections, cover factors, and crimp and
thickness from Peirce's geometry, whose arc-and-line thread path is also the yarn
centreline this module builds for every weave.

Peirce (1937, "The geometry of cloth structure", J. Textile Inst. 28, T45-T96): at a
crossing the two threads' centres are D/2 apart (D = the sum of their thicknesses);
between two crossings where a thread changes side its centreline wraps each crossing
thread on an arc of radius D/2 through the angle theta and runs straight between, so
over one crossing spacing p with modular length l and crimp height h:

    p = (l - D theta) cos(theta) + D sin(theta)
    h = (l - D theta) sin(theta) + D (1 - cos(theta))
    h_warp + h_weft = D,    crimp c = l / p - 1.

Floats (a thread staying on one side) are straight and level. Flattened threads are
Kemp's racetracks (1958: a flat top of width - height between round ends of the
height's diameter): D is the sum of the heights, and a thread crossing a racetrack lies
level over its flat top before the arcs, which wrap its round ends; Peirce's spacing
loses that flat width, p - f = (l - f - D theta) cos(theta) + D sin(theta). The fibers
fill the ellipse of the same width and height, which lies inside the racetrack.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, fields
from typing import Optional

import numpy as np

from ..base.errors import InputError
from ..base.validation import check_real
from ..fiber.fibers import FiberSpec, get_fiber
from .weave import WEAVE_PATTERNS

# Fiber volume fraction of a twisted yarn: 0.5-0.7 for staple and filament yarns
# (Hearle, Grosberg & Backer 1969, "Structural Mechanics of Fibers, Yarns, and Fabrics").
DEFAULT_PACKING = 0.6
# Width / height of a yarn in a fabric before neighbours limit it: woven yarns flatten
# to 1.2-2 (Kemp 1958, "An extension of Peirce's cloth geometry to the treatment of
# non-circular threads", J. Textile Inst. 49, T44).
DEFAULT_FLATTENING = 1.4
# The densest a yarn is squeezed in a dense fabric: hexagonal packing of round fibers.
MAX_PACKING = 0.907


def yarn_diameter_m(
    tex: float, fiber: "str | FiberSpec", packing: float = DEFAULT_PACKING
) -> float:
    """Diameter (m) of a round yarn of linear density ``tex`` (g per km) whose fibers
    fill the fraction ``packing`` of its cross-section: pi d^2 / 4 = (tex 1e-6 / rho) /
    packing, rho the fiber density (kg/m3)."""
    tex = check_real("tex", tex, 0.1, 1000.0)
    packing = check_real("packing", packing, 0.1, 0.91)
    rho = get_fiber(fiber).density_g_cm3 * 1000.0
    return math.sqrt(4.0 * tex * 1e-6 / (math.pi * rho * packing))


def fibers_in_yarn(tex: float, fiber: "str | FiberSpec") -> float:
    """How many fibers a yarn of ``tex`` holds: its linear density over one fiber's
    (rho pi r^2)."""
    spec = get_fiber(fiber)
    fiber_tex = spec.density_g_cm3 * 1000.0 * math.pi * spec.radius_m**2 * 1e6
    return check_real("tex", tex, 0.1, 1000.0) / fiber_tex


@dataclass(frozen=True)
class YarnSection:
    """A yarn's cross-section in the fabric (m): width in the fabric plane, height
    along its normal; area pi width height / 4 = pi d^2 / 4 (an ellipse of the round
    yarn's area)."""

    width_m: float
    height_m: float


@dataclass(frozen=True)
class Fabric:
    """A woven fabric: ``pattern`` (a ``weave.WEAVE_PATTERNS`` name), thread densities
    (per cm), yarn linear densities (tex), the yarns' fiber packing fraction and free
    flattening (width / height)."""

    pattern: str = "plain"
    ends_per_cm: float = 40.0
    picks_per_cm: float = 30.0
    warp_tex: float = 15.0
    weft_tex: float = 15.0
    packing: float = DEFAULT_PACKING
    flattening: float = DEFAULT_FLATTENING

    def __post_init__(self) -> None:
        if self.pattern not in WEAVE_PATTERNS:
            raise InputError(
                f"pattern must be one of {sorted(WEAVE_PATTERNS)}, got {self.pattern!r}"
            )
        check_real("ends_per_cm", self.ends_per_cm, 1.0, 300.0)
        check_real("picks_per_cm", self.picks_per_cm, 1.0, 300.0)
        check_real("warp_tex", self.warp_tex, 0.1, 1000.0)
        check_real("weft_tex", self.weft_tex, 0.1, 1000.0)
        check_real("packing", self.packing, 0.1, 0.91)
        check_real("flattening", self.flattening, 1.0, 4.0)

    @property
    def warp_spacing_m(self) -> float:
        """Distance between neighbouring warp yarns (m)."""
        return 0.01 / self.ends_per_cm

    @property
    def weft_spacing_m(self) -> float:
        """Distance between neighbouring weft yarns (m)."""
        return 0.01 / self.picks_per_cm

    def sections(
        self, fiber: "str | FiberSpec", packing: Optional[float] = None
    ) -> tuple[YarnSection, YarnSection]:
        """Warp and weft cross-sections at ``packing`` (default the fabric's): flattened
        by ``flattening`` at constant area, and no wider than the spacing of their own
        set (neighbours touch, the yarn grows taller instead)."""
        out = []
        for tex, spacing in (
            (self.warp_tex, self.warp_spacing_m),
            (self.weft_tex, self.weft_spacing_m),
        ):
            d = yarn_diameter_m(tex, fiber, packing or self.packing)
            width = min(d * math.sqrt(self.flattening), spacing)
            out.append(YarnSection(width, d * d / width))
        return out[0], out[1]

    def cover(self, fiber: "str | FiberSpec") -> tuple[float, float, float]:
        """Warp, weft and fabric cover: the fraction of the plane each set's yarn widths
        cover, and 1 - (1 - c1)(1 - c2) for the fabric."""
        g = self.geometry(fiber)
        warp, weft = g.warp_section, g.weft_section
        c1 = warp.width_m / self.warp_spacing_m
        c2 = weft.width_m / self.weft_spacing_m
        return c1, c2, c1 + c2 - c1 * c2

    def geometry(self, fiber: "str | FiberSpec") -> "FabricGeometry":
        """Crimp heights, Peirce angles, crimps and thickness (``FabricGeometry``). A
        fabric too dense for its yarns at their packing compresses them: the packing
        rises (bisection) to the least that lets Peirce's equations close, up to
        ``MAX_PACKING``; denser than that is refused as jammed, naming the density."""
        try:
            return self._geometry(fiber, self.packing)
        except InputError:
            try:
                self._geometry(fiber, MAX_PACKING)
            except InputError as error:
                raise InputError(f"{error} (even with the yarns packed at {MAX_PACKING})") from None
        low, high = self.packing, MAX_PACKING
        for _ in range(40):
            mid = 0.5 * (low + high)
            try:
                self._geometry(fiber, mid)
                high = mid
            except InputError:
                low = mid
        return self._geometry(fiber, high)

    def _geometry(self, fiber: "str | FiberSpec", packing: float) -> "FabricGeometry":
        warp, weft = self.sections(fiber, packing)
        contact = warp.height_m + weft.height_m  # Peirce's D
        # Each set bends around the other: its crimp height shares D in proportion to
        # the other set's spacing squared (a thread bends more over wider crossings);
        # equal spacings give Peirce's balanced h1 = h2 = D / 2.
        share = self.weft_spacing_m**2 / (self.weft_spacing_m**2 + self.warp_spacing_m**2)
        warp_h, weft_h = contact * share, contact * (1.0 - share)
        warp_flat = weft.width_m - weft.height_m  # the warp lies on the weft's flat top
        weft_flat = warp.width_m - warp.height_m
        # Either set's yarns can jam the other's bends: the message names both densities.
        field = f"ends_per_cm {self.ends_per_cm:g} x picks_per_cm {self.picks_per_cm:g}"
        warp_theta = peirce_angle(self.weft_spacing_m - warp_flat, warp_h, contact, field)
        weft_theta = peirce_angle(self.warp_spacing_m - weft_flat, weft_h, contact, field)
        return FabricGeometry(
            contact_m=contact,
            warp_crimp_height_m=warp_h,
            weft_crimp_height_m=weft_h,
            warp_angle=warp_theta,
            weft_angle=weft_theta,
            warp_flat_m=warp_flat,
            weft_flat_m=weft_flat,
            warp_crimp=kemp_crimp(self.weft_spacing_m, contact, warp_theta, warp_flat),
            weft_crimp=kemp_crimp(self.warp_spacing_m, contact, weft_theta, weft_flat),
            thickness_m=max(warp_h + warp.height_m, weft_h + weft.height_m),
            packing=packing,
            warp_section=warp,
            weft_section=weft,
        )


# A fabric's numeric fields (its pattern is the look's weave), in declaration order.
FABRIC_FIELDS = tuple(f.name for f in fields(Fabric) if f.name != "pattern")


@dataclass(frozen=True)
class FabricGeometry:
    """Peirce's geometry of a fabric: D (m), each set's crimp height (m, peak to peak of
    its centreline), angle (rad) and the flat top it lies on at each crossing (m, the
    other set's width - height), crimp (fraction, l / p - 1), the thickness (m, the
    thicker set's crimp height plus its yarn height), and the packing and sections the
    yarns have in it (compressed beyond the fabric's packing where it is dense)."""

    contact_m: float
    warp_crimp_height_m: float
    weft_crimp_height_m: float
    warp_angle: float
    weft_angle: float
    warp_flat_m: float
    weft_flat_m: float
    warp_crimp: float
    weft_crimp: float
    thickness_m: float
    packing: float
    warp_section: YarnSection
    weft_section: YarnSection


def peirce_angle(spacing_m: float, crimp_height_m: float, contact_m: float, field: str) -> float:
    """theta of Peirce's equations for crossings ``spacing_m`` apart, crimp height h
    and contact D: the root in (0, pi/2) of (p - D sin t) tan t + D (1 - cos t) = h, by
    bisection (the left side grows with t). Raises ``InputError`` naming ``field`` when
    the threads cannot bend that far in that spacing (the fabric is jammed)."""
    p, h, d = spacing_m, crimp_height_m, contact_m

    def rise(t: float) -> float:
        return (p - d * math.sin(t)) * math.tan(t) + d * (1.0 - math.cos(t))

    high = math.asin(min(p / d, 1.0)) if d > 0 else 0.5 * math.pi
    high = min(high, 0.5 * math.pi - 1e-9)
    if h <= 0.0:
        return 0.0
    if rise(high) < h:
        raise InputError(
            f"{field}: the yarns are jammed (crossings {p * 1e3:.3g} mm apart cannot take "
            f"a crimp height of {h * 1e3:.3g} mm with threads {d * 1e3:.3g} mm thick "
            "together); lower the thread density or the tex"
        )
    low = 0.0
    for _ in range(80):
        mid = 0.5 * (low + high)
        if rise(mid) < h:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def peirce_crimp(spacing_m: float, contact_m: float, theta: float) -> float:
    """Crimp l / p - 1 from Peirce's first equation solved for l."""
    p, d = spacing_m, contact_m
    straight = (p - d * math.sin(theta)) / math.cos(theta)
    return (straight + d * theta) / p - 1.0


def kemp_crimp(spacing_m: float, contact_m: float, theta: float, flat_m: float) -> float:
    """Crimp l / p - 1 of a thread crossing racetracks with a flat top ``flat_m`` wide:
    Peirce's length over the spacing less the flat, plus the flat."""
    reduced = spacing_m - flat_m
    return (reduced * (1.0 + peirce_crimp(reduced, contact_m, theta)) + flat_m) / spacing_m - 1.0


def crossing_profile(
    over: np.ndarray,
    spacing_m: float,
    crimp_height_m: float,
    contact_m: float,
    theta: float,
    flat_m: float = 0.0,
    samples_per_crossing: int = 16,
) -> tuple[np.ndarray, np.ndarray]:
    """A thread's centreline over crossings ``spacing_m`` apart (``over``: True where it
    passes over the crossing thread): positions along it (m, crossing k at k p) and
    heights (m): +-h/2 at the crossings and level over the crossing thread's flat top
    (``flat_m`` wide), then Peirce's arc (radius D/2, through theta) and straight line
    where it changes side, level along floats; half a spacing of level thread beyond
    each end."""
    n_cross = len(over)
    s = np.linspace(-0.5, n_cross - 0.5, n_cross * samples_per_crossing + 1) * spacing_m
    side = np.where(np.asarray(over, bool), 1.0, -1.0)
    half, radius = 0.5 * crimp_height_m, 0.5 * contact_m
    k = np.clip(np.floor(s / spacing_m).astype(int), 0, max(n_cross - 2, 0))
    u = s - k * spacing_m  # distance past crossing k
    z = side[np.clip(np.round(s / spacing_m).astype(int), 0, n_cross - 1)] * half
    if n_cross < 2:
        return s, z
    a, b = side[k], side[np.minimum(k + 1, n_cross - 1)]
    change = (a != b) & (u >= 0.0) & (u <= spacing_m)
    arc_x = radius * math.sin(theta)
    slope = math.tan(theta)
    near = np.maximum(np.minimum(u, spacing_m - u) - 0.5 * flat_m, 0.0)  # past the flat top
    from_near = np.where(u <= 0.5 * spacing_m, a, b)  # the side at the nearer crossing
    on_arc = near <= arc_x
    arc = from_near * (half - radius + np.sqrt(np.maximum(radius**2 - near**2, 0.0)))
    line_drop = radius * (1.0 - math.cos(theta)) + (near - arc_x) * slope
    line = from_near * (half - line_drop)
    z = np.where(change, np.where(on_arc, arc, line), z)
    return s, z


def fabric_paths(
    fabric: Fabric, fiber: "str | FiberSpec", warps: int, wefts: int, samples_per_crossing: int = 16
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Warp (along +x, ``warp_spacing_m`` apart in y) and weft (along +y) centrelines
    (each (n, 3), m) of ``warps`` x ``wefts`` yarns of ``fabric``, the fabric's mid-plane
    at z = 0 (``set_paths`` of both sets, as lists)."""
    return tuple(
        [path for _, path in set_paths(fabric, fiber, warps, wefts, which, samples_per_crossing)]
        for which in (0, 1)
    )


def set_paths(
    fabric: Fabric,
    fiber: "str | FiberSpec",
    warps: int,
    wefts: int,
    which: int,
    samples_per_crossing: int = 16,
    samples_of=None,
) -> Iterator[tuple[int, np.ndarray]]:
    """(index, centreline) of each yarn of one thread set (``which``: 0 the warps, 1
    the wefts) of ``fabric_paths``, made one at a time (a garment streams them: none is
    kept unless its consumer keeps it); with ``samples_of`` (a yarn's index -> its
    samples per crossing, 0: not made), only the yarns it gives samples, each at its
    own. A yarn's crimp follows the weave's column (warp) or row (weft) it lies in, so
    each of the pattern's few profiles is computed once per sampling."""
    matrix = WEAVE_PATTERNS[fabric.pattern]
    rows, cols = matrix.shape
    g = fabric.geometry(fiber)
    if which == 0:
        count, period, spacing = warps, cols, fabric.warp_spacing_m
        overs = [[matrix[i % rows, j] for i in range(wefts)] for j in range(cols)]
        shape = (fabric.weft_spacing_m, g.warp_crimp_height_m, g.contact_m, g.warp_angle)
        flat = g.warp_flat_m
    else:
        count, period, spacing = wefts, rows, fabric.weft_spacing_m
        overs = [[not matrix[i, j % cols] for j in range(warps)] for i in range(rows)]
        shape = (fabric.warp_spacing_m, g.weft_crimp_height_m, g.contact_m, g.weft_angle)
        flat = g.weft_flat_m
    profiles: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
    for k in range(count):
        samples = samples_per_crossing if samples_of is None else int(samples_of(k))
        if samples <= 0:
            continue
        if (k % period, samples) not in profiles:
            over = np.array(overs[k % period], bool)
            profiles[k % period, samples] = crossing_profile(over, *shape, flat, samples)
        along, z = profiles[k % period, samples]
        across = np.full_like(along, k * spacing)
        yield k, np.stack([along, across, z] if which == 0 else [across, along, z], 1)


def set_length_ratio(
    fabric: Fabric, fiber: "str | FiberSpec", which: int, samples_per_crossing: int = 16
) -> float:
    """How much longer one thread set's centrelines (``set_paths`` at
    ``samples_per_crossing``) are than their run across the fabric's plane: their
    length over its projection, over every crimp profile of the weave along 64
    repeats (1 + the crimp, as the polylines hold it)."""
    rows, cols = WEAVE_PATTERNS[fabric.pattern].shape
    yarns, crossings = rows * cols, 64 * rows * cols
    counts = (yarns, crossings) if which == 0 else (crossings, yarns)
    paths = [path for _, path in set_paths(fabric, fiber, *counts, which, samples_per_crossing)]
    steps = np.concatenate([np.diff(path, axis=0) for path in paths])
    return float(np.linalg.norm(steps, axis=1).sum() / np.linalg.norm(steps[:, :2], axis=1).sum())


@dataclass(frozen=True)
class FabricSwatch:
    """``warps`` x ``wefts`` yarns of ``fabric`` in ``fiber``: what a swatch builder
    lays out (the textile-unit counterpart of ``weave.Weave``)."""

    fabric: Fabric
    fiber: str
    warps: int
    wefts: int

    @property
    def pattern(self) -> str:
        return self.fabric.pattern

    def paths(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Warp and weft centrelines (``fabric_paths``)."""
        return fabric_paths(self.fabric, self.fiber, self.warps, self.wefts)

    def centre_m(self) -> tuple[float, float, float]:
        """Centre of the bounds of all yarn paths (m)."""
        warp, weft = self.paths()
        points = np.concatenate(warp + weft)
        return tuple(float(x) for x in 0.5 * (points.min(axis=0) + points.max(axis=0)))
