"""A designed cloth's volume far away (no bpy): its fibers' statistics at the voxels of
one look, placed on voxels twice as fine where every yarn's capsules lie, with those
yarns' looks (``LevelVolume.grid``, ``refine.refined_grid``): a check keeps its colour
to its edges and each coarse voxel its extinction."""

import numpy as np
import pytest

from fibercloth_addon.core.lod.garment import garment_on_surface
from fibercloth_addon.core.lod.patches import MatchPatch
from fibercloth_addon.core.lod.plan import LevelPolicy
from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_addon.core.textile.surface import surface_layout
from fibercloth_addon.core.volume.level_match import matched_grid
from fibercloth_addon.core.volume.voxelize import voxelize

from support.views import look_at, plane


def test_a_gingham_far_away_keeps_its_checks_and_thickness_on_finer_voxels(monkeypatch):
    """The gingham (8 blue, 8 white ends and picks) on a 4 cm plane seen straight down
    with pixels of 0.9 mm: one volume level of 1.8 mm voxels keeping every second yarn,
    its grid on 0.9 mm voxels where every yarn lies. Each coarse voxel's extinction and
    fiber volume are its children's; every fine voxel wholly inside a blue x blue check (a yarn
    from its edges) is pure blue, inside a white x white check pure white - exactly, as
    the layout lays them - where a tenth or more of their coarse voxels mix the two."""
    monkeypatch.setattr(MatchPatch, "spacings", 4)
    preset = resolve_preset("cotton_gingham_blue")
    fabric, yarn, designs = preset.fabric, preset.yarn, preset.designs()
    size = 0.04
    surface = plane(size, 8)
    camera = look_at([0.02, 0.02, 0.33], [0.02, 0.02, 0.0], up=(0.0, 1.0, 0.0))
    parts = garment_on_surface(
        surface, fabric, preset.fiber_type, yarn, camera, LevelPolicy(tile_m=0.01), designs=designs
    )
    ((level, part),) = parts.volumes.items()
    assert part.refined_voxel_m == pytest.approx(part.voxel_m / 2)
    assert parts.plan.design_level(level) == level - 1
    coarse = voxelize(part.segments, voxel_size_m=part.voxel_m, subvoxels=part.subvoxels)
    grid = matched_grid(coarse, part.match.offset)
    fine = part.grid()
    assert fine.voxel_size_m == pytest.approx(grid.voxel_size_m / 2)
    keys = np.ravel_multi_index(tuple(grid.ijk.T), grid.shape)
    parent = np.searchsorted(keys, np.ravel_multi_index(tuple((fine.ijk // 2).T), grid.shape))
    for field in ("sigma_mean", "volume_fraction"):
        summed = np.bincount(parent, getattr(fine, field).astype(float), len(keys)) / 8
        np.testing.assert_allclose(summed, getattr(grid, field), rtol=1e-4)

    origin = surface_layout(surface, fabric, preset.fiber_type).origin * size
    # Warps run along x, the i-th at y = i x its spacing from the origin; wefts along y.
    spacings = np.array([fabric.weft_spacing_m, fabric.warp_spacing_m])
    slots = [d.sequence.slots(np.arange(400)) for d in designs[::-1]]  # by x, then y

    def check_interiors(voxels, h):
        """Per voxel (ijk of voxel size h), the look of the check wholly holding it a
        yarn in from its edges (the warp's and the weft's yarns over it and a yarn
        beyond them of one look), or -1."""
        low = grid.origin_m[:2] + voxels[:, :2] * h - origin[:2]
        first = np.floor(low / spacings - 0.5).astype(int)  # the yarn beyond each edge
        last = np.floor((low + h) / spacings + 1.5).astype(int)
        looks = []
        for axis in (0, 1):
            seen = [slots[axis][np.clip(first[:, axis] + d, 0, 399)] for d in range(8)]
            inside = [first[:, axis] + d <= last[:, axis] for d in range(8)]
            lows = np.min([np.where(i, v, 9) for v, i in zip(seen, inside, strict=True)], axis=0)
            highs = np.max([np.where(i, v, -9) for v, i in zip(seen, inside, strict=True)], axis=0)
            looks.append(np.where(lows == highs, lows, -1))
        return np.where(looks[0] == looks[1], looks[0], -1)

    kinds = check_interiors(fine.ijk, fine.voxel_size_m)
    for k in (0, 1):
        inside = kinds == k
        assert inside.sum() > 20 and np.all(np.abs(fine.look_share[inside, k] - 1.0) < 1e-6)
        coarse_pure = np.abs(grid.look_share[parent[inside], k] - 1.0) < 1e-6
        assert coarse_pure.mean() < 0.95  # 0.82 and 0.90 when written


def test_a_fit_patchs_level_refines_as_a_garments_and_keeps_its_extinction(monkeypatch):
    """The look fit's patch refined as a designed garment's level (``FlatPatch.refined``):
    half the voxel, every coarse voxel's extinction kept by its children, and by set
    the warp's capsules of look 0 and the weft's of look 1, both present."""
    monkeypatch.setattr(MatchPatch, "spacings", 4)
    preset = resolve_preset("cotton_gingham_blue")
    patch = MatchPatch(preset.fabric, preset.fiber_type, preset.yarn)
    h = patch.finest_voxel_m() * 2.0**3
    grid, _ = patch.matched_level(3, h, by_set=True)
    fine = patch.refined(grid, h / 2, by_set=True)
    assert fine.voxel_size_m == pytest.approx(h / 2)
    keys = np.ravel_multi_index(tuple(grid.ijk.T), grid.shape)
    parent = np.searchsorted(keys, np.ravel_multi_index(tuple((fine.ijk // 2).T), grid.shape))
    summed = np.bincount(parent, fine.sigma_mean.astype(float), len(keys)) / 8
    np.testing.assert_allclose(summed, grid.sigma_mean, rtol=1e-4)
    assert fine.look_share.shape[1] == 2
    assert np.all(fine.look_share.max(axis=0) > 0.99)  # voxels of the warp's, of the weft's
