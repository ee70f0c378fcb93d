"""Level of detail for knits (core.knit_lod): pieces stay over their own tiles and
together are the whole course, proxies keep the real fibers' projected width, and
each level passes the light the real knit passes (directions it was not matched on)."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.lod.knit_garment import (
    KnitMatchPatch,
    cloth_patch,
    knit_garment_on_surface,
    proxy_every,
)
from fibercloth_addon.core.lod.levels import EVERY_FIBER
from fibercloth_addon.core.lod.patches import MatchPatch
from fibercloth_addon.core.lod.plan import LevelPolicy
from fibercloth_addon.core.textile.fabric import Fabric
from fibercloth_addon.core.textile.knit import Knit, course_paths, knit_bundles, stitch_types
from fibercloth_addon.core.textile.knit_layout import knit_extent, knit_origin
from fibercloth_addon.core.textile.yarn import default_yarn
from fibercloth_addon.core.volume.level_match import level_transmittance

from support.lod_parts import curve_levels_of, levels_near
from support.views import look_at, plane

JERSEY = Knit("stockinette", 5.0, 7.0, 60.0, 0.6)
BARE_WOOL = default_yarn("wool", hair_density_per_m=0.0, loop_density_per_m=0.0)


def widths(bundles) -> np.ndarray:
    """2 r L of every fiber (m^2)."""
    out = []
    for b in bundles:
        length = np.linalg.norm(np.diff(b.points.astype(np.float64), axis=1), axis=2).sum(1)
        out.append(2.0 * b.radius_m.astype(np.float64) * length)
    return np.concatenate(out)


@pytest.mark.parametrize("voxel_m", [2e-4, 8e-4])
def test_knit_proxies_keep_the_real_fibers_extinction(voxel_m):
    """The proxies of a level (every m-th fiber, widened m times) have the real
    fibers' projected width along three courses of a 4-wale patch, within 5 standard
    errors of their mean (from the real fibers' spread) + 0.5 %."""
    shape = JERSEY.geometry("wool")
    paths = course_paths(JERSEY, shape, stitch_types("stockinette", 4, 4))[:3]
    real = widths(knit_bundles(JERSEY, "wool", BARE_WOOL, paths))
    patch = KnitMatchPatch(JERSEY, "wool", BARE_WOOL)
    proxies = widths(patch.proxies(paths, voxel_m))
    every = proxy_every(JERSEY, get_fiber("wool"), BARE_WOOL, shape, voxel_m)
    assert every > 1 and len(proxies) < len(real)
    stderr = real.std() / real.mean() / math.sqrt(len(proxies))
    assert abs(proxies.sum() / real.sum() - 1.0) <= 5.0 * stderr + 0.005


def test_knit_levels_pass_the_knits_light_in_unmatched_directions():
    """Levels 0 and 2 of the jersey, matched over the usual 8 directions, pass the
    real knit's light (explicit rays through the fibers) at normal incidence and at
    60 degrees, which the match never used: within 3 standard errors + 0.03."""
    patch = KnitMatchPatch(JERSEY, "wool", BARE_WOOL)
    held_out = np.array([[0.0, 0.0, -1.0], [math.sin(math.pi / 3), 0.0, -0.5]])
    fibers, stderr = patch.fiber_transmittance(held_out, 2048, seed=7)
    for level in (0, 2):
        h = patch.finest_voxel_m() * 2**level
        grid, side = made = patch.level_grid(level, h)
        match = patch.match(level, h, made)  # matched on the grid made here
        origins = patch.rays(side, h, held_out, 2048, seed=7)[0]
        passed = level_transmittance(grid, origins, held_out, match.offset)
        assert abs(passed - fibers) <= 3.0 * stderr + 0.03, (level, passed, fibers, match)


def test_knit_pieces_stay_in_their_tiles(monkeypatch):
    """A 3 x 3 cm plane seen close at a grazing angle: the course fibers (every fiber
    and thinned) lie over their level's tiles (within a loop's reach), every volume
    level's segments over its own tiles,
    and the summary counts what was built. (Matched on a 2-stitch patch: the match's
    own accuracy is the test above's.)"""
    monkeypatch.setattr(KnitMatchPatch, "spacings", 2)
    surface = plane(0.03, 12)
    camera = look_at([0.015, -0.002, 0.004], [0.015, 0.01, 0.0])
    policy = LevelPolicy(tile_m=2.5e-3)
    parts = knit_garment_on_surface(surface, JERSEY, "wool", BARE_WOOL, camera, policy)
    plan = parts.plan
    assert parts.warp and not parts.weft and parts.volumes
    shape = JERSEY.geometry("wool")
    wales, courses, reach = knit_extent(surface, JERSEY, shape)
    origin = knit_origin(surface, reach) * 0.03  # flat (0, 0) in m on this plane
    slack = shape.loop_height_m + 2.0 * shape.diameter_m

    levels = curve_levels_of(parts, get_fiber("wool").radius_m)
    assert EVERY_FIBER in levels and len(set(levels)) >= 2  # every fiber and a thinned level
    for bundle, level in zip(parts.warp, levels, strict=True):
        near = levels_near(plan, bundle.points.reshape(-1, 3), origin, slack)
        assert np.all((near == level).any(axis=1)), level
    fiber_points = np.concatenate([b.points.reshape(-1, 3) for b in parts.warp])
    for level, part in parts.volumes.items():
        near = levels_near(plan, part.segments.start, origin, slack)
        assert np.all((near == level).any(axis=1)), level
    assert parts.summary["wales"] == wales and parts.summary["courses"] == courses
    assert parts.summary["fiber_points"] == len(fiber_points)


def test_the_cloth_patch_follows_the_cloth():
    assert isinstance(cloth_patch(JERSEY, "wool", BARE_WOOL), KnitMatchPatch)
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    assert isinstance(cloth_patch(fabric, "wool", BARE_WOOL), MatchPatch)
