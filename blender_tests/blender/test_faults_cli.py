"""Fault corpus, command line and operators: every bad input exits 2 naming the
option, field, object or file in the CLI's words; an option that cannot apply is
refused, not dropped; failed work exits 3; no traceback; with --json stdout holds
exactly one JSON document, on failure ``{"error": ..., "exit": code}``; outputs are
complete or untouched, with no .blend1 litter."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"


def run(script: str, *args, cwd: Path, env=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPTS / script), *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )


def assert_clean_refusal(done, code: int, *needles: str, json_document: bool = False) -> None:
    """Exit ``code``, every needle in stderr, no traceback; on stdout nothing, or with
    ``json_document`` exactly one ``{"error": message with the needles, "exit": code}``."""
    assert done.returncode == code, (done.returncode, done.stderr[-1500:])
    for needle in needles:
        assert needle in done.stderr, (needle, done.stderr[-1500:])
    assert "Traceback" not in done.stderr, done.stderr[-1500:]
    if not json_document:
        assert done.stdout == "", done.stdout[-500:]
        return
    document = json.loads(done.stdout)
    assert set(document) == {"error", "exit"} and document["exit"] == code, document
    assert all(needle in document["error"] for needle in needles), document


@pytest.fixture(scope="module")
def layout(tmp_path_factory) -> Path:
    """A layout .blend with a curve, a mesh and an empty, saved by a fresh process."""
    path = tmp_path_factory.mktemp("layout") / "layout.blend"
    script = (
        "import bpy; bpy.ops.wm.read_factory_settings(use_empty=True);"
        "bpy.ops.curve.primitive_bezier_curve_add(); bpy.context.active_object.name = 'Path';"
        "bpy.context.active_object.scale = (0.002, 0.002, 0.002);"
        "bpy.ops.mesh.primitive_cube_add(); bpy.context.active_object.name = 'Box';"
        "bpy.ops.object.empty_add(); bpy.context.active_object.name = 'Marker';"
        "bpy.ops.mesh.primitive_plane_add(size=6.0); bpy.context.active_object.name = 'Sheet';"
        "bpy.ops.mesh.primitive_grid_add(size=0.02); g = bpy.context.active_object;"
        "g.name = 'Pinched'; uv = g.data.uv_layers.active.data; p = g.data.polygons[3];"
        "c = uv[p.loop_start].uv.copy();"
        "[setattr(uv[i], 'uv', c + 1e-5 * (uv[i].uv - c)) for i in p.loop_indices];"
        "bpy.ops.object.camera_add(location=(0, -3, 2));"
        "bpy.context.scene.camera = bpy.context.active_object;"
        f"bpy.ops.wm.save_as_mainfile(filepath={str(path)!r})"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-1500:]
    return path


def small(*extra) -> list:
    """A quick build: 2 x 2 plain silk, physical shading, 4 fibers per ply."""
    return [
        "--preset",
        "silk_thread_orange",
        "--closure",
        "physical",
        "--warps",
        "2",
        "--wefts",
        "2",
        "--fibers-per-ply",
        "4",
        "--resolution",
        "16",
        "--samples",
        "1",
        *extra,
    ]


# (case, arguments, exit code, needles); "{L}" is the layout .blend, "{T}" the test folder.
# fmt: off
CASES = [
    ("render resolution 100000", ["render", "--preset", "silk_thread_orange", "--resolution",
                                  "100000", "--output", "{T}/x.png"], 2, ["--resolution"]),
    ("render samples 0", ["render", "--input", "{L}", "--samples", "0", "--output", "{T}/x.png"],
     2, ["--samples"]),
    ("render resolution 0", ["render", "--input", "{L}", "--resolution", "0", "--output",
                             "{T}/x.png"], 2, ["--resolution"]),
    ("render samples -4", ["render", "--input", "{L}", "--samples", "-4", "--output", "{T}/x.png"],
     2, ["--samples"]),
    ("render to .jpg", ["render", "--input", "{L}", "--output", "{T}/x.jpg"], 2, ["x.jpg", ".png"]),
    ("noise threshold 5", ["render", "--input", "{L}", "--noise-threshold", "5", "--output",
                           "{T}/x.png"], 2, ["--noise-threshold", "5"]),
    ("build to .png", ["build", "--output", "{T}/x.png"], 2, [".blend"]),
    ("curves names a mesh", ["build", "--input", "{L}", "--curves", "Box", "--output",
                             "{T}/s.blend"], 2, ["'Box' is a mesh object, not a curve"]),
    ("curves names an empty", ["build", "--input", "{L}", "--curves", "Marker", "--output",
                               "{T}/s.blend"], 2, ["'Marker' is an empty object"]),
    ("mesh names an empty", ["build", "--input", "{L}", "--mesh", "Marker", "--output",
                             "{T}/s.blend"], 2, ["'Marker' is an empty object, not a mesh"]),
    ("mesh names nothing there", ["build", "--input", "{L}", "--mesh", "Nope", "--output",
                                  "{T}/s.blend"], 2, ["--mesh: no object 'Nope' in layout.blend"]),
    ("mesh without input", ["build", "--mesh", "Box", "--output", "{T}/s.blend"], 2, ["--input"]),
    ("mesh too big for its density", ["build", "--input", "{L}", "--mesh", "Box", "--output",
                                      "{T}/s.blend"], 2, ["points, over the limit"]),
    ("curves names nothing there", ["build", "--input", "{L}", "--curves", "Nope", "--output",
                                    "{T}/s.blend"], 2, ["no object 'Nope' in layout.blend"]),
    ("curves without input", ["build", "--curves", "Path", "--output", "{T}/s.blend"],
     2, ["--input"]),
    ("curves with no names", ["build", "--input", "{L}", "--curves", "--output", "{T}/s.blend"],
     2, ["--curves"]),
    ("input is not a .blend", ["render", "--input", "{T}/notes.blend", "--output", "{T}/x.png"],
     2, ["notes.blend", "not a readable .blend"]),
    ("input does not exist", ["render", "--input", "{T}/none.blend", "--output", "{T}/x.png"],
     2, ["none.blend: no such file"]),
    ("ends per cm 0", ["build", "--ends-per-cm", "0", "--output", "{T}/s.blend"], 2,
     ["--ends-per-cm = 0.0 is outside the allowed range [1, 300]"]),
    ("fabric jammed", ["build", "--preset", "wool_plain_undyed", "--ends-per-cm", "90",
                       "--output", "{T}/s.blend"], 2,
     ["--ends-per-cm 90 x --picks-per-cm 20: the yarns are jammed"]),
    ("render input with a look option", ["render", "--input", "{L}", "--fiber", "wool",
                                         "--output", "{T}/x.png"], 2,
     ["--fiber cannot apply here: render --input"]),
    ("render input with a preset", ["render", "--input", "{L}", "--preset", "silk_thread_orange",
                                    "--output", "{T}/x.png"], 2, ["--preset cannot apply"]),
    ("bake with yarn counts", ["bake", "--warps", "3", "--representation", "volume"], 2,
     ["--warps, --representation cannot apply here: bake"]),
    ("mesh with yarn counts", ["build", "--input", "{L}", "--mesh", "Box", "--warps", "3",
                               "--output", "{T}/s.blend"], 2, ["--warps cannot apply", "--mesh"]),
    ("curves with a weave", ["build", "--input", "{L}", "--curves", "Path", "--weave",
                             "twill_2_2", "--output", "{T}/s.blend"], 2,
     ["--weave cannot apply here: a yarn along --curves"]),
    ("volume law on curves", ["build", "--representation", "curves", "--volume-law", "gamma",
                              "--output", "{T}/s.blend"], 2, ["--volume-law cannot apply"]),
    ("fiber shading on a volume", ["build", "--representation", "volume", "--shading", "osl",
                                   "--output", "{T}/s.blend"], 2, ["--shading cannot apply"]),
    ("shading with the physical closure", ["build", "--closure", "physical", "--shading", "osl",
                                           "--output", "{T}/s.blend"], 2,
     ["--shading cannot apply"]),
    ("quality with physical curves", ["build", "--closure", "physical", "--representation",
                                      "curves", "--quality", "high", "--output", "{T}/s.blend"],
     2, ["--quality cannot apply"]),
    ("knit with a weave density", ["build", "--preset", "wool_jersey_blue", "--ends-per-cm", "30",
                                   "--output", "{T}/s.blend"], 2,
     ["--ends-per-cm cannot apply here: the look", "is a knit"]),
    ("preset is a device", ["bake", "--preset", "/dev/zero"], 2, ["not a regular file"]),
    ("preset with a key twice", ["bake", "--preset", "{T}/twice.json"], 2,
     ["twice.json: key 'fiber' appears twice"]),
    ("level of detail on a 6 m sheet", ["build", "--input", "{L}", "--mesh", "Sheet",
                                        "--representation", "auto", "--output", "{T}/s.blend"],
     2, ["MAX_PATH_POINTS"]),
    ("volume on a 6 m sheet", ["build", "--input", "{L}", "--mesh", "Sheet", "--representation",
                               "volume", "--output", "{T}/s.blend"], 2, ["MAX_PATH_POINTS"]),
    ("degenerate uvs", ["build", "--input", "{L}", "--mesh", "Pinched", "--output",
                        "{T}/s.blend"], 2,
     ["'Pinched'", "1 faces with degenerate UVs", "(faces 3)"]),
    ("eevee pixel samples", ["render", "--input", "{L}", "--resolution", "16384", "--samples",
                             "65536", "--output", "{T}/x.png"], 2, ["MAX_PIXEL_SAMPLES"]),
    ("preset nested too deeply", ["bake", "--preset", "{T}/nested.json"], 2, ["nested.json"]),
    ("preset not UTF-8", ["bake", "--preset", "{T}/latin.json"], 2, ["latin.json", "not UTF-8"]),
    ("preset is a zip", ["bake", "--preset", "{T}/zipped.json"], 2, ["zipped.json"]),
    ("preset twist pitch 1e-9", ["build", "--preset", "{T}/fine.json", "--output", "{T}/s.blend"],
     2, ["points, over the limit"]),
    ("every count at its maximum", ["build", "--preset", "{T}/huge.json", "--output",
                                    "{T}/s.blend"],
     2, ["MAX_BUILD_POINTS"]),
    ("unknown preset key", ["bake", "--preset", "{T}/extra.json"], 2, ["preset has unknown key"]),
    ("unknown fiber", ["bake", "--fiber", "kevlar"], 2, ["--fiber", "'kevlar'"]),
    ("depth of shade 9 %", ["bake", "--dos", "9"], 2, ["--dos"]),
    ("no command", [], 2, ["required"]),
]
# fmt: on


def _corpus_files(tmp: Path) -> None:
    (tmp / "notes.blend").write_text("these are notes, not a blend file")
    (tmp / "nested.json").write_text("[" * 50_000 + "]" * 50_000)
    (tmp / "latin.json").write_bytes('{"name": "caf\xe9"}'.encode("latin-1"))
    (tmp / "zipped.json").write_bytes(b"PK\x03\x04\x14\x00\x00\x00binary")
    base = json.loads((ROOT / "presets" / "silk_thread_orange.json").read_text())
    (tmp / "fine.json").write_text(json.dumps({**base, "yarn": {"fiber_pitch_m": 1e-9}}))
    (tmp / "huge.json").write_text(
        json.dumps(
            {
                **base,
                "yarn": {"plies": 16, "fibers_per_ply": 2000},
                "cloth": {"weave": "plain", "warps": 64, "wefts": 64},
            }
        )
    )
    (tmp / "extra.json").write_text(json.dumps({**base, "colour": "red"}))
    text = json.dumps(base)
    (tmp / "twice.json").write_text(text.replace('"fiber":', '"fiber": "wool", "fiber":', 1))


@pytest.mark.parametrize("case, args, code, needles", CASES, ids=[c[0] for c in CASES])
def test_cli_refuses_bad_input_cleanly(tmp_path, layout, case, args, code, needles):
    _corpus_files(tmp_path)
    filled = [a.format(L=layout, T=tmp_path) for a in args]
    done = run("fibercloth_cli.py", "--json", *filled, cwd=tmp_path)
    assert_clean_refusal(done, code, *needles, json_document=True)
    assert not list(tmp_path.glob("s.blend*")) and not list(tmp_path.glob("x.*"))
    assert not list(tmp_path.glob(".*"))  # no temporary file left


def test_failed_build_leaves_the_previous_scene_untouched(tmp_path):
    """A good build, then a failing one over it: the first file is byte-for-byte the
    same, no temporary file and no .blend1 are left; --json stdout is one document."""
    out = tmp_path / "shot" / "scene.blend"
    first = run("fibercloth_cli.py", "--json", "build", *small(), "--output", out, cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-1500:]
    summary = json.loads(first.stdout)  # exactly one JSON document
    assert summary["output"] == str(out) and "Info:" not in first.stdout
    again = run("fibercloth_cli.py", "build", *small(), "--output", out, cwd=tmp_path)
    assert again.returncode == 0 and sorted(p.name for p in out.parent.iterdir()) == ["scene.blend"]
    good = out.read_bytes()
    base = json.loads((ROOT / "presets" / "silk_thread_orange.json").read_text())
    (tmp_path / "fine.json").write_text(json.dumps({**base, "yarn": {"fiber_pitch_m": 1e-9}}))
    failing = run(
        "fibercloth_cli.py",
        "build",
        "--preset",
        tmp_path / "fine.json",
        "--output",
        out,
        cwd=tmp_path,
    )
    assert_clean_refusal(failing, 2, "points, over the limit")
    assert out.read_bytes() == good and sorted(p.name for p in out.parent.iterdir()) == [
        "scene.blend"
    ]


def test_build_points_the_farm_render_beside_the_scene(tmp_path, blender):
    bpy = blender
    out = tmp_path / "scene.blend"
    done = run("fibercloth_cli.py", "build", *small(), "--output", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-1500:]
    bpy.ops.wm.open_mainfile(filepath=str(out))
    assert bpy.context.scene.render.filepath == "//render/"


def test_corrupt_cache_entry_is_rebuilt_by_the_cli(tmp_path):
    """A 0-byte table in the cache: the bake reports it, rebuilds it, and prints strict
    JSON with a finite fit error."""
    env = {"FIBERCLOTH_CACHE": str(tmp_path)}
    args = [
        "--json",
        "bake",
        "--fiber",
        "polyester",
        "--dye",
        "disperse_red_1",
        "--dos",
        "1",
        "--quality",
        "draft",
    ]
    first = run("fibercloth_cli.py", *args, cwd=tmp_path, env=env)
    assert first.returncode == 0, first.stderr[-1500:]
    key = json.loads(first.stdout)["key"]
    (tmp_path / f"bcsdf-{key}.npz").write_bytes(b"")
    for fit in tmp_path.glob("fit-*.json"):
        fit.write_text("{broken")
    second = run("fibercloth_cli.py", *args, cwd=tmp_path, env=env)
    assert second.returncode == 0 and "Traceback" not in second.stderr, second.stderr[-1500:]
    assert second.stderr.count("rebuilding it") == 2  # the table and the fit, once each
    result = json.loads(second.stdout)
    assert (
        result["bake_cache"] == "miss" and result["key"] == key and np.isfinite(result["fit_error"])
    )


@pytest.mark.parametrize(
    "script, args",
    [
        ("bench_tracer.py", ["--budgets", "0"]),
        ("bench_tracer.py", ["--fibers", "kevlar"]),
        ("bench_geometry.py", ["--repeats", "0"]),
        ("bench_volume.py", ["--rays", "0"]),
        ("bcsdf_pictures.py", ["--rays", "-10"]),
        ("bench_fit.py", ["--quality", "ultra"]),
        ("bench_renderer_split.py", ["--geometries", "woven"]),
        ("dos_renders.py", ["--samples", "0"]),
        ("demo.py", ["--dos", "9"]),
        ("demo.py", ["--output", "x.jpg"]),
        ("demo.py", ["--zoom", "0"]),
    ],
)
def test_scripts_refuse_bad_options_cleanly(tmp_path, script, args):
    done = run(script, *args, cwd=tmp_path)
    assert_clean_refusal(done, 2, args[0], json_document=script == "demo.py")


@pytest.mark.parametrize(
    "content, needle",
    [
        (b"\xff\xfe{", "not UTF-8"),
        (b"[" * 50_000 + b"]" * 50_000, "nested"),
        (b"PK\x03\x04", "shared.json"),
        (b'{"schema": "fibercloth.preset", "version": 3}', "preset.name"),
    ],
)
def test_import_preset_operator_reports_bad_files_without_a_traceback(
    blender, tmp_path, monkeypatch, capsys, content, needle
):
    bpy = blender
    monkeypatch.setenv("FIBERCLOTH_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "shared.json"
    path.write_bytes(content)
    with pytest.raises(RuntimeError, match="Import Preset: ") as error:
        bpy.ops.fibercloth.preset_import(filepath=str(path))
    assert needle in str(error.value) and "Traceback" not in str(error.value)
    assert not (tmp_path / "cache" / "presets" / "shared.json").exists()
