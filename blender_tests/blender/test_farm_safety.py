"""Safe on a farm, each run in a fresh CLI process: Ctrl-C and SIGTERM end a render or a
build with 130 / 143, the previous output byte-identical, no temporary left and one
JSON document; a full disk (a per-process file-size limit, as a nearly full file
system cuts writes) fails with exit 3 and keeps the previous file; a layout's own
camera keeps the command's render settings."""

import json
import os
import resource
import signal
import struct
import subprocess
import sys
import time

import pytest

from support.cli_runs import CLI, run_cli


def small_swatch(*extra) -> list:
    return [
        "--preset",
        "silk_thread_orange",
        "--closure",
        "physical",
        "--fibers-per-ply",
        "4",
        *extra,
    ]


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    """A built scene and its rendered frame (the outputs a failure must keep)."""
    folder = tmp_path_factory.mktemp("shot")
    scene, frame = folder / "scene.blend", folder / "frame.png"
    args = small_swatch("--warps", "2", "--wefts", "2", "--resolution", "24", "--samples", "2")
    done = run_cli(
        "build", *args, "--output", scene, "--render", frame, cwd=folder
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-1500:]
    assert done.stderr.strip().splitlines()[-2:-1] == [f"saved {frame}"]  # not a temporary
    return scene, frame


def outputs(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != "cache")


def start_cli(*args, cwd):
    """The CLI started at a lower priority (``nice``, which execs it: the PID is the
    CLI's), so on a loaded machine the test's polling still sees each short-lived stage
    it signals in (a build's temporary .blend lives ~0.5 s)."""
    return subprocess.Popen(
        ["nice", "-n", "10", sys.executable, str(CLI), "--json", *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(process, condition, seconds: float = 120.0) -> None:
    """Wait until ``condition()`` holds while ``process`` runs."""
    end = time.monotonic() + seconds
    while not condition():
        assert process.poll() is None, process.communicate()[1][-1500:]
        assert time.monotonic() < end, "the process never reached the point to signal"
        time.sleep(0.01)


def test_ctrl_c_ends_a_render_that_cycles_holds(shot):
    """SIGINT while Cycles renders (the main thread in C for minutes: 128 x 128 at
    65 536 samples): exit 130 within seconds, the previous frame byte-identical, no
    temporary PNG, stdout one JSON document."""
    scene, frame = shot
    before = frame.read_bytes()
    names = outputs(scene.parent)
    args = ["render", "--input", scene, "--resolution", "128", "--samples", "65536"]
    process = start_cli(*args, "--output", frame, cwd=scene.parent)
    wait_for(
        process,
        lambda: any(p.suffix == ".png" and p.name.startswith(".") for p in scene.parent.iterdir()),
    )
    time.sleep(1.0)  # well inside the render
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr[-1500:]
    assert time.monotonic() - sent < 20
    assert json.loads(stdout) == {"error": "interrupted", "exit": 130}
    assert "Traceback" not in stderr
    assert frame.read_bytes() == before and outputs(scene.parent) == names


def test_sigterm_ends_a_build_with_no_temporary_left(shot, tmp_path):
    """SIGTERM once the build's temporary .blend exists: exit 143, the previous scene
    byte-identical, no .scene-XXXX.blend beside it."""
    scene, _ = shot
    target = tmp_path / "scene.blend"
    target.write_bytes(scene.read_bytes())
    args = small_swatch("--warps", "24", "--wefts", "24", "--fibers-per-ply", "40")
    process = start_cli("build", *args, "--output", target, cwd=tmp_path)
    wait_for(process, lambda: any(p.name.startswith(".scene-") for p in tmp_path.iterdir()))
    process.send_signal(signal.SIGTERM)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 143, stderr[-1500:]
    assert json.loads(stdout) == {"error": "terminated", "exit": 143}
    assert target.read_bytes() == scene.read_bytes() and outputs(tmp_path) == ["scene.blend"]


def limited_to(size: int):
    """A child's file-size limit of ``size`` bytes: writes past it fail (EFBIG) as on
    a full disk, the process going on (SIGXFSZ ignored)."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    return limit


@pytest.mark.parametrize("command", ["render", "build"])
def test_a_full_disk_keeps_the_previous_output_byte_identical(shot, tmp_path, command):
    """Blender reports "Saved" for a PNG or (5.0) a .blend cut short; the read-back
    refuses it (4.2's own .blend writer notices): exit 3 naming the output, the
    previous file byte-identical, no temporary."""
    scene, frame = shot
    target = tmp_path / ("frame.png" if command == "render" else "scene.blend")
    previous = (frame if command == "render" else scene).read_bytes()
    target.write_bytes(previous)
    if command == "render":
        args = ["render", "--input", scene, "--resolution", "48", "--samples", "2"]
    else:
        args = ["build", *small_swatch("--warps", "3", "--wefts", "3")]
    done = subprocess.run(
        [sys.executable, str(CLI), "--json", *map(str, args), "--output", str(target)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=limited_to(len(previous) // 2),
        # no .pyc writes: a short write under the limit would leave a broken one behind
        env={
            **os.environ,
            "FIBERCLOTH_CACHE": str(tmp_path / "cache"),
            "PYTHONDONTWRITEBYTECODE": "1",
        },
    )
    assert done.returncode == 3, done.stderr[-1500:]
    assert f"cannot write {target}" in done.stderr and "previous file is kept" in done.stderr
    assert json.loads(done.stdout)["exit"] == 3
    assert target.read_bytes() == previous and outputs(tmp_path) == [target.name]


def png_size(path) -> tuple[int, int]:
    return struct.unpack(">II", path.read_bytes()[16:24])


def test_a_layouts_own_camera_keeps_the_commands_render_settings(tmp_path):
    """build --input layout.blend (its own camera, 1920 wide, EEVEE) --curves Path
    --render: the frame is the asked 24 x 24, rendered by Cycles at the asked samples
    from the layout's camera, and the saved scene says so."""
    layout = tmp_path / "layout.blend"
    script = (
        "import bpy; bpy.ops.wm.read_factory_settings(use_empty=True);"
        "bpy.ops.curve.primitive_bezier_curve_add(); o = bpy.context.active_object;"
        "o.name = 'Path'; o.scale = (0.002,) * 3;"
        "bpy.ops.object.camera_add(location=(0, -0.01, 0.004), rotation=(1.2, 0, 0));"
        "bpy.context.scene.camera = bpy.context.active_object;"
        "bpy.context.scene.render.resolution_x = 1920;"
        f"bpy.ops.wm.save_as_mainfile(filepath={str(layout)!r})"
    )
    made = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert made.returncode == 0, made.stderr[-1500:]
    out, frame = tmp_path / "scene.blend", tmp_path / "frame.png"
    args = ["--input", layout, "--curves", "Path", "--resolution", "24", "--samples", "3"]
    done = run_cli(
        "build", *small_swatch(*args), "--output", out, "--render", frame, cwd=tmp_path
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-1500:]
    assert png_size(frame) == (24, 24)
    check = (
        f"import bpy; bpy.ops.wm.open_mainfile(filepath={str(out)!r}); s = bpy.context.scene;"
        "print(s.render.engine, s.cycles.samples, s.render.resolution_x, s.camera.name)"
    )
    read = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True)
    assert read.stdout.split()[-4:] == ["CYCLES", "3", "24", "Camera"], read.stdout[-500:]
