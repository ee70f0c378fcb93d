"""Designed cloth in Blender: a colour sequence lays out exactly its looks - each
yarn's fibers, found by their position across the set, are in the Curves object of
the look its sequence puts there, with that look's material."""

import numpy as np
import pytest

from fibercloth_addon.blender import api
from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_addon.core.textile.design.sequence import parse_sequence


def curve_points(obj):
    """Each curve's points of a Curves object, as a list of (n, 3) arrays."""
    data = obj.data
    points = np.empty(len(data.points) * 3, np.float32)
    data.position_data.foreach_get("vector", points)
    sizes = np.array([c.points_length for c in data.curves])
    return np.split(points.reshape(-1, 3), np.cumsum(sizes)[:-1])


def test_a_check_lays_out_exactly_its_looks_yarn_by_yarn(blender):
    # the physical closure: no table to bake, the dye named in each material's name
    preset = resolve_preset("cotton_gingham_blue").replace(warps=12, wefts=10, closure="physical")
    preset = preset.replace(warp_sequence=parse_sequence("3 main, 2 blue, 1 main", "warp"))
    objects, _ = api.build(preset)
    by_name = {obj.name: obj for obj in objects}
    assert set(by_name) == {
        f"FiberSwatch_{part}_{look}" for part in ("warp", "weft") for look in ("main", "blue")
    }
    dyes = {look: preset.look_named(look).dye for look in ("main", "blue")}
    for part, axis, spacing, count, sequence in (
        ("warp", 1, preset.fabric.warp_spacing_m, 12, ["main"] * 3 + ["blue"] * 2 + ["main"]),
        ("weft", 0, preset.fabric.weft_spacing_m, 10, ["main"] * 8 + ["blue"] * 8),
    ):
        for look in ("main", "blue"):
            obj = by_name[f"FiberSwatch_{part}_{look}"]
            assert obj["fibercloth_look"] == look and len(obj.data.materials) == 1
            material = obj.data.materials[0]
            assert material.name.startswith(f"FC cotton {dyes[look] or 'undyed'} ")
            # a fiber's yarn: the nearest centreline to its mean position across the set
            yarns = {round(float(p[:, axis].mean()) / spacing) for p in curve_points(obj)}
            expected = {i for i in range(count) if sequence[i % len(sequence)] == look}
            assert yarns == expected, (part, look)


def test_a_checked_volume_holds_each_voxels_look(blender, tmp_path, capfd):
    """A gingham as a volume: one VDB with the per-voxel look grids (albedo and HG mean
    cosine), written over the fibers' voxels and the ring around them; a voxel of one
    look holds exactly that look's albedo (its table's, without the look fit), and the
    material reads them instead of a constant colour; it renders, not empty, with no
    closure dropped."""
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.build import volume_from_preset
    from fibercloth_addon.blender.materials import volume_scattering_for
    from fibercloth_addon.blender.volume import LOOK_GRIDS, grid_metadata
    from fibercloth_dev.render_helpers import render_linear

    preset = resolve_preset("cotton_gingham_blue").replace(warps=6, wefts=6)
    preset = preset.replace(
        warp_sequence=parse_sequence("3 main, 3 blue", "w"),
        weft_sequence=parse_sequence("3 main, 3 blue", "w"),
    )
    obj = volume_from_preset(preset, directory=str(tmp_path), fit_look=False)
    grids = grid_metadata(bpy_path(obj))
    assert set(LOOK_GRIDS) <= set(grids) and "reflectance" in grids["look_albedo_r"]["meaning"]
    settings = obj.data.materials[0]["fibercloth_volume"]
    assert settings["per_voxel_look"] and set(LOOK_GRIDS) <= set(settings["grids"])
    albedo = {}
    for name in ("main", "blue"):
        albedo[name], _ = volume_scattering_for(preset.with_look(preset.look_named(name)))
    api.setup_render([obj], resolution=24, samples=2)
    capfd.readouterr()
    pixels = render_linear()[..., :3]
    assert "closures exceeded" not in capfd.readouterr().err
    assert np.abs(pixels - pixels[0, 0]).max() > 0.05
    values = read_grid_values(bpy_path(obj), "look_albedo_b")
    for name in ("main", "blue"):  # the pure voxels hold the look's own albedo
        assert np.isclose(values, albedo[name][2], rtol=1e-5).sum() > 20


def read_grid_values(path, name):
    """A grid's active values, read with Blender's OpenVDB module (skipped without it)."""
    from fibercloth_addon.blender.osl import expose_bundled_modules

    expose_bundled_modules()
    openvdb = pytest.importorskip("openvdb", reason="this Blender build bundles no OpenVDB module")
    grid = openvdb.read(path, name)
    array = np.zeros(grid.evalActiveVoxelBoundingBox()[1], np.float32)
    grid.copyToArray(array)
    return array[array > 0]


def bpy_path(obj):
    import bpy

    return bpy.path.abspath(obj.data.filepath)


def test_a_checked_garment_far_away_keeps_its_checks_on_voxels_finer_than_its_level(
    blender, tmp_path, capfd
):
    """The gingham on a 1 cm plane seen straight down with pixels of 0.9 mm: its
    volume level's voxels span two pixels, its grid (``refine.refined_grid``) half
    that - what the build records, the VDB's voxel and the material's alike - with
    the look grids; it renders its cloth with no closure dropped."""
    import json

    from fibercloth_addon.blender.scene import light_scene, set_cycles
    from fibercloth_addon.blender.volume import LOOK_GRIDS, grid_metadata
    from fibercloth_addon.core.lod.plan import LevelPolicy
    from fibercloth_dev.render_helpers import render_linear

    from support.blender_scenes import add_camera

    bpy = blender
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_plane_add(size=0.01)
    plane = bpy.context.active_object
    add_camera(bpy, (0.0, 0.0, 0.029), (0.0, 0.0, 0.0), size=(32, 32))
    objects = api.weave_onto_mesh(
        resolve_preset("cotton_gingham_blue"),
        plane,
        representation="auto",
        policy=LevelPolicy(fit_look=False),
        directory=str(tmp_path),
    )
    (volume,) = [obj for obj in objects if obj.type == "VOLUME"]
    summary = json.loads(volume["fibercloth_lod"])
    (level,) = [int(j) for j in summary["volume_voxel_m"]]
    h = summary["finest_voxel_m"] * 2.0**level
    assert summary["volume_voxel_m"][str(level)] == pytest.approx(h / 2)
    grids = grid_metadata(bpy_path(volume))
    assert set(LOOK_GRIDS) <= set(grids)
    assert all(g["voxel_size_m"] == pytest.approx(h / 2) for g in grids.values())
    assert volume["fibercloth_voxel_size_m"] == pytest.approx(h / 2)
    assert volume.data.materials[0]["fibercloth_volume"]["voxel_size_m"] == pytest.approx(h / 2)
    set_cycles(bpy.context.scene, 32, 4)
    light_scene(bpy.context.scene)
    capfd.readouterr()
    pixels = render_linear()[..., :3]
    assert "closures exceeded" not in capfd.readouterr().err
    assert np.abs(pixels - pixels[0, 0]).max() > 0.05
