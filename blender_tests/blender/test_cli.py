"""The headless CLI and farm-ready files, each run in a fresh process like a TD would."""

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fibercloth_addon.core.presets.library import save_preset
from fibercloth_dev.render_helpers import load_pixels

from support.cli_runs import build_on_saved_mesh, read_back, run_cli
from support.looks import WOOL_PLAIN


def test_help_and_exit_codes(tmp_path):
    done = run_cli("--help", cwd=tmp_path)
    assert done.returncode == 0 and "bake" in done.stdout and "render" in done.stdout
    bad = run_cli("bake", "--fiber", "nylon", cwd=tmp_path)
    assert bad.returncode == 2 and "--fiber" in bad.stderr and "'nylon'" in bad.stderr
    dos = run_cli("bake", "--fiber", "silk", "--dos", "9", cwd=tmp_path)
    assert dos.returncode == 2 and "--dos" in dos.stderr
    preset = tmp_path / "broken.json"
    preset.write_text(
        json.dumps(
            {
                "schema": "fibercloth.preset",
                "version": 2,
                "name": "x",
                "fiber": {"type": "silk"},
                "dye": {"name": "disperse_orange_3", "depth_of_shade_percent": 12},
            }
        )
    )
    built = run_cli(
        "build", "--preset", str(preset), "--output", str(tmp_path / "x.blend"), cwd=tmp_path
    )
    assert built.returncode == 2 and "preset.dye.depth_of_shade_percent" in built.stderr
    missing = run_cli(
        "render", "--input", str(tmp_path / "none.blend"), "--output", "x.png", cwd=tmp_path
    )
    assert missing.returncode == 2


def test_farm_file_renders_the_same_without_the_addon(blender, tmp_path):
    """Build a volume swatch with the CLI (a preset file: test_look_fit's wool) and render
    it in the same process (add-on on, VDB fresh from the voxelizer; the table, fits
    and VDB from the suite's cache);
    move the shot folder; render it again in a fresh process from another working
    directory with plain bpy (no add-on registered, an empty cache, and every file the
    scene names - volumes, images, libraries - relative to the moved .blend and
    there). Same image within noise."""
    shot = tmp_path / "shot"
    look = save_preset(WOOL_PLAIN, tmp_path / "wool.json")  # its look fit shared
    built = run_cli(
        "--json",
        "build",
        "--preset",
        str(look),
        "--representation",
        "volume",
        "--output",
        str(shot / "scene.blend"),
        "--resolution",
        "48",
        "--samples",
        "8",
        "--render",
        str(shot / "reference.png"),
        cwd=tmp_path,
    )
    assert built.returncode == 0, built.stderr[-2000:]
    summary = json.loads(built.stdout.strip().splitlines()[-1])
    assert summary["representation"] == "volume"
    vdbs = list((shot / "fibercloth_volumes").glob("*.vdb"))
    assert len(vdbs) == 1
    moved = tmp_path / "farm" / "job"
    shutil.copytree(shot, moved)
    shutil.rmtree(shot)
    elsewhere = tmp_path / "worker"
    elsewhere.mkdir()
    script = (
        f"import bpy, os; bpy.ops.wm.open_mainfile(filepath={str(moved / 'scene.blend')!r});"
        "named = [d.filepath for c in (bpy.data.volumes, bpy.data.images, bpy.data.libraries)"
        " for d in c if d.filepath];"
        "assert named and all(f.startswith('//') for f in named), named;"
        "assert all(os.path.isfile(bpy.path.abspath(f)) for f in named), named;"
        f"bpy.context.scene.render.filepath = {str(elsewhere / 'farm.png')!r};"
        "bpy.ops.render.render(write_still=True)"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        cwd=elsewhere,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "FIBERCLOTH_CACHE": str(tmp_path / "empty")},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    import bpy

    reference = load_pixels(bpy, moved / "reference.png")[..., :3]
    farm = load_pixels(bpy, elsewhere / "farm.png")[..., :3]
    assert reference.std() > 0.01  # not a blank image
    difference = np.abs(reference - farm)
    assert difference.mean() < 0.01 and np.percentile(difference, 99) < 0.1, difference.mean()


def test_cli_weaves_onto_a_mesh_in_a_blend(tmp_path):
    """build --input garment.blend --mesh Patch --shading osl: the saved scene holds
    the warp and weft of the look's fabric over the 4 mm plane, with the layout
    recorded, and Cycles' OSL switch on (its Script nodes render black without it)."""
    plane = "bpy.ops.mesh.primitive_plane_add(size=0.004); bpy.context.active_object.name = 'Patch'"
    out = build_on_saved_mesh(
        tmp_path, plane, "Patch", "--preset", "cotton_mercerized_black", "--shading", "osl"
    )
    warps, fibers, osl = read_back(
        out,
        "o = bpy.data.objects['FiberCloth_warp'];"
        "print(json.loads(o['fibercloth_surface'])['warps'], len(o.data.curves),"
        " bpy.context.scene.cycles.shading_system)",
    ).split()
    assert int(warps) == int(0.004 * 5670) and int(fibers) > 100 and osl == "True"


def test_cli_builds_a_garment_at_the_cameras_detail(tmp_path):
    """build --mesh Scarf --representation auto on a saved scene with a camera: fiber
    curves in view and the shadow's volume level off screen, its VDB beside the
    output, its look the table's (no camera ray sees it: nothing fitted) and recorded."""
    scene = (
        "bpy.ops.mesh.primitive_plane_add(size=0.06); bpy.context.active_object.name = 'Scarf';"
        "cam = bpy.data.objects.new('Cam', bpy.data.cameras.new('Cam'));"
        "bpy.context.scene.collection.objects.link(cam); bpy.context.scene.camera = cam;"
        "cam.location = (0, -0.03, 0.01); cam.rotation_euler = (math.radians(72), 0, 0);"
        "cam.data.clip_start = 1e-4; bpy.context.scene.render.resolution_x = 160"
    )
    out = build_on_saved_mesh(
        tmp_path, scene, "Scarf", "--preset", "wool_plain_undyed", "--representation", "auto"
    )
    kinds, fitted = read_back(
        out,
        "import json; o = next(o for o in bpy.data.objects if o.type == 'VOLUME');"
        "print(sorted(o.type for o in bpy.data.objects if o.name.startswith('FiberCloth')),"
        " '|', json.loads(o['fibercloth_lod'])['volume_look'])",
    ).split("|")
    assert "'CURVES'" in kinds and "'VOLUME'" in kinds, kinds
    assert list((out.parent / "fibercloth_volumes").glob("FiberCloth-L*.vdb"))
    assert "'fitted': False" in fitted, fitted  # a shadow alone: the table's look
    assert_volume_files_checked_by_render(out)


def assert_volume_files_checked_by_render(out: Path) -> None:
    """The build's VDBs get the umask's mode (a farm's other users read them); a render
    whose volume files were moved away, or one of which lost its last 300 bytes,
    fails with exit 3 naming the file instead of rendering the shot without its cloth;
    put back whole, it renders."""
    folder = out.parent / "fibercloth_volumes"
    mask = os.umask(0)
    os.umask(mask)
    files = sorted(folder.iterdir())
    assert {stat.S_IMODE(f.stat().st_mode) for f in files} == {0o666 & ~mask}
    render = ["--json", "render", "--input", out, "--resolution", "8", "--samples", "1"]
    frame = out.parent / "frame.png"
    folder.rename(out.parent / "moved")
    missing = run_cli(*render, "--output", frame, cwd=out.parent)
    assert missing.returncode == 3 and "is missing" in missing.stderr, missing.stderr[-1500:]
    assert json.loads(missing.stdout)["exit"] == 3 and not frame.exists()
    (out.parent / "moved").rename(folder)
    vdb = next(f for f in files if f.suffix == ".vdb")
    whole = vdb.read_bytes()
    vdb.write_bytes(whole[:-300])
    damaged = run_cli(*render, "--output", frame, cwd=out.parent)
    assert damaged.returncode == 3 and f"{vdb.name} is damaged" in damaged.stderr
    vdb.write_bytes(whole)
    fine = run_cli(*render, "--output", frame, cwd=out.parent)
    assert fine.returncode == 0 and frame.is_file(), fine.stderr[-1500:]


def test_cli_renders_the_frames_of_a_shot_whose_mesh_moves(blender, tmp_path):
    """A saved shot: a 4 mm plane keyed to rise 2 mm and stretch 1.2x along x (U) from
    frame 1 to 2, a camera and a sun; build --mesh weaves onto it (the fibers bound to
    it); render --frames 1-2 --output frame_##.png writes frame_01.png and
    frame_02.png (Blender's '#' convention), a progress line per frame with the
    cloth's stretch, one JSON with both outputs and each frame's stretch (the weft
    spacing factor exactly 1 then 1.2, the warp's 1, the U-V angle 90 degrees); the
    frames differ (the fibers rose with the mesh) and a --frames without --input (or,
    to build, --mesh) or with a bad range is refused by name."""
    bpy = blender
    scene = (
        "bpy.ops.mesh.primitive_plane_add(size=0.004); p = bpy.context.active_object;"
        "p.name = 'Patch'; p.keyframe_insert('location', frame=1);"
        "p.keyframe_insert('scale', frame=1); p.scale.x = 1.2; p.keyframe_insert('scale', frame=2);"
        "p.location.z = 0.002; p.keyframe_insert('location', frame=2);"
        "cam = bpy.data.objects.new('Cam', bpy.data.cameras.new('Cam'));"
        "bpy.context.scene.collection.objects.link(cam); bpy.context.scene.camera = cam;"
        "cam.location = (0, 0, 0.012); cam.data.clip_start = 1e-4;"
        "sun = bpy.data.objects.new('Sun', bpy.data.lights.new('Sun', 'SUN'));"
        "bpy.context.scene.collection.objects.link(sun); bpy.context.scene.frame_set(1)"
    )
    out = build_on_saved_mesh(tmp_path, scene, "Patch", "--preset", "cotton_twill_blue")
    render = ["--json", "render", "--input", out, "--resolution", "24", "--samples", "2"]
    done = run_cli(*render, "--frames", "1-2", "--output", "frame_##.png", cwd=out.parent)
    assert done.returncode == 0, done.stderr[-1500:]
    written = [out.parent / "frame_01.png", out.parent / "frame_02.png"]
    assert json.loads(done.stdout)["outputs"] == [str(p) for p in written]
    assert done.stderr.count("rendered in") == 2
    assert "cloth on Patch stretched 1.20-1.20 x U, 1.00-1.00 x V" in done.stderr
    report = json.loads(done.stdout)
    for row, along_u in zip(report["frames"], (1.0, 1.2), strict=True):
        factors = row["stretch"]["Patch"]
        assert factors["along_u"] == pytest.approx([along_u] * 2, rel=1e-6)
        assert factors["along_v"] == pytest.approx([1.0, 1.0], rel=1e-6)
        assert factors["uv_angle_deg"] == pytest.approx([90.0, 90.0], abs=1e-4)
    assert report["stretch"]["Patch"]["along_u"] == pytest.approx([1.0, 1.2], rel=1e-6)
    first, second = (load_pixels(bpy, p)[..., :3] for p in written)
    assert np.abs(first - second).mean() > 0.01  # the cloth rose towards the camera
    refused = run_cli("render", "--frames", "1-2", "--output", "x.png", cwd=tmp_path)
    assert refused.returncode == 2 and "give --input too" in refused.stderr
    no_mesh = run_cli("build", "--frames", "1-2", "--output", "x.blend", cwd=tmp_path)
    assert no_mesh.returncode == 2 and "give --input and --mesh too" in no_mesh.stderr
    backwards = run_cli(*render, "--frames", "3-1", "--output", "x.png", cwd=out.parent)
    assert backwards.returncode == 2 and "--frames' last frame" in backwards.stderr
