"""Weft-knitted fabric in textile units (no bpy): the yarn centreline of each course of
stockinette, 1x1 rib or garter, its loops interlocked with the next course's.

Flat coordinates as for weaves: x along the wales' row direction (a course runs along
x, one loop per wale spacing w = 1 / wales per cm), y along the courses (spacing c =
1 / courses per cm), z along the fabric normal (+z the technical face). Loop (i, j),
parameter t in [-pi, pi] (0 the head at the top, +-pi the sinker shared with the next
loop), after the parametric stitch models of Kurbak & Ekmen (2008) and the loop-level
description of Yuksel et al. (2012, "Stitch meshes"):

    x = w (i + 1/2) + X(t),    y = c j + (H / 2) cos t,    z = Z(t)

(resampled to equal arc length). X, odd in t, is the loop's outline in the plane - an
omega: 0 at the head's top, its widest, +-a (the head's sides, where the upper legs
are), at t_u, its narrowest, +-b (the neck, where the feet pass through the loop
below), at t_f = pi - t_u, and +-w/2 at the sinkers - a cubic Hermite through those
points, level (dX/dt = 0) at the widest and narrowest and moving sideways over the
head and the sinker so both are round arcs. a = (w - 1.1 d) / 2 keeps neighbouring
wales' legs a yarn apart; b = max(0.6 d, a - d) sets the feet as far apart as the old
head they pass through lets them (inside it by a yarn diameter, as the legs of Peirce's
loop pass through the head's arc: Peirce 1947, "Geometrical principles applicable to
the design of functional fabrics", Textile Res. J. 17, 123), never closer than 0.6 d;
t_u is where the next course's sinker crosses the legs (cos t_u = 2c / H - 1).

A loop of height H > c reaches into the next course's loop, and along it four places
meet other courses: its head crosses the feet of the loop above, its upper legs that
loop's sinkers, its feet the head of the loop below, its sinkers the upper legs of the
course below. A knit stitch is pulled through the old loop from the back (the face
shows the legs' V's): its feet lie in front of the old head and its sinkers behind
the old legs; a purl the other way round. So the head and upper legs follow the
stitch above, the feet and sinkers the stitch's own kind, and z is interpolated
smoothly (C1) between those places (at the heights where the crossings fall) with
depth D:

    head  -s(i, j + 1) D,  upper legs  +s(i, j + 1) D,  feet  +s(i, j) D,
    sinker  -(s(i, j) + s(i + 1, j)) D / 2 (shared by two stitches)

with s = +1 knit, -1 purl.

The shape is relaxed so the loops pack - neighbouring loops touch but do not pass
through each other, with the least yarn: over head overlaps k of 0.5-3 yarn diameters
d (H = c + k d, the head short of the next course's middle) and squarenesses of the
head and sinker turns (``SQUARENESS``), D is the smallest depth at which every pair
of yarn points more than half a turn apart along the yarn is at least the diameter
squeezed by ``CONTACT_SQUEEZE`` apart (a scan, then bisection below its first
clearing depth: the clearance is not monotone in D), over a 4 x 4 patch with the
pattern's own stitches, and of those loops the one of least yarn per stitch is kept,
searched from the shortest flat loop up (a knit's loop length is the yarn its stitches
need: dry-relaxed jersey at Munden's densities, K = 1.2-1.6, comes within 10 % of his
loop length; ``scripts/bench_knit_density.py``). A density no depth clears is refused as jammed.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np

from ..base.errors import InputError
from ..base.progress import Progress
from ..base.validation import check_int, check_real
from ..fiber.fibers import FiberSpec, get_fiber
from .design.sets import SetDesign
from .fabric import DEFAULT_PACKING, fibers_in_yarn, yarn_diameter_m
from .knit_widths import FREE_PACKING, PeriodicReaches, free_half_width_m, room_reaches
from .paths import arc_lengths, resample
from .swatch import set_looks
from .yarn import FiberBundle, YarnSpec
from .yarn_sets import yarn_set_bundles

KNIT_PATTERNS = ("stockinette", "rib_1x1", "garter")
# The named patterns as stitch charts (``stitch_chart``): rows from the first course up,
# each from the first wale, K knit and P purl as seen from the face, rows split by '/'.
KNIT_CHARTS = {"stockinette": "K", "rib_1x1": "KP", "garter": "K/P"}
MAX_CHART = 64  # rows, and stitches per row, a chart's repeat may have
STITCHES = {"K": 1, "P": -1}
COURSE_SEED = 3000  # course j's fibers are seeded COURSE_SEED + j
SAMPLES_PER_LOOP = 32
# Samples per loop measuring its length: chords fall short by ~1/n^2 (plain jersey,
# seed stitch, a basketweave: 6e-5, 2e-4, 2.6e-4 at 512; under 2e-5 at 2048).
DENSITY_SAMPLES = 2048
RELAX_LOOPS = 4  # wales and courses of the patch the depth is relaxed on
DEPTH_STEPS = 16  # bisection steps of a loop's depth: to 4 d / 16 / 2^16
# How far a head may reach into the next course (in yarn diameters d): the loop of
# least yarn among them is kept (``Knit._relax``).
OVERLAPS = tuple(np.arange(0.5, 3.01, 0.25))
# How square the head and sinker turn (their outline's end slopes over a round arc's):
# a tight knit's yarn wraps its neighbours closer than a circle (``Knit._relax``).
SQUARENESS = (1.0, 1.5, 1.75, 2.0, 2.25, 2.5)
# Part of knits' cache keys (``cloth_record``): bump when the loop or its fibers change.
LOOP_VERSION = 4
# A yarn pressed by a neighbouring loop may flatten to this fraction less than its free
# diameter at the contact (woven yarns flatten far more: width / height 1.2-2, Kemp 1958).
CONTACT_SQUEEZE = 0.1
# The yarn's widths are computed on centrelines sampled at most this many yarn
# diameters apart (``yarn_reaches``); a point takes the least of its samples' within SNAP d.
WIDTH_SPACING, WIDTH_SNAP = 0.25, 0.2


def check_knit_representation(representation: str) -> None:
    """A knitted swatch (``api.build``) is built as fiber curves: refuse any other
    ``representation`` by name (knits get volume levels on a mesh: Weave onto Mesh)."""
    if representation != "curves":
        raise InputError(
            f"representation {representation!r}: knitted swatches are built as fiber "
            "curves; level of detail for knits works on a mesh (weave_onto_mesh with "
            "representation auto or volume)"
        )


def stitch_chart(pattern: str) -> np.ndarray:
    """The repeat of ``pattern`` as +1 (knit) / -1 (purl), (rows, stitches): a named
    pattern (``KNIT_PATTERNS``, by its ``KNIT_CHARTS``) or a chart - rows of K and P
    split by '/', from the first course up, each from the first wale (e.g. 'KKPP' a 2x2
    rib, 'KP/PK' seed stitch, 'KKPP/KKPP/PPKK/PPKK' a basketweave). Refused by name: an
    empty chart or row, rows of unequal length, a symbol other than K and P, a repeat
    over ``MAX_CHART`` rows or stitches."""
    if not isinstance(pattern, str):
        raise InputError(f"pattern must be a pattern name or a chart of K and P, got {pattern!r}")
    chart = KNIT_CHARTS.get(pattern)
    if chart is None and (pattern.islower() or not pattern.strip()):
        raise InputError(
            f"pattern must be one of {list(KNIT_PATTERNS)} or a chart of K (knit) and P "
            f"(purl) rows split by '/' (e.g. 'KP/PK'), got {pattern!r}"
        )
    rows = (chart or pattern).replace(" ", "").split("/")
    where = f"knit chart {pattern!r}"
    if len(rows) > MAX_CHART or max(map(len, rows)) > MAX_CHART:
        raise InputError(f"{where}: a repeat of at most {MAX_CHART} rows of {MAX_CHART} stitches")
    for k, row in enumerate(rows, 1):
        if not row:
            raise InputError(f"{where}: row {k} is empty (rows are split by '/')")
        unknown = sorted(set(row) - set(STITCHES))
        if unknown:
            raise InputError(f"{where}: row {k} has {unknown[0]!r} (K knit, P purl)")
        if len(row) != len(rows[0]):
            raise InputError(
                f"{where}: row {k} has {len(row)} stitches, row 1 {len(rows[0])}: the rows "
                "of a chart are equally long"
            )
    return np.array([[STITCHES[c] for c in row] for row in rows], dtype=np.int64)


def stitch_types(
    pattern: str, wales: int, courses: int, first: tuple[int, int] = (0, 0)
) -> np.ndarray:
    """+1 (knit) or -1 (purl) per stitch, (courses, wales), seen from the face: the
    pattern's chart (``stitch_chart``) repeated, its first stitch at course and wale
    ``first`` (the first course and wale by default)."""
    chart = stitch_chart(pattern)
    rows, stitches = chart.shape
    course, wale = np.arange(courses) - first[0], np.arange(wales) - first[1]
    return chart[np.ix_(course % rows, wale % stitches)]


@dataclass(frozen=True)
class Knit:
    """A weft knit: ``pattern`` (a name of ``KNIT_PATTERNS`` or a stitch chart,
    ``stitch_chart``), wales and courses per cm, the yarn's linear density (tex), its
    fibers' packing fraction where loops press them (the hard yarn the loop is relaxed
    for) and where nothing does (``free_packing``: lower is bulkier, the yarn spreading
    wider between its neighbours, ``knit_widths``)."""

    pattern: str = "stockinette"
    wales_per_cm: float = 5.0
    courses_per_cm: float = 7.0
    tex: float = 60.0
    packing: float = DEFAULT_PACKING
    free_packing: float = FREE_PACKING

    def __post_init__(self) -> None:
        stitch_types(self.pattern, 1, 1)
        check_real("wales_per_cm", self.wales_per_cm, 0.5, 60.0)
        check_real("courses_per_cm", self.courses_per_cm, 0.5, 80.0)
        check_real("tex", self.tex, 0.1, 1000.0)
        check_real("packing", self.packing, 0.1, 0.91)
        check_real("free_packing", self.free_packing, 0.1, 0.91)

    @property
    def wale_spacing_m(self) -> float:
        return 0.01 / self.wales_per_cm

    @property
    def course_spacing_m(self) -> float:
        return 0.01 / self.courses_per_cm

    def geometry(self, fiber: "str | FiberSpec") -> "KnitGeometry":
        """The relaxed loop shape for ``fiber``'s yarn (see the module docstring): of
        the loops that keep their yarns a squeezed diameter apart, the one of least
        yarn; refused as jammed when none does. Relaxed once per knit and fiber
        (``_relaxed_loop`` keeps the shape)."""
        return _relaxed_loop(self, get_fiber(fiber))

    def _relax(self, fiber: FiberSpec) -> "KnitGeometry":
        """``geometry``, computed: of the loops whose yarns come no closer than the
        diameter squeezed by ``CONTACT_SQUEEZE`` (they touch, flattening a little where
        they press), for each squareness of ``SQUARENESS`` and head overlap of
        ``OVERLAPS`` at its shallowest such depth (``_shallowest``), the one of least
        yarn per stitch: the loops pack."""
        d = yarn_diameter_m(self.tex, fiber, self.packing)
        w, c = self.wale_spacing_m, self.course_spacing_m
        head = 0.5 * (w - 1.1 * d)
        neck = max(0.6 * d, head - d)
        if head <= neck or c <= 2.0 * d:
            raise InputError(self._jammed(d))
        types = stitch_types(self.pattern, RELAX_LOOPS, RELAX_LOOPS + 1)
        flat = [
            KnitGeometry(d, c + overlap * d, head, neck, 0.0, 0.0, squareness)
            for squareness in SQUARENESS
            for overlap in OVERLAPS
            if overlap * d < c  # the head short of the next course's middle
        ]
        lengths = [yarn_per_stitch(self, loop, types, SAMPLES_PER_LOOP) for loop in flat]
        best, shortest = None, math.inf
        # A loop's yarn grows with its depth: shortest flat loops first, and once a flat
        # loop is no shorter than the best found, no loop after it can be shorter.
        for k in np.argsort(lengths, kind="stable"):
            if lengths[k] >= shortest:
                break
            found = self._shallowest(flat[k], types, shortest)
            if found is not None:
                best, shortest = found, yarn_per_stitch(self, found, types, SAMPLES_PER_LOOP)
        if best is None:
            raise InputError(self._jammed(d))
        return best

    def _shallowest(
        self, loop: "KnitGeometry", types: np.ndarray, shortest: float
    ) -> "KnitGeometry | None":
        """``loop`` at the least depth at which its yarns clear the squeezed diameter (a
        scan, then bisection below its first clearing depth: the clearance is not
        monotone in D), with its clearance; None if none clears before its yarn per
        stitch reaches ``shortest`` (m)."""
        d = loop.diameter_m
        touching = (1.0 - CONTACT_SQUEEZE) * d

        def at(depth: float) -> KnitGeometry:
            return replace(loop, depth_m=depth)

        def clearance(depth: float) -> float:
            return min_clearance(course_paths(self, at(depth), types, SAMPLES_PER_LOOP), d)

        low, high = 0.0, None
        for depth in np.linspace(0.25, 4.0, 16) * d:
            if yarn_per_stitch(self, at(depth), types, SAMPLES_PER_LOOP) >= shortest:
                return None
            if clearance(depth) >= touching:
                high = depth
                break
            low = depth
        if high is None:
            return None
        for _ in range(DEPTH_STEPS):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if clearance(middle) < touching else (low, middle)
        return replace(at(high), clearance_m=clearance(high))

    def _jammed(self, d: float) -> str:
        return (
            f"knit jammed: {self.wales_per_cm:g} wales x {self.courses_per_cm:g} courses "
            f"per cm of {self.tex:g} tex yarn ({d * 1e3:.3f} mm thick) leaves no room "
            "for the loops; lower the densities or the tex"
        )


def cloth_record(cloth) -> dict:
    """A cloth's fields as cache keys hold them: a ``Fabric``'s, or a ``Knit``'s with
    ``LOOP_VERSION`` (its loops are computed from them: a new loop model is new content)."""
    record = dict(cloth.__dict__)
    return {**record, "loop": LOOP_VERSION} if isinstance(cloth, Knit) else record


# A knit's numeric fields (besides its pattern), in declaration order.
KNIT_FIELDS = tuple(f.name for f in fields(Knit) if f.name != "pattern")


@functools.lru_cache(maxsize=64)
def _relaxed_loop(knit: Knit, fiber: FiberSpec) -> "KnitGeometry":
    """``Knit._relax`` once per (knit, fiber): the relaxation is costly and a garment
    asks for it from its tile plan, its courses and its match and fit patches (a jammed
    knit is not kept: it raises again)."""
    return knit._relax(fiber)


@dataclass(frozen=True)
class KnitGeometry:
    """A relaxed loop (m): yarn diameter, loop height H, the head's half-width a and the
    neck's b, depth D, the closest approach of two yarn points more than half a turn
    apart, and how square the head and the sinker turn (``squareness``: their outline's
    slope at the top and at the sinker over a round arc's, 1 round)."""

    diameter_m: float
    loop_height_m: float
    head_m: float
    neck_m: float
    depth_m: float
    clearance_m: float
    squareness: float = 1.0

    @property
    def thickness_m(self) -> float:
        """Fabric thickness: the loops' depth range plus a yarn diameter."""
        return 2.0 * self.depth_m + self.diameter_m


def _hermite(a: np.ndarray, knots, values, slopes) -> np.ndarray:
    """Piecewise cubic Hermite through (knot, value, slope) for a in [knots[0], knots[-1]]."""
    out = np.empty_like(a)
    for k in range(len(knots) - 1):
        t0, t1 = knots[k], knots[k + 1]
        inside = (a >= t0) & (a <= t1)
        span = t1 - t0
        u = (a[inside] - t0) / span
        h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
        h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
        out[inside] = (
            h00 * values[k]
            + h10 * span * slopes[k]
            + h01 * values[k + 1]
            + h11 * span * slopes[k + 1]
        )
    return out


def _blend_weights(t: np.ndarray, knots: tuple) -> tuple[np.ndarray, np.ndarray]:
    """For z over t in [-pi, pi], C1 cosine blends through the ``knots`` in |t|: the
    head (0), the upper legs, the feet and the sinkers (pi): per sample, the index of
    the value it starts from in (head, upper, feet, left sinker, right sinker) and the
    easing weight towards the next (z = v[k] + (v[next] - v[k]) e)."""
    a = np.abs(t)
    knots = np.asarray(knots)
    interval = np.clip(np.searchsorted(knots, a, side="right") - 1, 0, 2)
    u = (a - knots[interval]) / (knots[interval + 1] - knots[interval])
    return interval, (1.0 - np.cos(math.pi * u)) / 2.0


def course_paths(
    knit: Knit, shape: KnitGeometry, types: np.ndarray, samples_per_loop: int = SAMPLES_PER_LOOP
) -> list[np.ndarray]:
    """Centrelines (m) of the courses of ``types`` (courses + 1 rows: the last row only
    says how the top course's heads lie), each (wales * samples + 1, 3), course j at
    y = j c, loop i from x = i w."""
    check_int("samples_per_loop", samples_per_loop, 8, 4096)
    w, c = knit.wale_spacing_m, knit.course_spacing_m
    courses, wales = types.shape[0] - 1, types.shape[1]
    t = np.linspace(-math.pi, math.pi, samples_per_loop + 1)[:-1]
    # Where the next course's sinker and the last course's head cross the legs.
    upper = math.acos(min(1.0, max(0.0, 2.0 * c / shape.loop_height_m - 1.0)))
    knots = (0.0, upper, math.pi - upper, math.pi)
    outline = (0.0, shape.head_m, shape.neck_m, 0.5 * w)
    slopes = (
        shape.squareness * 0.5 * math.pi * shape.head_m / upper,
        0.0,
        0.0,
        shape.squareness * 0.5 * math.pi * (0.5 * w - shape.neck_m) / upper,
    )
    side = np.sign(t) * _hermite(np.abs(t), knots, outline, slopes)
    interval, ease = _blend_weights(t, knots)
    target = np.where(interval < 2, interval + 1, np.where(t < 0, 3, 4))  # the value eased to
    y_loop = 0.5 * shape.loop_height_m * np.cos(t)
    x_loop = w * (np.arange(wales)[:, None] + 0.5) + side[None, :]
    out = []
    for j in range(courses):
        s, up = types[j].astype(float), types[j + 1].astype(float)
        left = -(s + np.r_[s[:1], s[:-1]]) / 2.0  # the sinkers shared with each neighbour
        right = -(s + np.r_[s[1:], s[-1:]]) / 2.0
        values = np.stack([-up, up, s, left, right], axis=1) * shape.depth_m  # (wales, 5)
        z = values[:, interval] + (values[:, target] - values[:, interval]) * ease
        loops = np.stack([x_loop, np.broadcast_to(c * j + y_loop, x_loop.shape), z], axis=2)
        end = np.array([[w * wales, c * j - 0.5 * shape.loop_height_m, -s[-1] * shape.depth_m]])
        course = np.concatenate([loops.reshape(-1, 3), end])
        out.append(resample(course, wales * samples_per_loop + 1)[0])
    return out


def yarn_per_stitch(
    knit: Knit, shape: KnitGeometry, types: np.ndarray, samples_per_loop: int
) -> float:
    """The mean yarn length per stitch (m) of the courses of ``types`` (``course_paths``
    at ``samples_per_loop``)."""
    paths = course_paths(knit, shape, types, samples_per_loop)
    return float(sum(arc_lengths(p)[-1] for p in paths)) / (len(paths) * types.shape[1])


def knit_densities(knit: Knit, shape: KnitGeometry) -> dict[str, float]:
    """What a knitter measures of ``knit`` with loops ``shape``: the loop length (mm of
    yarn per stitch, the mean over the pattern's repeat of its courses' arc length per
    wale, sampled ``DENSITY_SAMPLES`` per loop), Munden's constants kc = courses/cm x
    loop length (cm) and kw = wales/cm x loop length (cm) (Munden 1959: about 5.0 and
    3.8 for dry-relaxed plain jersey) and the tightness factor K = sqrt(tex) / loop
    length (mm) (about 1.2-1.6 for jersey as knitted)."""
    rows, stitches = stitch_chart(knit.pattern).shape
    types = stitch_types(knit.pattern, 2 * stitches, rows + 1)
    loop_cm = 100.0 * yarn_per_stitch(knit, shape, types, DENSITY_SAMPLES)
    return {
        "loop_length_mm": 10.0 * loop_cm,
        "kc": knit.courses_per_cm * loop_cm,
        "kw": knit.wales_per_cm * loop_cm,
        "tightness_factor": math.sqrt(knit.tex) / (10.0 * loop_cm),
    }


def min_clearance(paths: list[np.ndarray], diameter_m: float) -> float:
    """Closest approach (m) of two yarn points: of different courses, or of one course
    more than half a turn (pi d) apart along it."""
    centre = np.concatenate(paths).mean(axis=0)  # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b, centred
    points = [p - centre for p in paths]
    squares = [np.einsum("ij,ij->i", p, p) for p in points]
    arcs = [arc_lengths(p) for p in paths]
    best = math.inf
    for i, (a, a2) in enumerate(zip(points, squares, strict=True)):
        for j in range(i, len(points)):
            gap2 = a2[:, None] + squares[j][None, :] - 2.0 * (a @ points[j].T)
            if i == j:  # one course: only points over half a turn apart along it
                gap2[np.abs(arcs[i][:, None] - arcs[i][None, :]) <= math.pi * diameter_m] = np.inf
            best = min(best, float(gap2.min()))
    return math.sqrt(max(best, 0.0))


def knit_paths(
    knit: Knit,
    fiber: "str | FiberSpec",
    wales: int,
    courses: int,
    samples_per_loop: int = SAMPLES_PER_LOOP,
) -> tuple[list[np.ndarray], KnitGeometry]:
    """The course centrelines of a ``wales`` x ``courses`` patch and the loop shape."""
    check_int("wales", wales, 1, 100_000)
    check_int("courses", courses, 1, 100_000)
    shape = knit.geometry(fiber)
    types = stitch_types(knit.pattern, wales, courses + 1)
    return course_paths(knit, shape, types, samples_per_loop), shape


@functools.lru_cache(maxsize=16)
def yarn_reaches(knit: Knit, shape: KnitGeometry) -> PeriodicReaches:
    """The knitted yarn's section at any point of ``knit``'s flat courses with loops
    ``shape``, its reach to either side in the fabric plane (m): bulky where free,
    narrowed on the side a neighbour presses (``knit_widths``), computed on one repeat
    of the stitch chart with enough stitches round it to hold every neighbour."""
    d = shape.diameter_m
    free = free_half_width_m(d, knit.packing, knit.free_packing)
    rows, stitches = stitch_chart(knit.pattern).shape
    w, c = knit.wale_spacing_m, knit.course_spacing_m
    reach = 2.0 * free + d
    margin_w = math.ceil(reach / w) + 1
    margin_c = math.ceil((0.5 * shape.loop_height_m + reach) / c) + 1
    wales, courses = stitches + 2 * margin_w, rows + 2 * margin_c
    # Wale margin_w and course margin_c are the chart's first stitch, as in the knit.
    types = stitch_types(knit.pattern, wales, courses + 1, (margin_c, margin_w))
    loop_m = yarn_per_stitch(knit, shape, types[:2], 64)
    samples = min(4096, max(SAMPLES_PER_LOOP, math.ceil(loop_m / (WIDTH_SPACING * d))))
    paths = course_paths(knit, shape, types, samples)
    reaches = room_reaches(paths, d, free, math.pi * d, CONTACT_SQUEEZE)
    return PeriodicReaches(
        np.concatenate(paths),
        np.concatenate(reaches),
        (margin_w * w, margin_c * c),
        (stitches * w, rows * c),
        d,
        WIDTH_SNAP * d,
    )


def knit_bundles(
    knit: Knit,
    fiber: "str | FiberSpec",
    yarn: YarnSpec,
    paths: list,
    progress: Progress = None,
    every: int = 1,
    design: "SetDesign | None" = None,
    indices: "Sequence[int] | None" = None,
) -> list[FiberBundle]:
    """Fiber bundles along course centrelines: the yarn (its plies, twist and hair)
    with as many fibers as the knit's tex holds, in a section of the yarn's diameter
    across the fabric and its reach to either side in the plane (``yarn_reaches``: bulky
    where free, narrowed on the side where pressed; ``yarn_sets.yarn_set_bundles``);
    with a ``design`` (its courses', the preset's weft design) course ``indices[i]``
    (default i) is of the look its sequence lays there."""
    spec = get_fiber(fiber)
    if not paths:
        return []

    def counted(own_spec: FiberSpec, own: YarnSpec) -> YarnSpec:
        per_ply = max(1, round(fibers_in_yarn(knit.tex, own_spec) / own.plies))
        return replace(own, fibers_per_ply=per_ply)

    shape = knit.geometry(spec)
    numbers = range(len(paths)) if indices is None else indices
    return yarn_set_bundles(
        paths,
        spec,
        counted(spec, yarn),
        COURSE_SEED,
        progress,
        section=(yarn_reaches(knit, shape), shape.diameter_m),
        every=every,
        looks=set_looks(design, numbers, yarn, counted),
    )
