"""A cloth volume's scattering fitted to the look of the fibers it replaces (no bpy).

A volume level passes the light its fibers pass (``level_match``), but with the
table's albedo and orientation-averaged phase it does not *look* like them: fibers
lying in the cloth's plane send light where a scattering-angle phase cannot (their
specular cones are oriented by the fiber), and the colourless surface reflection of
the top fibers keeps the cloth lighter than a volume whose every event is dyed (the
measured gap: docs/measurements.md).

As in appearance-preserving downsampling of scattering media (Zhao et al. 2016,
"Downsampling scattering parameters for rendering anisotropic media", ACM TOG 35(6):
coarse volumes get an albedo and phase optimised so that they render like the fine
one), the volume's Henyey-Greenstein g and RGB albedo are fitted so that a flat patch
of it renders, in a few views, the colour the same patch renders as fibers
(``fit_volume_look``; the renders are the Blender layer's). The fit:

1. g: the volume is rendered at points of ``PHASE_GRID`` with the table's albedo; the
   g whose luminance is closest to the fibers' in every view (sum of squared log
   ratios) is refined by a parabola through it and its neighbours. The search starts
   at the grid's middle three points and adds a neighbour only while the least miss
   is at an end of those rendered (``_phase_search``): the same g as rendering the
   whole grid wherever the miss falls to one minimum and rises, at fewer renders;
2. albedo, per channel at that g: the sum over views of the channel is matched by
   secant steps in s = sqrt(1 - albedo), in which a thick slab's diffuse reflectance,
   about (1 - s) / (1 + s), is nearly linear (the first step uses that model), the
   albedo kept in [0, 1]; channels are independent in an RGB renderer. The steps stop
   once every channel is within ``ALBEDO_TOLERANCE`` of the fibers', or when no channel
   would move (a white look already at albedo 1 and still darker than its fibers: the
   same render again would change nothing).

Every HG candidate is kept; the one with the smallest colour error (CIEDE2000, summed
squares over views) wins.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ..base.errors import InputError
from ..base.progress import Progress
from ..fiber.colour import rgb_delta_e

FIT_VERSION = 3  # part of cached fits' keys: bump when the fit or its renders change
PHASE_GRID = (-0.3, 0.0, 0.3, 0.6, 0.85)
ALBEDO_STEPS = 3  # renders of the albedo stage at most
# The albedo stage stops once every channel's sum over the views is this close to the
# fibers' (relative): 0.5 % of luminance is 0.1 in CIELAB L* at the cloth's lightness
# (Y ~ 0.1-0.5), and the secant's next step changes the albedo by less than that again.
ALBEDO_TOLERANCE = 0.005
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 / linear sRGB Y weights
DARK = 1e-4  # radiance floor in ratios (a black channel of a render)

# (albedo (3,), HG g, or None for the table's own phase) -> mean linear RGB per view (V, 3)
Renderer = Callable[[np.ndarray, "float | None"], np.ndarray]


@dataclass(frozen=True)
class VolumeLook:
    """A fitted volume look: ``albedo`` (RGB) and HG ``g``; ``table_albedo`` and
    ``table_g`` what the table gave; per view the fibers' and the fitted volume's
    mean linear RGB, their CIEDE2000 ``delta_e`` and the table volume's
    ``table_delta_e``; ``renders`` volume renders used."""

    albedo: tuple[float, float, float]
    g: float
    table_albedo: tuple[float, float, float]
    table_g: float
    fiber_rgb: tuple[tuple[float, float, float], ...]
    volume_rgb: tuple[tuple[float, float, float], ...]
    delta_e: tuple[float, ...]
    table_delta_e: tuple[float, ...]
    renders: int

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, record: dict) -> "VolumeLook":
        """The look a record of ``as_dict`` holds; a malformed record is refused."""
        try:
            look = cls(
                albedo=rgb_triple(record["albedo"]),
                g=float(record["g"]),
                table_albedo=rgb_triple(record["table_albedo"]),
                table_g=float(record["table_g"]),
                table_delta_e=tuple(float(x) for x in record["table_delta_e"]),
                **per_view_fields(record),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(f"volume look record is malformed: {error}") from None
        values = [*look.albedo, look.g]
        if not all(map(math.isfinite, values)) or not (
            min(look.albedo) >= 0 and max(look.albedo) <= 1 and abs(look.g) < 1
        ):
            raise InputError(f"volume look record out of range: albedo {look.albedo}, g {look.g}")
        return look


def per_view_fields(record: dict) -> dict:
    """A fit record's per-view fields (``fiber_rgb``, ``volume_rgb``, ``delta_e``) and
    its ``renders``, typed; KeyError, TypeError or ValueError where malformed."""
    return {
        "fiber_rgb": tuple(rgb_triple(c) for c in record["fiber_rgb"]),
        "volume_rgb": tuple(rgb_triple(c) for c in record["volume_rgb"]),
        "delta_e": tuple(float(x) for x in record["delta_e"]),
        "renders": int(record["renders"]),
    }


def rgb_triple(values: Sequence[float]) -> tuple[float, float, float]:
    r, g, b = (float(v) for v in values)
    return r, g, b


def checked_rgb(rgb: np.ndarray, views: int, what: str) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.shape != (views, 3) or not np.all(np.isfinite(rgb)) or np.any(rgb < 0):
        raise InputError(f"{what} must be finite non-negative RGB per view ({views}, 3)")
    return rgb


def _luminance_miss(rgb: np.ndarray, reference: np.ndarray) -> float:
    """Sum over views of the squared log ratio of luminance."""
    ratio = (rgb @ LUMINANCE + DARK) / (reference @ LUMINANCE + DARK)
    return float(np.sum(np.log(ratio) ** 2))


def _refined_minimum(xs: Sequence[float], ys: Sequence[float]) -> float:
    """The grid point of least ``ys``, moved to the minimum of the parabola through it
    and its neighbours when that lies between them."""
    k = int(np.argmin(ys))
    if k == 0 or k == len(xs) - 1:
        return float(xs[k])
    (x0, x1, x2), (y0, y1, y2) = xs[k - 1 : k + 2], ys[k - 1 : k + 2]
    denominator = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / denominator
    b = (x2**2 * (y0 - y1) + x1**2 * (y2 - y0) + x0**2 * (y1 - y2)) / denominator
    if a <= 0:
        return float(x1)
    return float(np.clip(-b / (2 * a), x0, x2))


def _phase_search(miss: Callable[[float], float]) -> float:
    """The refined least-miss g over ``PHASE_GRID``, ``miss`` called on a contiguous
    run of grid points: the middle three, widened by one point at a time on the side
    of the least miss while it is at an end of the run and the grid goes on."""
    first = max(0, len(PHASE_GRID) // 2 - 1)
    last = min(len(PHASE_GRID), first + 3)
    misses = {k: miss(PHASE_GRID[k]) for k in range(first, last)}
    while True:
        k = min(misses, key=misses.get)
        if k == first and first > 0:
            first -= 1
            misses[first] = miss(PHASE_GRID[first])
        elif k == last - 1 and last < len(PHASE_GRID):
            misses[last] = miss(PHASE_GRID[last])
            last += 1
        else:
            keys = range(first, last)
            return _refined_minimum([PHASE_GRID[j] for j in keys], [misses[j] for j in keys])


def _model_s(reflectance: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """s = sqrt(1 - albedo) at which ``scale`` (1 - s) / (1 + s) equals ``reflectance``."""
    r = np.clip(reflectance / np.maximum(scale, DARK), 0.0, 1.0)
    return (1.0 - r) / (1.0 + r)


def _secant(s: list[np.ndarray], sums: list[np.ndarray], target: np.ndarray) -> np.ndarray:
    """The next s per channel from the last two (s, rendered sum) pairs: the secant
    root of sum = target (reflectance falls as s grows; a flat or rising pair, noise,
    stays put), kept in [0, 1]."""
    ds = s[1] - s[0]
    slope = np.divide(sums[1] - sums[0], ds, out=np.zeros_like(ds), where=ds != 0)
    falling = slope < 0
    step = np.divide(target - sums[1], slope, out=np.zeros_like(ds), where=falling)
    return np.clip(s[1] + step, 0.0, 1.0)


def _matched(sums: np.ndarray, target: np.ndarray) -> bool:
    """Whether every channel's rendered sum is within ``ALBEDO_TOLERANCE`` of the
    target's (relative, above the ``DARK`` floor)."""
    return bool(np.all(np.abs(sums - target) <= ALBEDO_TOLERANCE * np.maximum(target, DARK)))


def fit_volume_look(
    fiber_rgb: np.ndarray,
    render: Renderer,
    table_albedo: Sequence[float],
    table_g: float,
    progress: Progress = None,
) -> VolumeLook:
    """Fit the volume's HG g and RGB albedo so that ``render(albedo, g)`` (mean linear
    RGB per view, (V, 3)) matches ``fiber_rgb`` (the fibers' renders of the same views);
    ``table_g`` is the mean cosine of the table's phase, which ``render(albedo, None)``
    applies (the table's look, reported, and a candidate like the others)."""
    reference = checked_rgb(fiber_rgb, len(fiber_rgb), "fiber_rgb")
    views = len(reference)
    albedo0 = np.clip(np.asarray(table_albedo, dtype=np.float64), 0.0, 1.0)
    tried: list[tuple[np.ndarray, "float | None", np.ndarray]] = []
    total = len(PHASE_GRID) + 2 + ALBEDO_STEPS  # at most

    def shade(albedo: np.ndarray, g: "float | None") -> np.ndarray:
        rgb = checked_rgb(render(albedo, g), views, "a volume render")
        tried.append((albedo.copy(), g, rgb))
        if progress:
            progress(len(tried) / total)
        return rgb

    table_rgb = shade(albedo0, None)
    g = _phase_search(lambda g: _luminance_miss(shade(albedo0, g), reference))
    target = reference.sum(axis=0)
    s = [np.sqrt(1.0 - albedo0)]
    sums = [shade(albedo0, g).sum(axis=0)]
    scale = sums[0] * (1.0 + s[0]) / np.maximum(1.0 - s[0], DARK)
    s.append(np.where(s[0] < 1.0, _model_s(target, scale), s[0]))
    for step in range(ALBEDO_STEPS):
        if _matched(sums[-1], target) or np.array_equal(s[-1], s[-2]):
            break  # matched, or no channel can move (each at a bound or flat): a repeat
        sums.append(shade(1.0 - s[-1] ** 2, g).sum(axis=0))
        if step < ALBEDO_STEPS - 1:
            s.append(_secant(s[-2:], sums[-2:], target))
    if progress:
        progress(1.0)
    fitted = tried[1:]  # HG candidates (the table's own phase is reported, not chosen)
    errors = [float(np.sum(rgb_delta_e(rgb, reference) ** 2)) for _, _, rgb in fitted]
    best_albedo, best_g, best_rgb = fitted[int(np.argmin(errors))]
    return VolumeLook(
        albedo=rgb_triple(best_albedo),
        g=float(best_g),
        table_albedo=rgb_triple(albedo0),
        table_g=float(table_g),
        fiber_rgb=tuple(rgb_triple(c) for c in reference),
        volume_rgb=tuple(rgb_triple(c) for c in best_rgb),
        delta_e=tuple(float(x) for x in rgb_delta_e(best_rgb, reference)),
        table_delta_e=tuple(float(x) for x in rgb_delta_e(table_rgb, reference)),
        renders=len(tried),
    )
