"""Volume levels pass the light the real fibers pass: after matching, each level's
transmittance through the cloth (as Cycles shades it) equals the explicit
transmittance of the real fiber capsules on directions the match never saw."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.lod.patches import MatchPatch
from fibercloth_addon.core.lod.plan import finest_voxel_m
from fibercloth_addon.core.textile.fabric import Fabric
from fibercloth_addon.core.textile.swatch import volume_voxel_size
from fibercloth_addon.core.textile.yarn import default_yarn
from fibercloth_addon.core.volume.level_match import level_transmittance, matched_grid
from fibercloth_addon.core.volume.voxelize import subvoxels_for

# Normal incidence and 57 deg off the normal between warp and weft: not among the
# eight cosine-weighted directions the match uses.
HELD_OUT = np.array([[0.0, 0.0, -1.0], [0.6 * math.sin(1.0), 0.8 * math.sin(1.0), -math.cos(1.0)]])
RAYS = 3000
# One offset per level fits the hemispherical mean exactly; how the gamma law's
# transmittance falls with angle differs from the fibers' by up to ~0.025 at these
# directions (measured: levels 0-6 of the scarf's twill, 0.184-0.211 against 0.185
# at normal incidence, 0.036-0.066 against 0.042 at 57 deg). Stated model tolerance:
MODEL_TOLERANCE = 0.03


@pytest.fixture(scope="module")
def scarf_patch() -> MatchPatch:
    """The benchmark scarf's wool twill 2/2, 30 x 30 /cm of 30 tex."""
    fabric = Fabric("twill_2_2", 30.0, 30.0, 30.0, 30.0)
    return MatchPatch(fabric, get_fiber("wool"), default_yarn("wool"))


def held_out(patch, grid, side: float, voxel_m: float, offset: float):
    """Per held-out direction: the direction, the grid's transmittance at ``offset``,
    the fibers' and its stderr (RAYS rays each), and the grid's rays' origins."""
    for w in HELD_OUT:
        fibers, stderr = patch.fiber_transmittance(w[None], RAYS, seed=11)
        origins = patch.rays(side, voxel_m, w[None], RAYS, seed=12)[0]
        got = level_transmittance(grid, origins, w[None], offset)
        yield w, got, fibers, stderr, origins


@pytest.mark.parametrize("level", [0, 1, 3])
def test_matched_levels_pass_the_fibers_light_on_unseen_directions(scarf_patch, level):
    """Per held-out direction: |T_level - T_fibers| <= 3 stderr (binomial, RAYS rays)
    + MODEL_TOLERANCE; the unmatched level 1 (one sub-voxel: Beer-Lambert) misses it."""
    patch = scarf_patch
    h0 = finest_voxel_m(min(s.height_m for s in patch.sections), patch.spec.radius_m)
    h = h0 * 2**level
    grid, side = made = patch.level_grid(level, h)
    match = patch.match(level, h, made)  # matched on the grid made here
    assert match.after == pytest.approx(match.fibers, abs=1e-4)
    for w, got, fibers, stderr, origins in held_out(patch, grid, side, h, match.offset):
        assert abs(got - fibers) <= 3.0 * stderr + MODEL_TOLERANCE, (level, w, got, fibers)
        if level == 1:
            unmatched = level_transmittance(grid, origins, w[None], 0.0)
            assert abs(unmatched - fibers) > 3.0 * stderr + MODEL_TOLERANCE


def test_a_swatch_grid_of_the_real_fibers_matched_passes_their_light(scarf_patch):
    """A swatch volume's recipe (the real fibers voxelized at a quarter of the yarn
    radius, sub-voxels of a fiber diameter) matched by ``fiber_grid_match``: on the
    held-out directions within 3 stderr + MODEL_TOLERANCE of the fibers."""
    patch = scarf_patch
    h = volume_voxel_size(patch.spec, patch.yarn)
    k = subvoxels_for(h, 2.0 * patch.spec.radius_m)
    match = patch.fiber_grid_match(h, k)
    assert match.after == pytest.approx(match.fibers, abs=1e-4)
    grid, side = patch.fiber_grid(h, k)
    for w, got, fibers, stderr, _ in held_out(patch, grid, side, h, match.offset):
        assert abs(got - fibers) <= 3.0 * stderr + MODEL_TOLERANCE, (w, got, fibers)


def test_a_matched_grid_keeps_its_mean_and_stays_finite(scarf_patch):
    """The match changes only the variance: the mean extinction (what the real fibers'
    projected width fixes) is untouched, variances are finite and >= 0, and the most
    negative offset is Beer-Lambert (no variance)."""
    patch = scarf_patch
    h = 2.0 * finest_voxel_m(min(s.height_m for s in patch.sections), patch.spec.radius_m)
    grid, _ = patch.level_grid(1, h)
    match = patch.match(1, h)
    matched = matched_grid(grid, match.offset)
    np.testing.assert_array_equal(matched.sigma_mean, grid.sigma_mean)
    assert np.all(np.isfinite(matched.sigma_var)) and np.all(matched.sigma_var >= 0)
    assert np.any(matched.sigma_var != grid.sigma_var)
    flat = matched_grid(grid, -1e30)
    assert np.all(flat.sigma_var == 0)


def test_a_level_match_is_measured_once_per_cloth_and_a_broken_entry_remeasured(
    tmp_path, monkeypatch
):
    """A second patch of the same cloth reads the level match (and the fibers'
    transmittance it needs) from the cache without tracing a ray; an entry cut short
    or holding NaN is reported and measured again to the same numbers; another cloth
    (a sparser weft) gets entries of its own."""
    from fibercloth_addon.core.base.cache_entries import CacheWarning
    from fibercloth_addon.core.lod import patches

    fabric = Fabric("twill_2_2", 30.0, 30.0, 30.0, 30.0)
    yarn = default_yarn("wool")
    first = MatchPatch(fabric, "wool", yarn, tmp_path)
    h = 8.0 * first.finest_voxel_m()
    measured = first.match(3, h)
    entries = sorted(p.name for p in (tmp_path / "level_matches").iterdir())
    assert len(entries) == 2  # the fibers' transmittance and the level's match

    def no_trace(*args, **kwargs):
        raise AssertionError("a cached match traced rays")

    with monkeypatch.context() as m:
        m.setattr(patches, "fibers_transmittance", no_trace)
        m.setattr(patches, "match_level", no_trace)
        assert MatchPatch(fabric, "wool", yarn, tmp_path).match(3, h) == measured
    for broken, path in zip(
        ("{broken", '{"fibers": NaN}'), sorted((tmp_path / "level_matches").iterdir()), strict=True
    ):
        path.write_text(broken)
    with pytest.warns(CacheWarning, match="rebuilding it"):
        again = MatchPatch(fabric, "wool", yarn, tmp_path).match(3, h)
    assert again == measured
    sparser = Fabric("twill_2_2", 30.0, 26.0, 30.0, 30.0)
    MatchPatch(sparser, "wool", yarn, tmp_path).match(3, h)
    assert len(list((tmp_path / "level_matches").iterdir())) == 4
