"""Level of detail for cloth on a mesh: the frustum and pixel footprint against their
closed forms, tiles' levels following distance, yarn runs partitioning each yarn,
the proxies' extinction equal to the real fibers', the first-order surface map
against the exact one, and the levels' pieces staying in their own tiles."""

import math
from dataclasses import replace

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.lod import sampling
from fibercloth_addon.core.lod.camera import CameraView
from fibercloth_addon.core.lod.garment import garment_on_surface, scaled_radii
from fibercloth_addon.core.lod.levels import (
    EVERY_FIBER,
    OFF_MESH,
    OFFSCREEN,
    curve_level,
    curve_stride,
    detail_rank,
    is_curves,
)
from fibercloth_addon.core.lod.patches import MatchPatch, looks_by_set
from fibercloth_addon.core.lod.plan import (
    SHADOW_BLUR,
    LevelPolicy,
    TilePlan,
    design_voxel_m,
    plan_for,
    plan_tiles,
    shot_plan,
    split_by_level,
)
from fibercloth_addon.core.lod.sampling import (
    length_factor,
    level_bundles,
    path_samples,
    thinned_set_bundles,
    thinned_yarn,
    volume_run,
    yarn_proxies_at,
    yarn_proxy_bundles,
    yarn_proxy_radii,
    yarn_stride,
)
from fibercloth_addon.core.textile.fabric import Fabric, set_length_ratio, set_paths
from fibercloth_addon.core.textile.surface import UVSurface, fabric_on_surface, surface_layout
from fibercloth_addon.core.textile.swatch import fabric_set_bundles, fabric_yarn
from fibercloth_addon.core.textile.yarn import default_yarn
from fibercloth_addon.core.volume.level_match import fibers_transmittance
from fibercloth_addon.core.volume.voxelize import fiber_segments
from fibercloth_dev.meshes import grid_mesh

from support.lod_parts import curve_levels_of, levels_near
from support.views import TAN20, look_at, plane


def test_camera_frustum_and_footprint_match_their_closed_forms():
    """A camera at the origin looking down -z: a pixel at depth d is 2 d tan(20 deg) /
    256 wide; a sphere is seen iff its distance to each side plane (or the camera's
    front) is at most its radius - checked against the plane distances computed here."""
    camera = CameraView(np.zeros(3), np.eye(3), (-TAN20, TAN20, -TAN20, TAN20), 256, 256)
    depth = np.array([0.01, 0.1, 1.0])
    np.testing.assert_allclose(camera.metres_per_pixel(depth), 2 * depth * TAN20 / 256, 1e-12)
    rng = np.random.default_rng(3)
    centres = rng.uniform(-1.0, 1.0, (4000, 3))
    radii = rng.uniform(0.0, 0.3, 4000)
    normal = np.array([math.cos(math.radians(20.0)), math.sin(math.radians(20.0))])
    x, y, d = centres[:, 0], centres[:, 1], -centres[:, 2]
    # Outward distances to the four side planes through the origin.
    sides = [normal[0] * c * sign - normal[1] * d for c in (x, y) for sign in (1.0, -1.0)]
    expected = (d >= -radii) & np.all(np.stack(sides) <= radii, axis=0)
    np.testing.assert_array_equal(camera.sees(centres, radii), expected)
    with pytest.raises(InputError, match="frame"):
        CameraView(np.zeros(3), np.eye(3), (1.0, -1.0, -1.0, 1.0), 256, 256)


def test_tile_levels_follow_distance_and_skip_what_is_unseen():
    """A 10 x 10 cm plane seen at a grazing angle: the level never decreases with a
    tile's nearest depth; tiles with fibers have a fiber of at least fiber_px pixels
    (and the next level's do not); volume level j has voxels of at most voxel_px
    pixels; tiles outside the view are OFFSCREEN ('drop') or one shadow level."""
    surface = plane(0.1)
    camera = look_at([0.05, -0.005, 0.006], [0.05, 0.03, 0.0])
    radius = get_fiber("wool").radius_m
    policy = LevelPolicy(tile_m=2.5e-3, offscreen="drop")
    plan = plan_tiles(surface, np.zeros(2), (0.1, 0.1), 5e-4, camera, radius, 1e-4, policy)
    seen = plan.level != OFFSCREEN
    assert {EVERY_FIBER, OFFSCREEN} <= set(np.unique(plan.level)) and (plan.level >= 1).any()
    assert not (plan.level == OFF_MESH).any()
    order = np.argsort(plan.footprint_m[seen])
    levels = plan.level[seen][order]
    assert np.all(np.diff(levels) >= 0)
    fibers = plan.level == EVERY_FIBER
    assert np.all(2 * radius / plan.footprint_m[fibers] >= policy.fiber_px)
    assert np.all(2 * radius / plan.footprint_m[seen & ~fibers] < policy.fiber_px)
    volume = plan.level >= 1
    voxel = np.array([plan.voxel_size(j) for j in plan.level[volume]])
    assert np.all(voxel <= policy.voxel_px * plan.footprint_m[volume] * (1 + 1e-12))
    shadow = plan_tiles(
        surface,
        np.zeros(2),
        (0.1, 0.1),
        5e-4,
        camera,
        radius,
        1e-4,
        replace(policy, offscreen="volume"),
    )
    unseen = shadow.level[~seen]
    assert len(np.unique(unseen)) == 1 and unseen[0] >= max(2, plan.level.max())


def test_curves_reach_a_pixel_per_yarn_and_one_fiber_per_ply():
    """The scarf's wool (2 plies of 20 fibers) on a 12 cm plane seen low along it: the
    default policy builds curves on every tile that curves to 2 px per yarn spacing
    with 3 fibers per ply (the policy before) build them on and on more, its sparsest
    level keeping under three fibers per ply (every 8th of 20; before, at least three:
    every 4th), and a volume only where a yarn spacing spans under a pixel."""
    fabric, yarn = Fabric("plain", 22.0, 20.0, 41.7, 41.7), default_yarn("wool")
    surface = plane(0.12)
    camera = look_at([0.06, -0.015, 0.012], [0.06, 0.025, 0.0])
    policy, before = LevelPolicy(), LevelPolicy(yarn_px=2.0, min_fibers_per_ply=3)
    plans = [plan_for(surface, fabric, "wool", yarn, camera, p) for p in (policy, before)]
    seen = np.isfinite(plans[0].footprint_m)
    curves, curves_before = ((OFFSCREEN < p.level) & (p.level <= EVERY_FIBER) & seen for p in plans)
    assert np.all(curves[curves_before]) and curves.sum() > curves_before.sum()
    per_ply = fabric_yarn(fabric, "wool", yarn, fabric.warp_tex).fibers_per_ply
    assert max(curve_stride(j) for j in plans[1].level[curves_before]) <= per_ply // 3
    assert per_ply // 3 < max(curve_stride(j) for j in plans[0].level[curves]) <= per_ply
    spacing = min(fabric.warp_spacing_m, fabric.weft_spacing_m)
    assert np.all(spacing >= policy.yarn_px * plans[0].footprint_m[curves])
    assert np.all(spacing < policy.yarn_px * plans[0].footprint_m[seen & (plans[0].level >= 0)])


def test_a_resolved_colour_run_gets_voxels_of_an_eighth_of_it_but_not_under_a_pixel():
    """Per tile's footprint (m per pixel), the largest voxel: ``voxel_px`` pixels; where
    a design's run spans more than a pixel, at most an eighth of the run, never under a
    pixel; 0 (level 0) where unseen - and the plan's look levels keep to it, its density
    levels those of one look (``refined_designs``; without, the levels themselves keep to it)."""
    policy = LevelPolicy()
    run = 1e-3
    footprint = np.append(run / np.array([0.8, 1.5, 7.0, 12.0, 24.0]), np.inf)
    allowed = design_voxel_m(footprint, run, policy)
    pixels = allowed[:-1] / footprint[:-1]
    assert pixels == pytest.approx([2.0, 1.0, 1.0, 1.5, 2.0]) and allowed[-1] == 0.0
    plain = design_voxel_m(footprint, math.inf, policy)
    assert np.all(plain[:-1] == policy.voxel_px * footprint[:-1])
    surface = plane(0.1)
    camera = look_at([0.05, -0.005, 0.02], [0.05, 0.05, 0.0])
    radius = get_fiber("cotton").radius_m
    args = (surface, np.zeros(2), (0.1, 0.1), 5e-4, camera, radius, 5e-5, policy)
    designed, one_look = (plan_tiles(*args, 3e-4, 1, r) for r in (2.6e-3, math.inf))
    np.testing.assert_array_equal(designed.level, one_look.level)
    np.testing.assert_array_equal(one_look.design_levels, one_look.level)
    args = args[:-1] + (LevelPolicy(refined_designs=False),)
    coarse = plan_tiles(*args, 3e-4, 1, 2.6e-3)
    np.testing.assert_array_equal(coarse.design_levels, coarse.level)
    for levels, plan in ((designed.design_levels, designed), (coarse.level, coarse)):
        volume = (plan.level >= 0) & np.isfinite(plan.footprint_m)
        assert volume.any() and np.all(levels <= one_look.level)
        assert np.any(levels[volume] < one_look.level[volume])
        voxel = plan.voxel_m * 2.0 ** levels[volume]
        bound = design_voxel_m(plan.footprint_m[volume], 2.6e-3, policy)
        assert np.all((voxel <= bound * (1 + 1e-12)) | (levels[volume] == 0))
    np.testing.assert_array_equal(designed.design_levels, coarse.level)
    for j in np.unique(designed.level[designed.level >= 0]).tolist():
        assert designed.design_level(j) == designed.design_levels[designed.level == j].min()


def test_a_shots_plan_is_each_tiles_finest_over_its_frames():
    """Three frames of a shot: the camera panning along a 10 cm plane, the last with
    the plane lifted 2 cm towards it (a moved surface). A rigidly moved surface plans
    as the same mesh built where it moved (its scale is unchanged); the shot's plan
    gives each tile the finest level any frame's own plan asks (least detail rank),
    a tile coarser than that in no frame, finer than every frame's in none."""
    rest = plane(0.1)
    policy = LevelPolicy(tile_m=5e-3, offscreen="drop")
    radius = get_fiber("wool").radius_m
    lifted = rest.positions + np.array([0.0, 0.0, 0.02])
    frames = [
        (rest, look_at([0.02, -0.01, 0.03], [0.02, 0.04, 0.0])),
        (rest, look_at([0.08, -0.01, 0.03], [0.08, 0.04, 0.0])),
        (rest.moved(lifted), look_at([0.05, -0.01, 0.05], [0.05, 0.05, 0.0])),
    ]

    def planned(surface, camera):
        return plan_tiles(surface, np.zeros(2), (0.1, 0.1), 5e-4, camera, radius, 1e-4, policy)

    plans = [planned(s, c) for s, c in frames]
    fresh = planned(UVSurface(lifted, rest.triangles, rest.uv), frames[2][1])
    np.testing.assert_array_equal(plans[2].level, fresh.level)
    shot = shot_plan(plans)
    ranks = np.stack([detail_rank(p.level) for p in plans])
    np.testing.assert_array_equal(detail_rank(shot.level), ranks.min(axis=0))
    assert len({tuple(p.level.ravel()) for p in plans}) == 3  # the frames differ
    for plan in plans:  # each frame sees some tile no other frame sees as finely
        assert (detail_rank(plan.level) == ranks.min(axis=0)).any()
    np.testing.assert_array_equal(shot.footprint_m, np.min([p.footprint_m for p in plans], axis=0))
    with pytest.raises(InputError, match="tile one chart"):
        shot_plan([plans[0], replace(plans[1], level=plans[1].level[:-1])])


def test_the_shadow_coarsens_with_distance():
    """A close-up of a 1 m cloth: off screen, the shadow's level is at least the
    coarsest in view and a tile's size, and where it is coarser than that, its voxel is
    at most the sun's penumbra at the tile's distance from the nearest tile in view
    (no shadow it casts into view is sharper than its voxels); the far corner's
    voxels are 2 levels coarser than the tile-sized shadow."""
    surface = plane(1.0)
    camera = look_at([0.05, 0.04, 0.03], [0.05, 0.05, 0.0])
    policy = LevelPolicy(tile_m=5e-3)
    args = (surface, np.zeros(2), (1.0, 1.0), 5e-4, camera, 1e-5, 1e-4)
    plan = plan_tiles(*args, policy)
    seen = plan_tiles(*args, replace(policy, offscreen="drop")).level != OFFSCREEN
    unseen = plan.level[~seen]
    tile_sized = math.floor(math.log2(policy.tile_m / 1e-4))
    assert unseen.min() >= max(tile_sized, plan.level[seen].max())
    centres = tile_centres(surface, plan)
    nearest = np.array([np.linalg.norm(centres[seen] - c, axis=1).min() for c in centres[~seen]])
    coarser = unseen > unseen.min()
    voxel = np.array([plan.voxel_size(j) for j in unseen[coarser]])
    assert coarser.any() and np.all(voxel <= SHADOW_BLUR * nearest[coarser])
    assert plan.level[-1, -1] >= tile_sized + 1


def test_every_volume_level_takes_the_look_of_the_finest_level_in_view():
    """``look_levels``: seen volume levels 1 and 2, shadow levels 4 and 5: all take
    level 1's look; with nothing seen as volume (fibers in view), none is fitted (the
    shadow takes the table's look)."""
    level = np.array([[1, 2, 4], [5, EVERY_FIBER, OFF_MESH]])
    seen = np.array([[True, True, False], [False, True, False]])
    plan = TilePlan(level, np.where(seen, 1e-4, np.inf), 0.01, 1e-4, LevelPolicy())
    assert plan.look_levels() == {1: 1, 2: 1, 4: 1, 5: 1}
    level[0, :2] = EVERY_FIBER
    assert plan.look_levels() == {}


def test_a_flat_patchs_warp_takes_look_0_and_its_weft_look_1():
    """``looks_by_set``: each bundle of the patch's fibers takes its set's look, as the
    patch laid the sets; a level's grid by set holds both looks' shares, about equal
    in a balanced plain weave (each within 0.4-0.6 of the extinction overall)."""
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    patch = MatchPatch(fabric, "wool", default_yarn("wool"))
    layout = patch._layout(3e-3)
    sets = thinned_set_bundles(
        fabric, patch.spec, patch.yarn, layout.warp_paths, layout.weft_paths, 1
    )
    looks = [int(b.look[0]) for b in looks_by_set(sum(sets, []))]
    assert looks == [0] * len(sets[0]) + [1] * len(sets[1])
    grid, _ = patch.level_grid(1, 2 * patch.finest_voxel_m(), by_set=True)
    weight = grid.sigma_mean.astype(np.float64)
    overall = weight @ grid.look_share / weight.sum()
    assert overall.shape == (2,) and np.all((overall > 0.4) & (overall < 0.6)), overall


def tile_centres(surface: UVSurface, plan) -> np.ndarray:
    """The centre of each tile of ``plan`` (laid from UV (0, 0)) on ``surface`` (nx, ny, 3)."""
    nx, ny = plan.level.shape
    i, j = np.meshgrid(np.arange(nx) + 0.5, np.arange(ny) + 0.5, indexing="ij")
    flat = np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], 1) * [plan.tile_m, plan.tile_m, 0]
    return surface.map_flat(flat, np.zeros(2))[0].reshape(nx, ny, 3)


def test_thinned_curves_bridge_fibers_and_volume():
    """The same grazing view with a 0.4 mm yarn spacing and strides up to 4: the
    detail falls with distance (every fiber, every 2nd, every 4th, then volume
    levels); a thinned tile keeps the least power-of-2 stride whose widened fiber is
    fiber_px pixels wide, at most the limit, while a yarn spacing spans yarn_px
    pixels; volume only where one of those fails."""
    surface = plane(0.1)
    camera = look_at([0.05, -0.005, 0.006], [0.05, 0.03, 0.0])
    radius, spacing = get_fiber("wool").radius_m, 4e-4
    policy = LevelPolicy(tile_m=2.5e-3, offscreen="drop")
    args = (surface, np.zeros(2), (0.1, 0.1), 5e-4, camera, radius, 1e-4, policy)
    plan = plan_tiles(*args, spacing, 4)
    seen = plan.level != OFFSCREEN
    levels, footprint = plan.level[seen], plan.footprint_m[seen]
    assert {EVERY_FIBER, curve_level(2), curve_level(4)} <= set(levels) and (levels >= 0).any()
    rank = np.where(levels >= 0, 100 + levels, EVERY_FIBER - levels)  # 0, 1, 2: strides 1, 2, 4
    assert np.all(np.diff(rank[np.argsort(footprint)]) >= 0)
    thinned = np.array([is_curves(j) and j != EVERY_FIBER for j in levels])
    stride = np.array([curve_stride(j) for j in levels[thinned]])
    fiber_px = 2 * radius / footprint[thinned]
    assert np.all(stride * fiber_px >= policy.fiber_px) and np.all(stride <= 4)
    assert np.all(stride / 2 * fiber_px < policy.fiber_px)
    assert np.all(spacing >= policy.yarn_px * footprint[thinned])
    volume = levels >= 0
    assert np.all(
        (spacing < policy.yarn_px * footprint[volume])
        | (4 * 2 * radius / footprint[volume] < policy.fiber_px)
    )
    assert plan.counts()["fibers 1/2"] == int((plan.level == curve_level(2)).sum())
    without = plan_tiles(*args)  # no spacing given: fibers, then volume
    assert not any(is_curves(j) and j != EVERY_FIBER for j in np.unique(without.level))


def test_thinned_curves_keep_their_segments_pixels():
    """A thinned level's pixels are about m times wider, so along the same yarn it
    keeps m times fewer points per fiber (24 samples per twist pitch: 12 at m = 2,
    and never fewer than 8), every m-th fiber, each m times wider before the match."""
    fabric = Fabric("twill_2_2", 30.0, 30.0, 30.0, 30.0)
    yarn = default_yarn("wool", hair_density_per_m=0.0, loop_density_per_m=0.0)
    path = np.array([[0.0, 0.0, 0.0], [0.012, 0.0, 0.0]])
    bundles = {
        m: fabric_set_bundles(fabric, "wool", thinned_yarn(yarn, m), [path], [], None, (m, 1))[0]
        for m in (1, 2, 4, 8)
    }
    per_pitch = {m: thinned_yarn(yarn, m).samples_per_pitch for m in bundles}
    assert yarn.samples_per_pitch == 24 and per_pitch == {1: 24, 2: 12, 4: 8, 8: 8}
    full = bundles[1][0]
    for m, (thinned,) in bundles.items():
        samples = thinned.points.shape[1] - 1
        assert samples == pytest.approx((full.points.shape[1] - 1) * per_pitch[m] / 24, abs=1)
        assert thinned.fiber_count == math.ceil(full.fiber_count / m)
        np.testing.assert_allclose(
            thinned.radius_m, full.radius_m[0] * full.fiber_count / thinned.fiber_count, rtol=1e-6
        )


@pytest.mark.parametrize("stride", [2, 4])
def test_thinned_curves_pass_the_fibers_light(monkeypatch, stride):
    """The scarf's wool twill: every m-th fiber widened m times passes less light than
    all of them (wider fibers overlap less); with the matched radius factor (in
    (1/m, 1)) it passes the fibers' light in three directions the match did not use
    (normal, 60 and 75 deg) within 3 binomial standard errors of 2048 rays plus 0.01
    (the thinned set is a sample of the same fibers: its own noise), and unmatched
    it does not: at normal incidence it passes less than the fibers by more than the
    matched set misses them, plus 3 standard errors."""
    monkeypatch.setattr(MatchPatch, "spacings", 8)
    fabric = Fabric("twill_2_2", 30.0, 30.0, 30.0, 30.0)
    patch = MatchPatch(fabric, "wool", default_yarn("wool"))
    match = patch.width_match(stride)
    assert 1.0 / stride < match.factor < 1.0 and match.before < match.fibers - 5 * match.stderr
    assert abs(match.after - match.fibers) <= 0.25 * match.stderr + 1e-3
    side = patch.fiber_side()
    thinned = patch.fibers_over(side, stride)
    real = fiber_segments(patch.fibers())
    for k, (theta, phi) in enumerate(((0.0, 0.0), (60.0, 0.0), (75.0, 90.0))):
        t, p = math.radians(theta), math.radians(phi)
        w = np.array([[math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), -math.cos(t)]])
        origins, reach = patch.rays(side, 0.0, w, 2048, seed=7)
        fibers, stderr = fibers_transmittance(real, origins, w, reach)
        matched, unmatched = (
            fibers_transmittance(fiber_segments(scaled_radii(thinned, f)), origins, w, reach)[0]
            for f in (match.factor, 1.0)
        )
        assert abs(matched - fibers) <= 3 * stderr + 0.01, (theta, matched, fibers)
        if k == 0:
            miss = abs(matched - fibers) + 3 * stderr
            assert fibers - unmatched > miss, (theta, unmatched, matched, fibers)


def test_yarn_runs_partition_the_yarn():
    """Runs cut where the level changes share their end points and together are the
    path: no piece of yarn is in two representations or in none."""
    path = np.stack([np.linspace(0, 1, 50), np.zeros(50), np.zeros(50)], 1)
    levels = np.array([EVERY_FIBER] * 10 + [0] * 5 + [1] * 1 + [0] * 20 + [EVERY_FIBER] * 14)
    runs = split_by_level(path, levels)
    assert [level for level, _ in runs] == [EVERY_FIBER, 0, 1, 0, EVERY_FIBER]
    for (_, a), (_, b) in zip(runs, runs[1:], strict=False):
        np.testing.assert_array_equal(a[-1], b[0])
    joined = np.concatenate([runs[0][1]] + [r[1:] for _, r in runs[1:]])
    np.testing.assert_array_equal(joined, path)


@pytest.mark.parametrize("runs", ["as made", "kept", "kept of coarse paths"])
@pytest.mark.parametrize("voxel_m", [2e-4, 4e-4, 8e-4])
def test_proxies_keep_the_real_fibers_extinction(voxel_m, runs):
    """Projected width per yarn length, sum 2 r L, of the proxies of a level equals
    the real fibers' (the mean extinction a voxel holds), within 5 standard errors of
    the proxies' mean helix length (estimated from the real fibers' own spread) - also
    along runs a garment keeps a few points per voxel of (``volume_run``: ends exact,
    crimp averaged away, its length restored by ``length_factor``), and of centrelines
    made with only the samples per crossing such a volume needs (``path_samples``)."""
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    spec, yarn = (
        get_fiber("wool"),
        default_yarn("wool", hair_density_per_m=0.0, loop_density_per_m=0.0),
    )
    layout = surface_layout(plane(0.02, 4), fabric, spec)
    warp_runs, weft_runs = layout.warp_paths[:6], layout.weft_paths[:6]
    geometry = fabric.geometry(spec)
    sections = (geometry.warp_section, geometry.weft_section)
    real = sum(fabric_set_bundles(fabric, spec, yarn, warp_runs, weft_runs), [])
    factors = (1.0, 1.0)
    if runs != "as made":
        if runs == "kept of coarse paths":
            crossing = (fabric.weft_spacing_m, fabric.warp_spacing_m)
            warp_runs, weft_runs = (
                [
                    path
                    for _, path in set_paths(
                        fabric,
                        spec,
                        layout.warps,
                        layout.wefts,
                        k,
                        16,
                        lambda i, k=k: path_samples(voxel_m, crossing[k], 16) * (i < 6),
                    )
                ]
                for k in (0, 1)
            )
            assert len(warp_runs[0]) < len(layout.warp_paths[0]) or voxel_m < 4e-4
        ratios = [set_length_ratio(fabric, spec, k) for k in (0, 1)]
        kept = [
            [volume_run(run, voxel_m, ratio) for run in set_runs]
            for set_runs, ratio in zip((warp_runs, weft_runs), ratios, strict=True)
        ]
        for set_runs, pairs in zip((warp_runs, weft_runs), kept, strict=True):
            for run, (short, _, _) in zip(set_runs, pairs, strict=True):
                np.testing.assert_array_equal(short[[0, -1]], run[[0, -1]])
                step = np.median(np.linalg.norm(np.diff(run, axis=0), axis=1))
                window = max(1, int(0.25 * voxel_m / step))
                assert len(short) <= math.ceil((len(run) - 2) / window) + 2
        warp_runs, weft_runs = ([short for short, _, _ in pairs] for pairs in kept)
        factors = tuple(length_factor([(a, b) for _, a, b in pairs]) for pairs in kept)
    proxies = level_bundles(
        fabric, spec, yarn, sections, 1, voxel_m, warp_runs, weft_runs, None, length_factors=factors
    )

    def widths(bundles):
        out = []
        for b in bundles:
            length = np.linalg.norm(np.diff(b.points.astype(np.float64), axis=1), axis=2).sum(1)
            out.append(2.0 * b.radius_m.astype(np.float64) * length)
        return np.concatenate(out)

    real_w, proxy_w = widths(real), widths(proxies)
    assert len(proxy_w) < len(real_w)
    stderr = real_w.std() / real_w.mean() / math.sqrt(len(proxy_w) / len(real_w) * len(real_w))
    ratio = proxy_w.sum() / real_w.sum()
    assert abs(ratio - 1.0) <= 5.0 * stderr + 0.005, (ratio, stderr)


def projected_widths(bundles) -> np.ndarray:
    """Per fiber, sum 2 r L (m^2)."""
    out = []
    for b in bundles:
        length = np.linalg.norm(np.diff(b.points.astype(np.float64), axis=1), axis=2).sum(1)
        out.append(2.0 * b.radius_m.astype(np.float64) * length)
    return np.concatenate(out)


def test_yarn_proxies_keep_the_real_yarns_extinction():
    """A level of voxels many yarn widths wide is built of yarn proxies (one per ply
    along each kept run), finer levels and designed cloths of fiber proxies; the yarn
    proxies along runs a garment keeps (``volume_run`` at 2 points per voxel, every
    q-th yarn) carry the projected width, sum 2 r L, of every real fiber and hair
    flyaway of those 12 q yarns, within 5 standard errors: the hairs' Poisson counts
    in the yarns and in the proxies' 5 cm calibration, and the fibers' helix length
    spread."""
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    spec, yarn = get_fiber("wool"), default_yarn("wool")
    geometry = fabric.geometry(spec)
    sections = (geometry.warp_section, geometry.weft_section)
    width = max(section.width_m for section in sections)
    assert not yarn_proxies_at(fabric, spec, yarn, sections, 2.0 * width, False)
    h = 16.0 * width
    assert yarn_proxies_at(fabric, spec, yarn, sections, h, False)
    assert not yarn_proxies_at(fabric, spec, yarn, sections, h, True)
    layout = surface_layout(plane(0.04, 4), fabric, spec)
    spacings = (fabric.warp_spacing_m, fabric.weft_spacing_m)
    q = [yarn_stride(h, spacing) for spacing in spacings]
    assert min(q) >= 2
    every = [paths[: 12 * q[k]] for k, paths in enumerate((layout.warp_paths, layout.weft_paths))]
    ratios = [set_length_ratio(fabric, spec, k) for k in (0, 1)]
    kept = [[volume_run(run, h, ratios[k], 2) for run in every[k][:: q[k]]] for k in (0, 1)]
    factors = tuple(length_factor([(a, b) for _, a, b in pairs]) for pairs in kept)
    radii = yarn_proxy_radii(fabric, spec, yarn, h, factors)
    proxies = yarn_proxy_bundles(
        [[run for run, _, _ in pairs] for pairs in kept], radii, yarn.plies
    )
    assert all(b.fiber_count == yarn.plies for b in proxies)
    real = sum(fabric_set_bundles(fabric, spec, yarn, *every), [])
    real_w, proxy_w = projected_widths(real), projected_widths(proxies)
    hairs = np.concatenate([b.flyaway == 2 for b in real])
    share = real_w[hairs].sum() / real_w.sum()
    in_calibration = yarn.hair_density_per_m * sampling.YARN_CALIBRATION_M * yarn.plies
    fibers = real_w[~hairs]
    variance = share**2 * (1.0 / hairs.sum() + 1.0 / in_calibration) + (
        fibers.std() / fibers.mean()
    ) ** 2 / len(fibers)
    ratio = proxy_w.sum() / real_w.sum()
    assert abs(ratio - 1.0) <= 5.0 * math.sqrt(variance), (ratio, variance, share)


def test_first_order_map_follows_a_curved_surface():
    """Yarn fibers on a half cylinder of radius 5 mm (128 facets) mapped by map_yarn
    agree with the exact point-by-point map (interpolated normals) within offset x the
    facet angle + offset^2 / R (offset: the fiber's distance from its sample's
    centroid)."""
    r, n = 5e-3, 128
    pos, tri, uv = grid_mesh(
        n,
        8,
        lambda s, t: (r * np.cos(math.pi * s), 0.01 * t, r * np.sin(math.pi * s)),
        lambda s, t: (s, t),
    )
    surface = UVSurface(pos, tri, uv)
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    layout = surface_layout(surface, fabric, "wool")
    bundles = fabric_set_bundles(fabric, "wool", default_yarn("wool"), layout.warp_paths[2:3], [])[
        0
    ]
    main = bundles[0]
    fast, valid = surface.map_yarn(main.points, layout.origin)
    exact, exact_valid = surface.map_flat(main.points.reshape(-1, 3).astype(float), layout.origin)
    keep = valid[None, :] & exact_valid.reshape(main.points.shape[:2])
    offset = np.linalg.norm(main.points - main.points.mean(axis=0)[None], axis=2)
    error = np.linalg.norm(fast - exact.reshape(fast.shape), axis=2)
    assert keep.mean() > 0.95
    assert np.all(error[keep] <= offset[keep] * math.pi / n + offset[keep] ** 2 / r)


def test_garment_pieces_stay_in_their_tiles(monkeypatch):
    """A 3 x 3 cm wool plane seen close at a grazing angle: every fiber's and each
    thinned level's curves only over their level's tiles, volume segments only over
    their level's tiles (within two yarn widths or a hair's length of the tile, where
    a yarn's run ends), fewer segments per tile at coarser levels, and the summary
    counts what was built. (Matched on a 4-spacing patch: the matches' own accuracy
    is other tests'.)"""
    monkeypatch.setattr(MatchPatch, "spacings", 4)
    surface = plane(0.03, 12)
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    camera = look_at([0.015, -0.002, 0.004], [0.015, 0.01, 0.0])
    parts = garment_on_surface(
        surface, fabric, "wool", default_yarn("wool"), camera, LevelPolicy(tile_m=2.5e-3)
    )
    plan = parts.plan
    assert parts.warp and parts.weft and parts.volumes
    yarn = default_yarn("wool")
    slack = max(2 * fabric.geometry("wool").warp_section.width_m, yarn.hair_length_m)
    origin = surface_layout(surface, fabric, "wool").origin * 0.03  # flat (0, 0) in m

    def near(points):
        return levels_near(plan, points, origin, slack)

    bundles = parts.warp + parts.weft
    levels = curve_levels_of(parts, get_fiber("wool").radius_m)
    assert EVERY_FIBER in levels and len(set(levels)) >= 2  # every fiber and a thinned level
    for bundle, level in zip(bundles, levels, strict=True):
        assert np.all((near(bundle.points.reshape(-1, 3)) == level).any(axis=1)), level
    fiber_points = np.concatenate([b.points.reshape(-1, 3) for b in bundles])
    per_tile = []
    for level, part in parts.volumes.items():
        near = near(part.segments.start)
        assert np.all((near == level).any(axis=1)), level
        per_tile.append(part.segments.count / max(1, int((plan.level == level).sum())))
        assert part.voxel_m == pytest.approx(plan.voxel_size(level)) and part.subvoxels >= 1
    assert np.all(np.diff(per_tile) < 0)
    assert parts.summary["fiber_points"] == len(fiber_points)
    assert sum(parts.summary["tiles"].values()) == plan.level.size


def test_bad_policies_are_refused_by_name():
    for field, value in (
        ("tile_m", 0.0),
        ("fiber_px", -1.0),
        ("yarn_px", 0.0),
        ("voxel_px", 0.0),
        ("max_level", 99),
        ("min_fibers_per_ply", 0),
        ("run_voxels", 0),
    ):
        with pytest.raises(InputError, match=field):
            LevelPolicy(**{field: value})
    with pytest.raises(InputError, match="offscreen"):
        LevelPolicy(offscreen="hide")
    with pytest.raises(InputError, match="fit_look"):
        LevelPolicy(fit_look="no")
    with pytest.raises(InputError, match="refined_designs"):
        LevelPolicy(refined_designs=1)


def test_yarns_on_the_charts_edge_keep_every_fiber():
    """Warps start and end on the UV chart's edge (u = 0 and 1, where float32 fiber
    centroids round to just outside): every yarn keeps all plies x fibers_per_ply
    fibers (a regression: they were dropped as off the mesh)."""
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    yarn = default_yarn("wool")
    warp, weft, _ = fabric_on_surface(plane(0.01, 4), fabric, "wool", yarn)
    expected = [fabric_yarn(fabric, "wool", yarn, t) for t in (fabric.warp_tex, fabric.weft_tex)]
    for bundles, spec in zip((warp, weft), expected, strict=True):
        main = [b for b in bundles if not np.all(b.flyaway == 2)]
        assert main and all(b.fiber_count == spec.plies * spec.fibers_per_ply for b in main)


def test_far_levels_keep_the_fabrics_extinction_with_fewer_yarns(monkeypatch):
    """A 4 cm wool plane seen from 1.2 m: one coarse volume level keeps every q-th
    yarn (q >= 2), its proxies sampled at 4 points per stretched pitch; the projected
    width of its segments, sum 2 r L, equals that of the same level built from every
    yarn at the yarn's own sampling within (q - 1) / N (the last kept yarn of N stands
    for up to q) + 2 % (the sampling's calibration), with a fifth of the segments."""
    surface = plane(0.04, 8)
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    yarn = default_yarn("wool")
    camera = look_at([0.02, 0.02 - 1e-3, 1.2], [0.02, 0.02, 0.0])
    policy = LevelPolicy(tile_m=0.01)

    def level_width():
        parts = garment_on_surface(surface, fabric, "wool", yarn, camera, policy)
        ((_, part),) = parts.volumes.items()
        segments, h = part.segments, part.voxel_m
        steps = np.linalg.norm(segments.end - segments.start, axis=1)
        return float(np.sum(2 * segments.radius * steps)), segments.count, h, parts.summary

    got, count, h, summary = level_width()
    q = yarn_stride(h, fabric.warp_spacing_m)
    assert q >= 2
    monkeypatch.setattr(sampling, "yarn_stride", lambda voxel, spacing: 1)
    monkeypatch.setattr(sampling, "volume_sampling", lambda *args: (yarn, 1.0))
    full, full_count, _, _ = level_width()
    tolerance = (q - 1) / min(summary["warps"], summary["wefts"]) + 0.02
    assert got == pytest.approx(full, rel=tolerance)
    assert count < 0.2 * full_count


def test_a_garment_too_big_for_its_centrelines_is_refused_before_any_is_made():
    """A 3 m plane at 90 x 40 /cm (27 000 x 12 000 yarns) would need ~1e10 centreline
    points: refused by name at once, with level of detail or without."""
    fabric = Fabric("twill_2_2", 90.0, 40.0, 5.5, 5.5, packing=0.7, flattening=2.6)
    camera = look_at([1.5, -1.0, 1.0], [1.5, 1.5, 0.0])
    with pytest.raises(InputError, match="MAX_PATH_POINTS"):
        garment_on_surface(plane(3.0, 4), fabric, "silk", default_yarn("silk"), camera)


@pytest.mark.parametrize(
    "eye, at_most",
    [
        ([0.015, -1.0, 0.6], 0.5),  # whole, from afar: volume level 6 keeps every 6th yarn
        ([0.015, -0.002, 0.004], 1.0),  # close, grazing: every line crosses fiber tiles
    ],
)
def test_a_garment_makes_only_the_yarns_its_levels_keep(monkeypatch, eye, at_most):
    """A garment makes the centreline of no yarn that the levels of the tiles along
    its line drop (fiber curves keep every yarn, a volume level every yarn_stride-th),
    and builds exactly what it builds when every centreline is made and cut."""
    from fibercloth_addon.core.textile import surface as surface_module

    monkeypatch.setattr(MatchPatch, "spacings", 4)
    surface = plane(0.03, 6)
    fabric = Fabric("plain", 22.0, 20.0, 41.7, 41.7)
    camera = look_at(eye, [0.015, 0.01, 0.0])
    made = []  # the yarns made for a caller that filters them (the garment)
    original = surface_module.set_paths

    def counted(*args, every=False):
        *args, samples_of = args
        unfiltered = (lambda i: samples_of(i) or 16) if every else samples_of
        for index, path in original(*args, unfiltered):
            made.extend([index] if samples_of is not None else [])
            yield index, path

    def every_yarn(*args):  # the garment's filter ignored: every yarn made, 16 per crossing
        return counted(*args, every=True)  # where it would make none

    monkeypatch.setattr(surface_module, "set_paths", counted)
    policy = LevelPolicy(tile_m=2.5e-3)
    parts = garment_on_surface(surface, fabric, "wool", default_yarn("wool"), camera, policy)
    kept = len(made)
    assert parts.volumes
    monkeypatch.setattr(surface_module, "set_paths", every_yarn)
    made.clear()
    everything = garment_on_surface(surface, fabric, "wool", default_yarn("wool"), camera, policy)
    layout = surface_layout(surface, fabric, "wool")
    assert len(made) == layout.warps + layout.wefts and kept <= at_most * len(made)
    assert parts.summary == everything.summary
    for mine, theirs in ((parts.warp, everything.warp), (parts.weft, everything.weft)):
        assert len(mine) == len(theirs)
        assert all(np.array_equal(a.points, b.points) for a, b in zip(mine, theirs, strict=True))
    for level, volume in parts.volumes.items():
        other = everything.volumes[level].segments
        assert np.array_equal(volume.segments.start, other.start)
        assert np.array_equal(volume.segments.end, other.end)
