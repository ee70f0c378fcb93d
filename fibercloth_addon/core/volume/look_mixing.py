"""How intimately a designed cloth's looks mix in its volume voxels, fitted to its
fibers (no bpy).

A voxel holding two looks mixes their albedos between side by side and intimately
(``shares.voxel_looks``' ``intimacy``). Where between depends on how far light runs in
the cloth against its yarns' width, so it is fitted per cloth and volume level as its
looks are (``volume_look``, after Zhao et al. 2016): a flat patch woven of the two
most different looks (warp of one, weft of the other) renders as fibers and as its
volume at intimacy 0 and 1, and the intimacy whose luminance, summed over the views,
is the fibers' is found by regula falsi on that bracket (the volume's luminance falls
as the intimacy grows: the share-averaged albedo reflects less than the looks side by
side). Outside the bracket the nearer end is kept.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ..base.errors import InputError
from ..base.progress import Progress
from ..fiber.colour import rgb_delta_e
from .volume_look import LUMINANCE, checked_rgb, per_view_fields, rgb_triple

MIXING_VERSION = 1  # part of cached mixing fits' keys: bump when the fit or its renders change
MIXING_STEPS = 2  # renders inside the bracket at most
# Stop once the luminance sum is this close to the fibers' (relative), as the albedo
# stage does (``volume_look.ALBEDO_TOLERANCE``).
MIXING_TOLERANCE = 0.005

# intimacy in [0, 1] -> mean linear RGB per view (V, 3)
MixRenderer = Callable[[float], np.ndarray]


@dataclass(frozen=True)
class LookMixing:
    """A fitted ``intimacy``; per view the fibers' and the volume's mean linear RGB at
    it and their CIEDE2000 ``delta_e``, and ``side_by_side_delta_e`` at intimacy 0;
    ``renders`` volume renders used."""

    intimacy: float
    fiber_rgb: tuple[tuple[float, float, float], ...]
    volume_rgb: tuple[tuple[float, float, float], ...]
    delta_e: tuple[float, ...]
    side_by_side_delta_e: tuple[float, ...]
    renders: int

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, record: dict) -> "LookMixing":
        """The mixing a record of ``as_dict`` holds; a malformed one is refused."""
        try:
            mixing = cls(
                intimacy=float(record["intimacy"]),
                side_by_side_delta_e=tuple(float(x) for x in record["side_by_side_delta_e"]),
                **per_view_fields(record),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise InputError(f"look mixing record is malformed: {error}") from None
        if not 0.0 <= mixing.intimacy <= 1.0:  # NaN fails too
            raise InputError(f"look mixing record out of range: intimacy {mixing.intimacy}")
        return mixing


def fit_intimacy(
    fiber_rgb: np.ndarray, render: MixRenderer, progress: Progress = None
) -> LookMixing:
    """The intimacy at which ``render(t)`` (the designed patch's volume, mean linear RGB
    per view) has the luminance of ``fiber_rgb`` (its fibers in the same views)."""
    reference = checked_rgb(fiber_rgb, len(fiber_rgb), "fiber_rgb")
    target = float(np.sum(reference @ LUMINANCE))
    tried: dict[float, tuple[np.ndarray, float]] = {}  # t -> (its render, luminance sum)

    def shade(t: float) -> float:
        rgb = checked_rgb(render(t), len(reference), "a render")
        tried[t] = rgb, float(np.sum(rgb @ LUMINANCE))
        if progress:
            progress(len(tried) / (2 + MIXING_STEPS))
        return tried[t][1]

    low, high = (0.0, shade(0.0)), (1.0, shade(1.0))  # (t, luminance): falling in t
    for _ in range(MIXING_STEPS):
        if not high[1] < target < low[1]:
            break
        t = low[0] + (low[1] - target) * (high[0] - low[0]) / (low[1] - high[1])
        found = (t, shade(t))
        if abs(found[1] - target) <= MIXING_TOLERANCE * target:
            break
        low, high = (found, high) if found[1] > target else (low, found)
    best = min(tried, key=lambda t: abs(tried[t][1] - target))
    return LookMixing(
        intimacy=float(best),
        fiber_rgb=tuple(rgb_triple(c) for c in reference),
        volume_rgb=tuple(rgb_triple(c) for c in tried[best][0]),
        delta_e=tuple(float(x) for x in rgb_delta_e(tried[best][0], reference)),
        side_by_side_delta_e=tuple(float(x) for x in rgb_delta_e(tried[0.0][0], reference)),
        renders=len(tried),
    )
