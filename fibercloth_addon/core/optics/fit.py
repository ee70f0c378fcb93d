"""Fit the Chiang closure to a baked BCSDF table (no bpy).

Target: the table per unit of the width the fiber intercepts (S D / W: a bake's S is per
unit nominal diameter), averaged over the fiber's rotation psi. Error: the relative L1
distance of the exit energy over the sphere,
    E = sum |S_c - S_t| cos(theta_o) dw  /  sum S_t cos(theta_o) dw,
summed over RGB and exit bins against the table's psi average (mirror images included,
trapezoidal over the stored psi nodes: a cloth fiber's rotation is random), its theta_i
nodes weighted by cos(theta_i) (the irradiance a fiber receives from there). The closure is averaged
over each exit bin like the table: exactly in azimuth (the logistic's integral), at 3
points uniform in sin theta_o, with 32 offsets h; the search runs on a coarser copy
(12 offsets, 2 points, 6 incidences) and both the fit's and the default's errors are
reported on the full one. Free: roughness, radial roughness, cuticle tilt, IOR (held within
0.02 of the measured indices) and coat (the R lobe's own roughness factor). Optimizer:
Nelder-Mead on bounded (logistic) coordinates, deterministic from the physical starting
point.

Energy last: the absorption starts at the dye's physical value (sigma = mu_a r, a round
fiber's path lengths) and is then set, per channel, so that the closure scatters the
table's energy (sum of S cos(theta_o) dw, weighted over theta_i as the error is). The
image needs this more than any lobe shape: light in a yarn scatters ten or more times,
so a 4 % lower single-scattering albedo (0.93 against 0.97, silk's red) rendered the
reference swatch 41 % darker (scripts/bench_appearance.py). Where the table scatters
more than the closure can at zero absorption (a profile wider than its diameter,
undyed), the absorption is 0 and the shortfall stays. Results are cached as JSON by
the table's key.

A second lobe (``lobes.LobeMix``) where the table needs it: with the first lobe's
shape fixed, Nelder-Mead on a finer model than the first's search (24 offsets, 8
incidences: a sharp lobe needs them) fits a second Chiang lobe (its own roughnesses,
tilt, coat and IOR - a fitting basis for light the first cannot place, so its IOR may
reach ``SECOND_IOR_HIGH``), its weight (at most ``SECOND_WEIGHT_HIGH``) and its
absorption as a factor of the first's, from two starts (``second_lobes``); each mix's
energy is then matched as above, every lobe's absorption scaled alike. The better mix
is kept only when it lowers the full model's error by ``LOBE_GAIN`` of the one lobe's;
silk's draft table: 0.387 -> 0.368 (6 s for the whole fit on this machine), its
back-scattered sheen at the specular cone about doubled (``lobes``). A fiber whose
picture the second lobe makes worse, though its table error falls, keeps one
(``FIBER_LOBES``).

Last a reflection lobe (``hair_reflection``: Cycles' Hair BSDF Reflection) beside the
Chiang lobes, for the narrow coloured sheen they cannot place: Nelder-Mead on the full
model over its weight, roughnesses, offset and the depth of dye its light crossed (its
colour exp(-depth sigma), sigma the first lobe's absorption, so the energy match scales
it with the dye), the Chiang lobes fixed, among lobes near reciprocal
(``RECIPROCITY_TOLERANCE``); then the energy match, and the same ``LOBE_GAIN`` rule.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional

import numpy as np

from ..base import storage
from ..base.cache_entries import remembered_json
from ..base.errors import WorkError
from ..base.optimize import nelder_mead
from ..fiber.crosssection import get_cross_section
from ..fiber.dyes import Dye
from ..fiber.fibers import FiberSpec, get_fiber, own_cross_section
from .baking import BakeInputs, bake
from .chiang import ChiangParams, longitudinal_variance
from .closure import physical_hair_params
from .hair_reflection import ReflectionLobe, albedo_over_light
from .hair_reflection import shape as reflection_shape
from .lobes import MAX_LOBES, LobeMix, closure_far_field
from .quality import sin_theta_centres
from .tables import Table

FIT_VERSION = 12  # part of the cache key: bump when the fit changes
# (name, low, high) of the free parameters.
BOUNDS = (
    ("roughness", 0.02, 0.9),
    ("radial_roughness", 0.02, 0.9),
    ("tilt_rad", -0.2, 0.2),
    ("ior", 1.2, 2.0),
    ("coat", 0.0, 0.9),
)
# The second lobe's free parameters (its IOR is a fitting basis, not the fiber's), its
# weight's upper bound, its absorption factor's range (log) and its search budget.
SECOND_BOUNDS = (
    ("roughness", 0.05, 0.9),
    ("radial_roughness", 0.05, 0.9),
    ("tilt_rad", -0.2, 0.2),
    ("ior", 1.2, 3.0),
    ("coat", 0.0, 0.9),
)
SECOND_IOR_HIGH = SECOND_BOUNDS[3][2]
SECOND_WEIGHT_HIGH = 0.8
SECOND_LOG_FACTOR = 3.0
SECOND_EVALUATIONS = 120
# Start: a moderately rough, high-index lobe (of three starts tried on silk's table
# this one fitted best: 0.358 against 0.368 and 0.371).
SECOND_START = {"roughness": 0.2, "radial_roughness": 0.2, "ior": 2.2, "tilt_rad": 0.05}
LOBE_GAIN = 0.02  # relative error drop that earns the second lobe (or the reflection)
# Chiang lobes per fiber where the table's error and the picture disagree: wool's table
# takes a second lobe (error 0.301 -> 0.263) that renders the bench's swatch further from
# the table's (CIEDE2000 of the mean colour against the exact-table reference, close-up
# / demo framing: one lobe 0.98 / 0.79, two 1.55 / 0.90; scripts/bench_appearance.py's
# swatch, measured with the reference holding each incidence bin's value, stop 48).
FIBER_LOBES = {"wool": 1}
# The reflection lobe's free parameters: its weight, the depth (in units of the first
# lobe's absorption) its colour crossed, its roughnesses (Cycles' RoughnessU and V) and
# offset; its search budget (each evaluation is cheap: the Chiang part is fixed).
REFLECTION_BOUNDS = (
    ("weight", 0.0, 0.7),
    ("depth", 0.0, 6.0),
    ("roughness", 0.02, 0.5),
    ("radial_roughness", 0.03, 0.3),
    ("offset_rad", -0.2, 0.2),
)
# RoughnessV stays at most 0.3: Cycles evaluates the lobe only for light on the
# shading normal's side (the lit width, ``hair_reflection``) but samples it without
# that test, so paths it samples into the fiber carry the whole lobe; at 0.3 the two
# differ by 4 % (albedo_over_light 0.96), at Cycles' 0.5 by 11 %, which made Cycles
# render cotton's closure 7 % brighter in blue than the reference renderer.
REFLECTION_START = np.array([-1.0, 0.0, -1.0, -1.0, 0.0])
REFLECTION_EVALUATIONS = 300
# The lobe (unlike a table) is not reciprocal: Cycles normalizes it over the light's
# direction, the energy match counts it over exits. Lobes whose two energies differ by
# more than this are refused in the search: cotton's draft table took a broad lobe at
# the bounds' corner (offset -0.2, RoughnessV 0.5) whose exit energy was 0.59 of its
# 0.89 albedo, and its closure rendered the swatch's blue 13 % darker than the table
# (CIEDE2000 0.23 -> 2.26 close up, the reference renderer); silk's sheen differs by 7 %.
RECIPROCITY_TOLERANCE = 0.1
# The fitted IOR stays within this margin of the fiber's two measured indices: left free
# (1.2-2.0) it drifted to 1.78-2.0, standing in for energy redistribution the closure
# family lacks, with twice the specular energy at normal incidence.
IOR_MARGIN = 0.02
EVALUATION_BLOCK = 4_000_000  # grid values (theta_i x exit sub-bins x h) per evaluator call


@dataclass(frozen=True)
class FitResult:
    """Fitted closure, its error, and the physical default's error on the same table."""

    params: ChiangParams
    error: float
    default: ChiangParams
    default_error: float
    evaluations: int
    seconds: float
    cache: str = "miss"
    floor: float = 0.0  # the psi-average target's own error against the psi-resolved table
    closure: "LobeMix | None" = None  # the fitted closure (one lobe: ``params`` alone)
    one_lobe: "ChiangParams | None" = None  # the best single lobe, energy matched
    one_lobe_error: float = math.nan  # its error

    def __post_init__(self) -> None:
        if self.closure is None:
            object.__setattr__(self, "closure", LobeMix.single(self.params))
        if self.one_lobe is None:
            object.__setattr__(self, "one_lobe", self.params)


def psi_weights(table: Table) -> tuple[np.ndarray, bool]:
    """Weights of the table's psi nodes in an average over the fiber's rotation, and
    whether mirror images enter it: mirror-symmetric profiles store psi in [0, pi/k],
    so the average is trapezoidal over those nodes and includes each node's mirror
    image (phi_o -> -phi_o); other profiles store one period uniformly."""
    n = len(table.psi)
    if n == 1:
        return np.ones(1), False
    if table.meta.get("mirror", True):
        weights = np.ones(n)
        weights[[0, -1]] = 0.5
        return weights / weights.sum(), True
    return np.full(n, 1.0 / n), False


def psi_average(table: Table) -> np.ndarray:
    """The table averaged over the fiber's rotation psi (``psi_weights``): in cloth a
    fiber's rotation about its axis is random, so this is what a rotation-independent
    closure should match. Shape (n_theta_i, 1, n_theta_o, n_phi_o, 3)."""
    values = table.values.astype(np.float64)
    weights, mirror = psi_weights(table)
    if mirror:  # exit bins are symmetric about phi_o = 0: bin p mirrors to n - 1 - p
        values = 0.5 * (values + values[:, :, :, ::-1])
    return np.einsum("j,ijtpc->itpc", weights, values)[:, None]


class TableErrorModel:
    """Precomputed evaluation grid of a table: the closure at sub-bin exit directions
    for every theta_i node, against the table's psi average (``psi_average``)."""

    def __init__(
        self, table: Table, n_h: int = 32, sub: int = 3, max_incidences: Optional[int] = None
    ) -> None:
        n_t, n_p = table.n_theta_o, table.n_phi_o
        if max_incidences is not None and len(table.theta_i) > max_incidences:
            keep = np.unique(
                np.linspace(0, len(table.theta_i) - 1, max_incidences).round().astype(int)
            )
            table = Table(
                theta_i=table.theta_i[keep],
                psi=table.psi,
                values=table.values[keep],
                orders=table.orders[:, keep],
                stderr=table.stderr[keep],
                albedo=table.albedo[keep],
                albedo_orders=table.albedo_orders[:, keep],
                width=table.width[keep],
                meta=table.meta,
                guided=table.guided[keep],
            )
        offsets = (np.arange(sub) + 0.5) / sub
        sin_edges = -1.0 + np.arange(n_t)[:, None] * 2.0 / n_t + offsets[None] * 2.0 / n_t
        self.theta_o = np.arcsin(np.clip(sin_edges, -1, 1)).reshape(n_t, 1, sub, 1)
        self.phi_bin = 2 * math.pi / n_p
        self.phi_o = (-math.pi + (np.arange(n_p) + 0.5) * self.phi_bin).reshape(1, n_p, 1, 1)
        self.sub = sub
        self.n_h = n_h
        # Incidences evaluated in one call (the azimuth is shared by them), bounded so
        # one call's arrays stay near EVALUATION_BLOCK values.
        self.incidences_per_call = max(1, EVALUATION_BLOCK // (n_t * n_p * sub * n_h))
        self.theta_i = table.theta_i
        self.exit_cosine = np.cos(np.arcsin(sin_theta_centres(n_t)))[None, None, :, None, None]
        self.incidence_weight = np.cos(table.theta_i)
        self.weight = self.incidence_weight[:, None, None, None, None] * self.exit_cosine
        self.bin_solid_angle = table.bin_solid_angle()
        # Per unit of the width the fiber intercepts (a bake's S is per unit nominal
        # diameter and integrates to W / D x albedo): the closure on curves conserves
        # energy only against this, S D / W (the reference renderer uses the same).
        width = np.maximum(table.width, 1e-6)[:, :, None, None, None]
        self.resolved = table.values.astype(np.float64) / width  # (n_ti, n_psi, n_t, n_p, 3)
        self.psi_weights = psi_weights(table)[0][None, :, None, None, None]
        mean_width = np.maximum(table.width @ psi_weights(table)[0], 1e-6)
        self.values = psi_average(table) / mean_width[:, None, None, None, None]
        self.total = float(np.sum(self.values * self.weight))

    def floor(self) -> float:
        """Relative L1 of the psi average against the psi-resolved table (weighted
        alike): the part of the table no rotation-independent closure represents."""
        diff = np.abs(self.values - self.resolved) * self.psi_weights
        return float(
            np.sum(diff * self.weight) / np.sum(self.resolved * self.psi_weights * self.weight)
        )

    def closure(self, params: "ChiangParams | LobeMix", cosine: bool = False) -> np.ndarray:
        """Bin-averaged closure S (one lobe or a mix), shape (n_ti, 1, n_t, n_p, 3);
        with ``cosine`` the bin average of S cos(theta_o) instead."""
        weight = np.cos(self.theta_o)[..., None] if cosine else 1.0
        out = []
        for start in range(0, len(self.theta_i), self.incidences_per_call):
            theta_i = self.theta_i[start : start + self.incidences_per_call]
            s = closure_far_field(
                params,
                theta_i.reshape(-1, 1, 1, 1, 1),
                self.theta_o,
                self.phi_o,
                n_h=self.n_h,
                phi_bin=self.phi_bin,
            )
            out.append((s * weight).mean(axis=(3, 4)))
        return np.concatenate(out)[:, None]

    def reflection(self, lobe: ReflectionLobe, cosine: bool = False) -> np.ndarray:
        """The bin-averaged shape of a reflection lobe at colour 1, shape (n_ti, 1,
        n_t, n_p, 1) (``closure``'s, one channel); with ``cosine`` of S cos(theta_o)."""
        s = reflection_shape(
            lobe, self.theta_i.reshape(-1, 1, 1, 1, 1), self.theta_o, self.phi_o, self.phi_bin
        )
        s = s * np.cos(self.theta_o) if cosine else s
        return s.mean(axis=(3, 4))[:, None, ..., None]

    def reflection_reciprocity(self, lobe: ReflectionLobe) -> float:
        """How far the lobe is from reciprocal where the table is: its exit energy
        (``closure_energy``'s measure, which the energy match sets) over what a path
        tracer sees it scatter (``albedo_over_light``), less 1."""
        exit_energy = float(self._incidence_mean(self.reflection(lobe, cosine=True))[0])
        return exit_energy / albedo_over_light(lobe) - 1.0

    def error(self, params: "ChiangParams | LobeMix") -> float:
        return self.error_of(self.closure(params))

    def error_of(self, closure: np.ndarray) -> float:
        """The error of a bin-averaged closure array (``closure``'s shape)."""
        return float(np.sum(np.abs(closure - self.values) * self.weight) / self.total)

    def _incidence_mean(self, per_bin: np.ndarray) -> np.ndarray:
        w = self.incidence_weight[:, None, None, None, None]
        return np.sum(per_bin * w, axis=(0, 1, 2, 3)) * self.bin_solid_angle / w.sum()

    def table_energy(self) -> np.ndarray:
        """RGB energy the table scatters, sum of S cos(theta_o) dw over its exit bins
        (the tracer normalised each bin by its centre's cosine), averaged over the
        incidence nodes with the error's cos(theta_i) weights."""
        return self._incidence_mean(self.values * self.exit_cosine)

    def closure_energy(self, params: "ChiangParams | LobeMix") -> np.ndarray:
        """The same for the closure, S cos(theta_o) integrated within each bin."""
        return self._incidence_mean(self.closure(params, cosine=True))


SIGMA_RANGE = (1e-6, 1e3)  # absorption per unit fiber radius the energy match searches
ENERGY_TOLERANCE = 1e-7  # relative: the match ends once every channel is this close


def match_energy(
    model: TableErrorModel,
    params: ChiangParams,
    steps: int = 24,
    build: "Callable[[tuple[float, float, float]], ChiangParams | LobeMix] | None" = None,
) -> "ChiangParams | LobeMix":
    """``params`` with each channel's absorption set so that the closure's energy
    equals the table's (``TableErrorModel.table_energy``) to ``ENERGY_TOLERANCE``:
    per channel (the energy falls as sigma grows) the Illinois variant of regula
    falsi in log sigma, from a bracket about ``params``' own absorption
    (``_sigma_bracket``) within ``SIGMA_RANGE`` per unit radius, at most ``steps``
    steps; 0 where even 1e-6 scatters too little, 1e3 where even that is too bright.
    (Bisection over the range took 24 closure evaluations; this takes 9-15 for the
    same sigma to 1e-6: silk's whole fit 6.3 -> 3.7 s.) ``build`` makes the closure
    from the absorption (default: ``params`` with it; a mix gives every lobe its
    share)."""
    build = build or (lambda sigma: replace(params, absorption=sigma))
    target = model.table_energy()

    def excess(log_sigma: np.ndarray) -> np.ndarray:
        return model.closure_energy(build(tuple(float(x) for x in np.exp(log_sigma)))) - target

    (low, f_low), (high, f_high) = _sigma_bracket(excess, np.asarray(params.absorption, np.float64))
    dark = f_low <= 0  # even the least absorption scatters too little: none
    open_ = ~dark & (f_high < 0)  # a root inside the range
    best = high.copy()  # where even the most is too bright, and the root's estimate
    side = np.zeros(3)  # which end the last step replaced: -1 low, +1 high
    tolerance = ENERGY_TOLERANCE * np.maximum(np.abs(target), 1e-12)
    for _ in range(steps):
        if not open_.any():
            break
        secant = (low * f_high - high * f_low) / np.where(open_, f_high - f_low, 1.0)
        x = np.where(open_, secant, low)
        f = excess(x)
        best = np.where(open_, x, best)
        too_bright = f > 0
        # Illinois: an end kept twice in a row has its value halved, so it moves next.
        f_high = np.where(open_ & too_bright & (side < 0), 0.5 * f_high, f_high)
        f_low = np.where(open_ & ~too_bright & (side > 0), 0.5 * f_low, f_low)
        low, f_low = np.where(open_ & too_bright, x, low), np.where(open_ & too_bright, f, f_low)
        dim = open_ & ~too_bright
        high, f_high = np.where(dim, x, high), np.where(dim, f, f_high)
        side = np.where(too_bright, -1.0, 1.0)
        open_ &= np.abs(f) > tolerance
    sigma = np.where(dark, 0.0, np.exp(best))
    return build(tuple(float(x) for x in sigma))


def _sigma_bracket(
    excess: Callable[[np.ndarray], np.ndarray], start: np.ndarray
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Per channel a (log sigma, excess energy) pair below and above the root: first a
    factor e either side of ``start``'s sigma (the lobe's absorption so far, near the
    answer), then, where that holds no root, the end of ``SIGMA_RANGE`` past it (the
    excess falls as sigma grows)."""
    limits = np.log(SIGMA_RANGE)
    x0 = np.log(np.clip(start, *SIGMA_RANGE))
    low, high = np.maximum(x0 - 1.0, limits[0]), np.minimum(x0 + 1.0, limits[1])
    f_low, f_high = excess(low), excess(high)
    below = (f_low <= 0) & (low > limits[0])  # the root lies below the low end
    above = (f_high >= 0) & (high < limits[1])  # or above the high end
    if below.any() or above.any():
        x = np.where(below, limits[0], np.where(above, limits[1], low))
        f = excess(x)
        high, f_high = np.where(below, low, high), np.where(below, f_low, f_high)
        low, f_low = np.where(above, high, low), np.where(above, f_high, f_low)
        low, f_low = np.where(below, x, low), np.where(below, f, f_low)
        high, f_high = np.where(above, x, high), np.where(above, f, f_high)
    return (low, f_low), (high, f_high)


def second_lobes(
    model: TableErrorModel, first: ChiangParams, max_evaluations: int = SECOND_EVALUATIONS
) -> list[tuple[ChiangParams, float, float]]:
    """Candidates for the second lobe - its shape, its weight and its absorption
    factor (of ``first``'s) - beside ``first`` (its shape and absorption fixed, its
    closure computed once), from two searches of ``model``'s error of the mix:

    * from ``SECOND_START`` (a rough high-index lobe), the mix as it is;
    * from ``first``'s own shape at half its radial roughness, the mix scaled per
      channel to the table's energy (as the energy match after it will scale it), so
      that a lobe is not judged by the energy it takes from the first.

    The second finds the narrow back-scattered peak a smooth round fiber's table has
    about phi = 0 (polyester's: 0.22 /sr at theta_i 18 deg on the cone, where one lobe
    gives 0.14), which the first, losing energy with every step of weight, never
    reaches: polyester's full error 0.152 with one lobe, 0.147 with it (weight 0.63,
    radial roughness 0.16), its close-up 1.27 CIEDE2000 from the table's (the reference
    renderer). The first keeps its own: silk 0.310 against 0.321 from the second start,
    cotton 0.226 against 0.270 (scripts/bench_appearance.py's tables)."""
    fixed = model.closure(first)
    target = model.table_energy()

    def unpack(x: np.ndarray) -> tuple[ChiangParams, float, float]:
        factor = math.exp(float(np.clip(x[6], -SECOND_LOG_FACTOR, SECOND_LOG_FACTOR)))
        lobe = _to_params(x[:5], tuple(a * factor for a in first.absorption), SECOND_BOUNDS)
        return lobe, SECOND_WEIGHT_HIGH / (1.0 + math.exp(-float(x[5]))), factor

    def mixed(x: np.ndarray) -> np.ndarray:
        lobe, weight, _ = unpack(x)
        return (1.0 - weight) * fixed + weight * model.closure(lobe)

    def at_table_energy(x: np.ndarray) -> float:
        mix = mixed(x)
        energy = model._incidence_mean(mix * model.exit_cosine)
        return model.error_of(mix * (target / np.maximum(energy, 1e-300)))

    starts = (
        (replace(first, **SECOND_START), lambda x: model.error_of(mixed(x))),
        (replace(first, radial_roughness=0.5 * first.radial_roughness), at_table_energy),
    )
    found = []
    for start, error in starts:
        x0 = np.concatenate([_to_x(start, SECOND_BOUNDS), [-1.0, 0.0]])
        found.append(unpack(nelder_mead(error, x0, max_evaluations=max_evaluations)[0]))
    return found


def reflection_lobe(
    model: TableErrorModel, closure: LobeMix, max_evaluations: int = REFLECTION_EVALUATIONS
) -> tuple[ReflectionLobe, float]:
    """The reflection lobe (at colour 1) and the depth of its colour (``exp(-depth
    sigma)``, sigma the closure's first lobe's absorption) that minimise ``model``'s
    error beside ``closure`` (fixed, its closure computed once), among lobes within
    ``RECIPROCITY_TOLERANCE`` of reciprocal."""
    fixed = model.closure(closure)
    sigma = np.asarray(closure.lobes[0].absorption, np.float64)

    def unpack(x: np.ndarray) -> tuple[ReflectionLobe, float]:
        v = {
            name: lo + (hi - lo) / (1.0 + math.exp(-float(xi)))
            for xi, (name, lo, hi) in zip(x, REFLECTION_BOUNDS, strict=True)
        }
        depth = v.pop("depth")
        return ReflectionLobe(colour=(1.0, 1.0, 1.0), **v), depth

    alone = model.error_of(fixed)

    def error(x: np.ndarray) -> float:
        lobe, depth = unpack(x)
        if abs(model.reflection_reciprocity(lobe)) > RECIPROCITY_TOLERANCE:
            return alone + 1.0  # refused: worse than no lobe
        sheen = np.exp(-depth * sigma) * model.reflection(lobe)
        return model.error_of((1.0 - lobe.weight) * fixed + lobe.weight * sheen)

    x, _, _ = nelder_mead(error, REFLECTION_START, max_evaluations=max_evaluations)
    return unpack(x)


def physical_default(
    fiber: "str | FiberSpec",
    dye: "str | Dye | None",
    depth_of_shade: float,
    cross_section: "str | None" = None,
) -> ChiangParams:
    """What an artist gets from the fiber's physical values: the longitudinal roughness
    whose R lobe has the width Beckmann facets of RMS slope tan(beta) give (standard
    deviation sqrt(2) tan(beta): reflection doubles the facet tilt, in both slope
    components), through Chiang's roughness map; radial roughness tan(beta); the mean
    IOR, the dye's sigma, the profile's cuticle tilt."""
    spec = get_fiber(fiber)
    physical = physical_hair_params(spec, dye, depth_of_shade)
    tilt = math.radians(
        get_cross_section(cross_section or own_cross_section(spec)).cuticle_tilt_deg
    )
    slope = float(np.clip(physical.roughness, 0.0, 1.0))
    longitudinal = roughness_for_lobe_width(math.sqrt(2.0) * slope)
    return ChiangParams(
        longitudinal, slope, tilt, float(physical.ior), tuple(float(a) for a in physical.absorption)
    )


def roughness_for_lobe_width(std_rad: float) -> float:
    """Chiang's longitudinal roughness b with sqrt(v(b)) = ``std_rad`` (eq. 7 of Chiang
    et al. 2016 inverted by bisection; v is increasing in b), clipped to [0, 1]."""
    low, high = 0.0, 1.0
    if math.sqrt(longitudinal_variance(high)) <= std_rad:
        return high
    for _ in range(60):
        mid = 0.5 * (low + high)
        if math.sqrt(longitudinal_variance(mid)) < std_rad:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def fit_fiber(
    inputs: BakeInputs, progress=None, reflection: bool = True
) -> tuple[Table, FitResult]:
    """Bake (or load) the fiber's table and fit the closure to it from the physical
    default, with the fiber's ``FIBER_LOBES`` (and a reflection lobe where it earns its
    place, unless ``reflection`` is False); both are cached by their inputs (the fit in
    ``inputs.cache_dir`` too)."""
    spec = get_fiber(inputs.fiber)
    section = inputs.cross_section or own_cross_section(spec)
    table = bake(replace(inputs, cross_section=section), progress=progress)
    default = physical_default(spec, inputs.dye, inputs.depth_of_shade, section)
    lobes = FIBER_LOBES.get(spec.name, MAX_LOBES)
    fitted = fit_table(
        table,
        default,
        inputs.cache_dir,
        ior_range=ior_bounds(spec),
        max_lobes=lobes,
        reflection=reflection,
    )
    return table, fitted


def ior_bounds(fiber: FiberSpec) -> tuple[float, float]:
    """The fitted IOR's range: the fiber's two measured indices +- ``IOR_MARGIN``."""
    low = min(fiber.ior_parallel, fiber.ior_perpendicular) - IOR_MARGIN
    return low, max(fiber.ior_parallel, fiber.ior_perpendicular) + IOR_MARGIN


def _bounds(ior_range: tuple[float, float]) -> tuple:
    return tuple((n, *ior_range) if n == "ior" else (n, lo, hi) for n, lo, hi in BOUNDS)


def _to_params(x: np.ndarray, absorption, bounds=BOUNDS) -> ChiangParams:
    values = {}
    for xi, (name, lo, hi) in zip(x, bounds, strict=True):
        values[name] = lo + (hi - lo) / (1.0 + math.exp(-float(xi)))
    return ChiangParams(absorption=absorption, **values)


def _to_x(params: ChiangParams, bounds=BOUNDS) -> np.ndarray:
    out = []
    for name, lo, hi in bounds:
        f = (min(max(getattr(params, name), lo), hi) - lo) / (hi - lo)
        f = min(max(f, 0.05), 0.95)  # start inside the box, where the simplex can move
        out.append(math.log(f / (1 - f)))
    return np.array(out)


def fit_table(
    table: Table,
    default: ChiangParams,
    cache_dir: "str | Path | None" = None,
    max_evaluations: int = 160,
    ior_range: Optional[tuple[float, float]] = None,
    max_lobes: int = MAX_LOBES,
    reflection: bool = True,
) -> FitResult:
    """Fit the closure to the psi average of ``table`` starting from ``default`` (see
    the module docstring), the IOR within ``ior_range`` (default: the default's +-
    0.1), with up to ``max_lobes`` Chiang lobes and, with ``reflection``, a
    reflection lobe where it earns its place; cached by the table's key, the default,
    the range and the lobes."""
    ior_range = ior_range or (default.ior - 0.1, default.ior + 0.1)
    bounds = _bounds(ior_range)
    key = "fit-" + storage.content_key(
        {
            "v": FIT_VERSION,
            "table": table.meta.get("key"),
            "default": default.as_dict(),
            "max_evaluations": max_evaluations,
            "ior_range": list(ior_range),
            "max_lobes": max_lobes,
            "reflection": reflection,
        },
        24,
    )
    path = storage.cache_dir(cache_dir) / f"{key}.json"
    return remembered_json(
        path,
        lambda: _fitted(table, default, bounds, max_evaluations, max_lobes, reflection),
        lambda result: _fit_record(result, key, table.meta.get("key")),
        lambda data: _fit_restored(data, key, default),
        "closure fit",
    )


def _fitted(
    table: Table,
    default: ChiangParams,
    bounds,
    max_evaluations: int,
    max_lobes: int,
    reflection: bool,
) -> FitResult:
    """The fit ``fit_table`` caches (its cache field "miss")."""
    start = time.perf_counter()
    # Search on a coarser model; report both errors on the full one.
    coarse = TableErrorModel(table, n_h=12, sub=2, max_incidences=6)
    absorption = default.absorption
    x, _, evaluations = nelder_mead(
        lambda x: coarse.error(_to_params(x, absorption, bounds)),
        _to_x(default, bounds),
        max_evaluations=max_evaluations,
    )
    params = _to_params(x, absorption, bounds)
    model = TableErrorModel(table)
    default_error, error = model.error(default), model.error(params)
    if default_error < error:  # never a worse shape than the start
        params = default
    params = match_energy(model, params)
    error = one_lobe_error = model.error(params)
    one_lobe, closure = params, LobeMix.single(params)

    first = params  # the first lobe's shape (its absorption is what the matches set)

    def build(sigma) -> LobeMix:  # the closure so far with the first lobe's absorption
        return LobeMix.single(replace(first, absorption=sigma))

    # Each closure the fit may keep, as (closure, first lobe, error, builder): one lobe,
    # then each second-lobe mix that earns its place; each then with a reflection lobe
    # where that earns its place, and the least error is kept (the mix that is best
    # alone is not always the best beside a reflection lobe).
    chains = [(closure, params, error, build)]
    if max_lobes > 1:  # a sharp second lobe needs more offsets than the first's search
        for lobe, weight, factor in second_lobes(TableErrorModel(table, 24, 2, 8), params):

            def build_mix(sigma, lobe=lobe, weight=weight, factor=factor) -> LobeMix:
                second = replace(lobe, absorption=tuple(factor * a for a in sigma))
                return LobeMix((replace(first, absorption=sigma), second), (1.0 - weight, weight))

            mix = match_energy(model, params, build=build_mix)
            mix_error = model.error(mix)
            if mix_error <= (1.0 - LOBE_GAIN) * one_lobe_error:
                chains.append((mix, mix.lobes[0], mix_error, build_mix))
    if reflection:
        chains = [_with_reflection(model, *chain) for chain in chains]
    closure, params, error, _ = min(chains, key=lambda chain: chain[2])
    seconds = time.perf_counter() - start
    floor = model.floor()
    result = FitResult(
        params,
        error,
        default,
        default_error,
        evaluations,
        seconds,
        "miss",
        floor,
        closure,
        one_lobe,
        one_lobe_error,
    )
    if not (math.isfinite(error) and math.isfinite(default_error)):
        raise WorkError("the fit produced a non-finite error (is the table finite?)")
    return result


def _with_reflection(model: TableErrorModel, closure: LobeMix, params, error: float, build):
    """A fit's chain (closure, first lobe, error, builder of the closure from the first
    lobe's absorption) with a reflection lobe beside its Chiang lobes
    (``reflection_lobe``, energy matched), where that lowers the error by
    ``LOBE_GAIN``; else the chain as it was."""
    sheen, depth = reflection_lobe(model, closure)

    def build_sheen(sigma) -> LobeMix:
        colour = tuple(math.exp(-depth * a) for a in sigma)
        return replace(build(sigma), reflection=replace(sheen, colour=colour))

    with_sheen = match_energy(model, params, build=build_sheen)
    sheen_error = model.error(with_sheen)
    if sheen_error <= (1.0 - LOBE_GAIN) * error:
        return with_sheen, with_sheen.lobes[0], sheen_error, build_sheen
    return closure, params, error, build


def _fit_record(result: FitResult, key: str, table_key) -> dict:
    """The cache entry of a fit: its key, the table's and every field but the default
    and the cache state."""
    return {
        "key": key,
        "params": result.params.as_dict(),
        "error": result.error,
        "default_error": result.default_error,
        "evaluations": result.evaluations,
        "seconds": result.seconds,
        "floor": result.floor,
        "closure": result.closure.as_dict(),
        "one_lobe": result.one_lobe.as_dict(),
        "one_lobe_error": result.one_lobe_error,
        "table_key": table_key,
    }


def _fit_restored(data: dict, key: str, default: ChiangParams) -> FitResult:
    """The fit a cache entry holds (its cache field "hit"); an entry of another key or
    with a field missing or out of range is refused (ValueError, KeyError)."""
    if data.get("key") != key:
        raise ValueError(f"holds the entry {data.get('key')!r}, not {key!r}")
    params, one_lobe = (ChiangParams.from_dict(data[k]) for k in ("params", "one_lobe"))
    return FitResult(
        params=params,
        error=float(data["error"]),
        default=default,
        default_error=float(data["default_error"]),
        evaluations=int(data["evaluations"]),
        seconds=float(data["seconds"]),
        cache="hit",
        floor=float(data["floor"]),
        closure=LobeMix.from_dict(data["closure"]),
        one_lobe=one_lobe,
        one_lobe_error=float(data["one_lobe_error"]),
    )
