"""A whole garment at the camera's detail: the scene camera read as Blender projects
it, a cloth-simulated drape followed, fiber curves near and sparse VDB levels far,
VDB levels reused when nothing changed, no camera refused with the scene unchanged."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from fibercloth_addon.blender import api
from fibercloth_addon.blender.mesh import surface_from_mesh
from fibercloth_addon.blender.scene import camera_view
from fibercloth_addon.blender.volume import grid_metadata, read_placement
from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.lod.plan import LevelPolicy
from fibercloth_addon.core.presets.schema import default_preset
from fibercloth_addon.core.textile.fabric import Fabric
from fibercloth_addon.core.textile.surface import surface_layout, surface_paths
from fibercloth_addon.core.textile.swatch import fabric_yarn

from support.blender_scenes import add_camera, evaluated_tree, subdivided

FABRIC = Fabric("plain", 22.0, 20.0, 41.7, 41.7)


def look(representation: str = "auto"):
    return default_preset("wool", "garment").replace(
        fabric=FABRIC, quality="draft", representation=representation
    )


def test_camera_view_projects_as_blender_does(blender):
    """Points projected with the CameraView land where Blender's own
    world_to_camera_view puts them (normalised image coordinates), for a landscape
    frame with shift and for an orthographic camera."""
    bpy = blender
    from bpy_extras.object_utils import world_to_camera_view

    camera = add_camera(bpy, (0.1, -0.3, 0.2), (70.0, 0.0, 15.0))
    camera.data.shift_x = 0.1
    rng = np.random.default_rng(1)
    points = rng.uniform(-0.2, 0.2, (50, 3))
    for kind in ("PERSP", "ORTHO"):
        camera.data.type = kind
        camera.data.ortho_scale = 0.5
        view = camera_view(bpy.context.scene)
        p = view.to_camera(points)
        depth = -p[:, 2]
        xy = p[:, :2] if view.orthographic else p[:, :2] / depth[:, None]
        x0, x1, y0, y1 = view.frame
        ours = np.stack([(xy[:, 0] - x0) / (x1 - x0), (xy[:, 1] - y0) / (y1 - y0)], 1)
        import mathutils

        theirs = np.array(
            [
                tuple(world_to_camera_view(bpy.context.scene, camera, mathutils.Vector(q)))[:2]
                for q in points
            ]
        )
        np.testing.assert_allclose(ours, theirs, atol=1e-6)
        assert (view.width_px, view.height_px) == (160, 120)


def drape(bpy, frames: int = 24):
    """A 30 cm grid (24 x 24 quads, UV mapped) dropped by Blender's cloth simulation
    over a sphere of radius 8 cm, stepped to ``frames``."""
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.08)
    bpy.ops.object.modifier_add(type="COLLISION")
    bpy.ops.mesh.primitive_grid_add(
        x_subdivisions=24, y_subdivisions=24, size=0.3, location=(0, 0, 0.1)
    )
    cloth = bpy.context.active_object
    bpy.ops.object.modifier_add(type="CLOTH")
    for frame in range(1, frames + 1):
        bpy.context.scene.frame_set(frame)
    return cloth


def test_a_cloth_simulated_drape_is_followed(blender):
    """After 24 frames of Blender's cloth simulation the evaluated grid is draped (its
    height spans > 5 cm while the rest mesh stays flat); warp centrelines laid on it
    follow the drape (every point within one grid spacing of an evaluated vertex) and
    neighbouring warps are 1 / ends_per_cm apart along the draped surface within 2 %
    (median over the warps)."""
    bpy = blender
    cloth = drape(bpy)
    surface = surface_from_mesh(cloth)
    assert np.ptp(surface.positions[:, 2]) > 0.05
    assert all(abs(v.co.z) < 1e-12 for v in cloth.data.vertices)
    layout = surface_layout(surface, FABRIC, "wool")
    warps = surface_paths(surface, layout.warp_paths[100:140], layout.origin)
    assert len(warps) == 40
    spacing = []
    for a, b in zip(warps, warps[2:], strict=False):  # same crimp phase: 2 spacings apart
        n = min(len(a), len(b))
        spacing.append(0.5 * np.median(np.linalg.norm(a[:n] - b[:n], axis=1)))
    assert np.median(spacing) == pytest.approx(0.01 / FABRIC.ends_per_cm, rel=0.02)
    grid_step = 0.3 / 24
    vertices = surface.positions
    for path in warps:  # squared distances by one product (float64: ~1e-9 m off)
        squared = (path**2).sum(1)[:, None] + (vertices**2).sum(1)[None] - 2.0 * path @ vertices.T
        assert np.sqrt(np.maximum(squared.min(axis=1), 0.0)).max() <= grid_step


def test_garment_builds_fibers_near_and_sparse_volumes_far(blender, tmp_path, monkeypatch):
    """A 10 cm plane seen from 3 cm at a grazing angle with representation 'auto':
    fiber curves (every fiber, and thinned levels widened to pass the fibers' light)
    and one Volume object per level (in view, and the shadow level, which camera rays
    do not see); each VDB holds
    only the grids the shader reads, every occupied voxel centre lies within a voxel
    plus half the fabric's thickness and a hair's reach of the plane (the file holds
    occupied blocks only: its active voxels are its non-zero ones); a second build
    reuses every VDB ('hit') without generating a segment."""
    folder = str(tmp_path / "volumes")  # the first build misses (tables, fits: the suite's)
    bpy = blender
    bpy.ops.mesh.primitive_plane_add(size=0.1)
    plane = bpy.context.active_object
    add_camera(bpy, (0.0, -0.035, 0.012), (72.0, 0.0, 0.0), size=(320, 240))
    # the fitted look: test_look_fit, test_cli; volumes in view: where a yarn spans 2 px
    # (the default's pixel is past this plane's far edge: test_lod.py checks it)
    table_look = LevelPolicy(yarn_px=2.0, fit_look=False)
    objects = api.weave_onto_mesh(look(), plane, policy=table_look, directory=folder)
    kinds = [o.type for o in objects]
    assert kinds.count("CURVES") == 2 and kinds.count("VOLUME") >= 2
    summary = json.loads(objects[0]["fibercloth_lod"])
    assert summary["tiles"]["fibers"] >= 1 and summary["fiber_points"] > 0
    assert summary["curve_match"] and all(
        f"fibers {m}" in summary["tiles"] for m in summary["curve_match"]
    )
    for match in summary["curve_match"].values():
        assert abs(match["after"] - match["fibers"]) <= 0.25 * match["stderr"] + 1e-3
    yarn = fabric_yarn(FABRIC, "wool", look().yarn, FABRIC.warp_tex)
    hair = yarn.hair_reach * yarn.ply_radius_m(get_fiber("wool").radius_m)  # hairs stand out
    half = 0.5 * FABRIC.geometry("wool").thickness_m + hair
    from fibercloth_addon.core.volume.vdb_format import read_vdb_grid

    for obj in objects[2:]:
        path = bpy.path.abspath(obj.data.filepath)
        assert set(grid_metadata(path)) == {"sigma_mean", "sigma_var"} | {
            f"orient_{c}" for c in ("xx", "yy", "zz", "xy", "xz", "yz")
        }
        grid = read_vdb_grid(path, "sigma_mean")
        h = obj["fibercloth_voxel_size_m"]
        assert len(grid.ijk) and np.all(grid.values > 0)  # only occupied voxels are active
        centres = grid.ijk * h + np.array(obj.location)
        assert np.all(np.abs(centres[:, 2]) <= half + h * 1.8)
        assert obj["fibercloth_cache"] == "miss"
    assert summary["volume_look"]["fitted"] is False
    by_level = sorted(objects[2:], key=lambda o: o["fibercloth_voxel_size_m"])
    assert all(o.visible_camera for o in by_level[:-1])  # in view
    assert not by_level[-1].visible_camera  # the shadow, only off screen
    again = api.weave_onto_mesh(look(), plane, policy=table_look, directory=folder)
    assert [o["fibercloth_cache"] for o in again if o.type == "VOLUME"] == ["hit"] * (
        kinds.count("VOLUME")
    )
    assert json.loads(again[0]["fibercloth_lod"])["volume_segments"] == {}
    assert_each_level_shows_its_own_look(plane, LevelPolicy(yarn_px=2.0), folder, monkeypatch)


def assert_each_level_shows_its_own_look(plane, policy, folder: str, monkeypatch) -> None:
    """With the fitted look, each volume level shades with the look fitted at the level
    the plan gives it (``look_levels``, recorded in the summary: the finest in view,
    the shadow's too): the fits stubbed (a look per level, recorded), the VDBs read
    back, not rebuilt."""
    from fibercloth_addon.blender import look_fit
    from fibercloth_addon.core.volume.volume_look import VolumeLook

    asked = []

    def fitted(preset, cloth, cache_dir=None, progress=None, level=0, patch=None, refined=None):
        assert refined is None  # one look: no level is refined
        asked.append(level)
        rgb = (0.05 * level, 0.5, 0.9)
        return VolumeLook(rgb, 0.1 * level, rgb, 0.0, (rgb,), (rgb,), (0.0,), (0.0,), 1)

    monkeypatch.setattr(look_fit, "fitted_volume_look", fitted)
    objects = api.weave_onto_mesh(look(), plane, policy=policy, directory=folder)
    level_of = {o: re.search(r"_L(\d+)", o.name) for o in objects if o.type == "VOLUME"}
    volumes = {int(found[1]): o for o, found in level_of.items()}
    assert all(o["fibercloth_cache"] == "hit" for o in volumes.values())
    records = {j: json.loads(o["fibercloth_volume_look"]) for j, o in volumes.items()}
    fitted_at = json.loads(objects[0]["fibercloth_lod"])["look_levels"]
    shadow = max(volumes)  # off screen, the coarsest: no fit of its own
    assert sorted(asked) == sorted(set(fitted_at.values())) and shadow not in asked
    for j, record in records.items():
        at = fitted_at[str(j)]
        assert record["level"] == at and record["albedo"] == [0.05 * at, 0.5, 0.9]


def test_a_shots_volumes_follow_the_mesh_frame_by_frame(blender, tmp_path):
    """A 6 cm plane whose shape key lifts and bends it (z = 1 cm + 100 x^2, keyed 0 at
    frame 1 and 1 at frame 3), woven as volumes for frames 1-3: each level's Volume
    object reads a sequence of 3 VDBs; at each frame Blender loads that frame's file,
    placed by its own origin, and its occupied voxels lie within half the fabric's
    thickness and a hair's reach (+1.8 voxels) of the mesh evaluated there (so, at
    frame 3, about a centimetre above where frame 1's lie); a second build reuses
    every frame's file (and a shot of curves, which need none, is refused by name); a
    frame's file removed, the farm check names it."""
    from fibercloth_addon.blender.volume import sequence_files, volume_file_problems
    from fibercloth_addon.core.volume.vdb_format import read_vdb_grid

    folder = str(tmp_path / "volumes")  # the first build misses (tables, fits: the suite's)
    bpy = blender
    bpy.ops.mesh.primitive_plane_add(size=0.06)
    plane = subdivided(bpy, bpy.context.active_object, 7)
    plane.shape_key_add(name="Basis")
    key = plane.shape_key_add(name="lifted")
    for point in key.data:
        point.co.z = 0.01 + 100.0 * point.co.x**2
    for frame, value in ((1, 0.0), (3, 1.0)):
        key.value = value
        key.keyframe_insert("value", frame=frame)
    scene = bpy.context.scene
    scene.frame_set(1)
    add_camera(bpy, (0.0, -0.25, 0.15), (60.0, 0.0, 0.0), size=(160, 120))
    table_look = LevelPolicy(fit_look=False)
    objects = api.weave_onto_mesh(
        look("volume"), plane, policy=table_look, frames=range(1, 4), directory=folder
    )
    volumes = [o for o in objects if o.type == "VOLUME"]
    assert volumes and len(volumes) == len(objects)
    assert json.loads(objects[0]["fibercloth_lod"])["shot"]["frames"] == [1, 3]
    yarn = fabric_yarn(FABRIC, "wool", look().yarn, FABRIC.warp_tex)
    hair = yarn.hair_reach * yarn.ply_radius_m(get_fiber("wool").radius_m)
    half = 0.5 * FABRIC.geometry("wool").thickness_m + hair
    heights = {}
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        tree, _ = evaluated_tree(bpy, plane)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for obj in volumes:
            files = sequence_files(obj.data)
            assert obj.data.is_sequence and len(files) == 3 and obj["fibercloth_cache"] == "miss"
            evaluated = obj.evaluated_get(depsgraph)
            assert evaluated.data.grids.frame_filepath == str(files[frame - 1])
            origin, h = read_placement(files[frame - 1])
            np.testing.assert_allclose(evaluated.matrix_world.translation, origin + 0.5 * h)
            grid = read_vdb_grid(files[frame - 1], "sigma_mean")
            centres = grid.ijk * h + np.array(evaluated.matrix_world.translation)
            distance = np.array([tree.find_nearest(c)[3] for c in centres[::3]])
            assert distance.max() <= half + 1.8 * h, (frame, obj.name, distance.max())
            heights.setdefault(obj.name, []).append(float(np.median(centres[:, 2])))
    for rising in heights.values():
        assert rising[2] - rising[0] > 0.009
    scene.frame_set(1)  # woven where it was: the same layout, the same files
    again = api.weave_onto_mesh(
        look("volume"), plane, policy=table_look, frames=range(1, 4), directory=folder
    )
    assert {o["fibercloth_cache"] for o in again} == {"hit"}
    with pytest.raises(InputError, match="representation curves builds none"):
        api.weave_onto_mesh(look("curves"), plane, frames=range(1, 4))
    for obj in again:
        bpy.data.objects.remove(obj)
    assert_a_farm_renders_frame_2(bpy, tmp_path, volumes[0].name)
    assert volume_file_problems(scene) == []
    lost = sequence_files(volumes[0].data)[1]
    lost.unlink()
    problems = volume_file_problems(scene)
    assert len(problems) == 1 and str(lost) in problems[0] and "missing" in problems[0]


def assert_a_farm_renders_frame_2(bpy, tmp_path, name: str) -> None:
    """The scene saved and opened by plain bpy in a fresh process (no add-on): at frame
    2 the volume ``name`` reads its sequence's second file, placed by that file's
    origin, and the frame renders."""
    saved = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    script = (
        f"import bpy; bpy.ops.wm.open_mainfile(filepath={str(saved)!r});"
        "scene = bpy.context.scene; scene.frame_set(2);"
        f"obj = bpy.data.objects[{name!r}].evaluated_get(bpy.context.evaluated_depsgraph_get());"
        "print(obj.data.grids.frame_filepath, *obj.matrix_world.translation);"
        "scene.render.resolution_x = scene.render.resolution_y = 8;"
        "scene.cycles.samples = 1; scene.render.image_settings.file_format = 'PNG';"
        f"scene.render.filepath = {str(tmp_path / 'farm.png')!r};"
        "bpy.ops.render.render(write_still=True)"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    line = next(x for x in done.stdout.splitlines() if "-0002.vdb " in x)
    filepath, *location = line.split()  # a temporary folder's path holds no space
    origin, h = read_placement(filepath)
    np.testing.assert_allclose([float(x) for x in location], origin + 0.5 * h, rtol=1e-6)
    assert (tmp_path / "farm.png").is_file()


def test_level_of_detail_without_a_camera_is_refused(blender):
    bpy = blender
    bpy.ops.mesh.primitive_plane_add(size=0.01)
    plane = bpy.context.active_object
    before = len(bpy.data.objects)
    with pytest.raises(Exception, match="needs a scene camera"):
        api.weave_onto_mesh(look(), plane)
    assert len(bpy.data.objects) == before


def test_a_non_absorbing_cloth_volume_returns_all_light_in_a_white_furnace(blender):
    """Undyed wool absorbs nothing (its fiber table keeps every hit's energy, part of
    it guided along the fiber), so its cloth volume under a uniform white sky must
    look white: conservation of energy. Levels 0 and 1 of a 12 mm patch, 48^2 at 16
    samples, the central half: within 0.03 of 1 (Cycles' VOLUME_BOUNCES = 16 truncate
    paths; measured 0.995). With guided light counted as absorbed it was 0.77."""
    bpy = blender
    from fibercloth_addon.blender.scene import set_background, set_cycles
    from fibercloth_dev.render_helpers import render_linear

    bpy.ops.mesh.primitive_plane_add(size=0.012)
    plane = bpy.context.active_object
    add_camera(bpy, (0.0, -0.009, 0.009), (45.0, 0.0, 0.0), lens=50.0, size=(48, 48))
    undyed = look("volume").replace(dye=None)
    policy = LevelPolicy(voxel_px=2.0, fit_look=False)  # the table's energy, not a fit's
    objects = api.weave_onto_mesh(undyed, plane, policy=policy)
    assert {o.type for o in objects} == {"VOLUME"}
    plane.hide_render = True
    set_background(bpy.context.scene, (1.0, 1.0, 1.0), 1.0)
    set_cycles(bpy.context.scene, 48, 16)
    image = render_linear()[12:-12, 12:-12, :3]
    assert abs(float(image.mean()) - 1.0) <= 0.03, float(image.mean())
