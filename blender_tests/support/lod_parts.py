"""What the level-of-detail tests read off built garment parts: the tiles' levels
near points, and each fiber bundle's curve level."""

import numpy as np
import pytest

from fibercloth_addon.core.lod.garment import GarmentParts
from fibercloth_addon.core.lod.levels import EVERY_FIBER, curve_level
from fibercloth_addon.core.lod.plan import TilePlan


def levels_near(plan: TilePlan, points: np.ndarray, origin: np.ndarray, slack: float):
    """Levels of the tiles within ``slack`` (m) of each point (N, 3) on a flat plane,
    whose flat coordinates are world ones less ``origin``: (N, 9)."""
    offsets = np.stack(np.meshgrid(*[[-slack, 0.0, slack]] * 2), -1).reshape(-1, 2)
    return np.stack([plan.levels_at(points[:, :2] - origin + d) for d in offsets], 1)


def curve_levels_of(parts: GarmentParts, radius_m: float) -> list[int]:
    """The curve level of each fiber bundle of ``parts`` from its radius (hairs by the
    level of the fibers before them: every fiber's radius is r, a thinned level's r m
    times its matched factor)."""
    radii = {EVERY_FIBER: radius_m}
    for key, match in parts.summary["curve_match"].items():
        m = int(key.split("/")[1])
        radii[curve_level(m)] = radius_m * m * match["factor"]
    levels, found = [], EVERY_FIBER
    for bundle in parts.warp + parts.weft:
        if not np.all(bundle.flyaway == 2):
            r = float(bundle.radius_m[0])
            found = min(radii, key=lambda level: abs(radii[level] - r))
            assert radii[found] == pytest.approx(r, rel=1e-5)
        levels.append(found)
    return levels
