"""Cloth that moves: the wool scarf's close-up (bench_garment's scarf and camera, level
of detail) built once, then swung by an animated shape key (a travelling wave through
the scarf, 3 mm deep at its crest near the camera) for a number of frames. Per frame:
the time the depsgraph takes to move the fibers with the mesh (FiberCloth's follow
modifier on every fiber Curves object), optionally the render time, and the process's
peak memory; medians at the end.

    python scripts/bench_animation.py [--frames 24] [--render] [--resolution 256]
                                      [--samples 4] [--output out/bench_animation.json]

Writes the JSON (``--output``) and, with ``--render``, out/animation/frame_####.png.
"""

from __future__ import annotations

import json
import math
import resource
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev
sys.path.insert(0, str(ROOT / "scripts"))

from bench_garment import scarf_look  # noqa: E402

from fibercloth_addon.core.base.storage import write_json  # noqa: E402
from fibercloth_dev import cli_contract as cli  # noqa: E402

OUT = ROOT / "out"
WAVE_M, WAVELENGTH_M = 3e-3, 0.08  # the swing's crest and wavelength


def peak_gb() -> float:
    """The process's peak resident memory (GB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def swing(scarf, frames: int) -> None:
    """One shape key per frame: the scarf lifted along z by WAVE_M sin(2 pi (y - phase) /
    WAVELENGTH_M), fading over 5 cm from the middle where the camera looks, its phase a
    wavelength times k / frames; key k is at value 1 on frame k + 1 alone."""
    import bpy

    scarf.shape_key_add(name="Basis")
    for k in range(frames):
        key = scarf.shape_key_add(name=f"swing {k}", from_mix=False)
        phase = WAVELENGTH_M * k / frames
        for point in key.data:
            lift = WAVE_M * math.sin(2.0 * math.pi * (point.co.y - phase) / WAVELENGTH_M)
            point.co.z += lift * math.exp(-abs(point.co.y) / 0.05)
        key.value = 0.0
        for frame, value in ((k, 0.0), (k + 1, 1.0), (k + 2, 0.0)):
            key.value = value
            key.keyframe_insert("value", frame=frame)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, frames


def main() -> dict:
    parser = cli.ScriptParser(prog="bench_animation.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=cli.bounded_int(2, 240), default=24)
    parser.add_argument("--render", action="store_true", help="render every frame too")
    parser.add_argument("--resolution", type=cli.bounded_int(16, 2048), default=256)
    parser.add_argument("--samples", type=cli.bounded_int(1, 4096), default=4)
    parser.add_argument("--output", type=Path, default=OUT / "bench_animation.json")
    args = parser.parse_args()
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import light_scene, set_cycles
    from fibercloth_dev.garment_scene import aim_camera, folded_scarf

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    scarf = folded_scarf(0.2, 0.6)
    aim_camera((0.0, -0.03, 0.025), (0.0, 0.0, 0.0), 50.0, args.resolution)
    light_scene(bpy.context.scene)
    start = time.perf_counter()
    objects = api.weave_onto_mesh(scarf_look(), scarf)
    build_s = time.perf_counter() - start
    curves = [o for o in objects if o.type == "CURVES" and o.modifiers]
    swing(scarf, args.frames)
    scarf.hide_render = True
    set_cycles(bpy.context.scene, args.resolution, args.samples)
    rows = []
    for frame in range(1, args.frames + 1):
        start = time.perf_counter()
        bpy.context.scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for obj in curves:  # reading a point makes the depsgraph move them
            obj.evaluated_get(depsgraph).data.points[0].position.copy()
        row = {"frame": frame, "deform_s": time.perf_counter() - start}
        if args.render:
            start = time.perf_counter()
            api.render_png(OUT / "animation" / f"frame_{frame:04d}.png")
            row["render_s"] = time.perf_counter() - start
        row["peak_rss_gb"] = peak_gb()
        rows.append(row)
        print(json.dumps(row), flush=True)
    result = {
        "machine": cli.machine_facts(),
        "build_s": build_s,
        "curve_points": sum(len(o.data.points) for o in curves),
        "volumes": sum(o.type == "VOLUME" for o in objects),
        "frames": rows,
        "median_deform_s": statistics.median(r["deform_s"] for r in rows),
        "peak_rss_gb": peak_gb(),
    }
    if args.render:
        result["median_render_s"] = statistics.median(r["render_s"] for r in rows)
    write_json(args.output, result)
    fibercloth_addon.unregister()
    return result


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
