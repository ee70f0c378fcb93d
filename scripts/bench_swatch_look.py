"""One cloth, two representations: a woven swatch as fiber curves and as its volume,
in the light the volume's look was fitted in spirit (front-lit, ``light_scene``) and
in one the fit never saw (a low sun from behind the camera's left, a white sky).

    python scripts/bench_swatch_look.py [--presets silk_thread_orange,cotton_twill_blue]
        [--warps 16] [--resolution 96] [--samples 32] [--output out/bench_swatch_look.json]

Per preset the swatch (``--warps`` x ``--warps`` yarns of its fabric) is built as
curves, as a volume with the fitted look (``build.volume_from_preset``'s default: the
cloth's fitted albedo, phase and variance match, as every garment level gets) and as
a volume with the baked table's albedo and phase and the fibers' own variance (the
swatch path before the fitted look). Every render uses the curves' camera (framing
their bounds, ``setup_render``). Reported per light: the mean sRGB over the frame's
central half (the cloth), the CIEDE2000 of its mean linear colour against the curves'
and the render time. Writes the JSON, and each render as PNG in ``--work`` (out/).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber.colour import rgb_delta_e
from fibercloth_addon.core.presets.library import preset_files, resolve_preset
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.imaging import write_png

VARIANTS = ("curves", "volume_fitted", "volume_table")
LIGHTS = ("front", "unseen")


def parse_args() -> argparse.Namespace:
    parser = cli.ScriptParser(prog="bench_swatch_look.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--presets",
        type=cli.name_list(sorted(preset_files())),
        default=["silk_thread_orange", "cotton_twill_blue"],
    )
    parser.add_argument("--warps", type=cli.bounded_int(2, 64), default=16)
    parser.add_argument("--resolution", type=cli.bounded_int(16, 1024), default=96)
    parser.add_argument("--samples", type=cli.bounded_int(1, 4096), default=32)
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_swatch_look.json")
    parser.add_argument(
        "--work", type=Path, default=ROOT / "out", help="folder of the renders (PNG)"
    )
    return parser.parse_args()


def unseen_light(scene) -> None:
    """A low warm-white sun from behind the camera's left and a white sky: neither the
    fit's sun and grey sky nor ``light_scene``'s."""
    import bpy

    from fibercloth_addon.blender.scene import scene_object, set_background

    sun = bpy.data.lights.get("FC Sun") or bpy.data.lights.new("FC Sun", "SUN")
    sun.energy = 3.0
    scene_object("FC Sun", sun).rotation_euler = (math.radians(70.0), 0.0, math.radians(-60.0))
    set_background(scene, (0.3, 0.3, 0.3), 1.0)


def srgb_encoded(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer function of linear values, clipped to [0, 1]."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def centre_colours(pixels: np.ndarray) -> tuple[list[float], list[float]]:
    """Mean linear RGB and mean sRGB-encoded RGB of the frame's central half."""
    h, w = pixels.shape[:2]
    centre = pixels[h // 4 : h - h // 4, w // 4 : w - w // 4, :3].reshape(-1, 3)
    centre = np.clip(centre.astype(np.float64), 0.0, None)
    return centre.mean(0).tolist(), srgb_encoded(centre).mean(0).tolist()


def measure(preset_name: str, args: argparse.Namespace, folder: Path) -> dict:
    """Curves and both volumes of one preset's swatch, rendered in both lights."""
    import bpy

    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import light_scene, render_linear

    scene = bpy.context.scene
    preset = replace(resolve_preset(preset_name), warps=args.warps, wefts=args.warps)
    t = time.perf_counter()
    curves, _ = api.build(preset, representation="curves")
    built = {"curves": time.perf_counter() - t}
    api.setup_render(curves, resolution=args.resolution, samples=args.samples)
    objects = {"curves": curves}
    for variant, fit in (("volume_fitted", True), ("volume_table", False)):
        t = time.perf_counter()
        objects[variant] = [
            api.volume_from_preset(preset, name=f"FC bench {variant}", fit_look=fit)
        ]
        built[variant] = time.perf_counter() - t
    rows: dict = {"build_s": built}
    for light in LIGHTS:
        (light_scene if light == "front" else unseen_light)(scene)
        rows[light] = {}
        for variant in VARIANTS:
            for name, group in objects.items():
                for obj in group:
                    obj.hide_render = name != variant
            t = time.perf_counter()
            pixels = render_linear(scene)
            seconds = time.perf_counter() - t
            linear, srgb = centre_colours(pixels)
            image = folder / f"swatch_look_{preset_name}_{variant}_{light}.png"
            write_png(image, srgb_encoded(pixels[..., :3]))
            rows[light][variant] = {"linear": linear, "srgb": srgb, "render_s": seconds}
        reference = np.array(rows[light]["curves"]["linear"])
        for variant in VARIANTS[1:]:
            row = rows[light][variant]
            row["delta_e"] = float(rgb_delta_e(np.array(row["linear"]), reference))
            row["srgb_max_difference"] = float(
                np.max(np.abs(np.subtract(row["srgb"], rows[light]["curves"]["srgb"])))
            )
    for group in objects.values():
        for obj in group:
            bpy.data.objects.remove(obj)
    return rows


def flat_rows(results: dict) -> list[dict]:
    """One record per preset, light and variant (its build seconds beside its render)."""
    return [
        {
            "preset": name,
            "light": light,
            "variant": variant,
            "build_s": rows["build_s"][variant],
            **rows[light][variant],
        }
        for name, rows in results.items()
        for light in LIGHTS
        for variant in VARIANTS
    ]


def main() -> dict:
    args = parse_args()
    import bpy

    import fibercloth_addon

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    args.work.mkdir(parents=True, exist_ok=True)
    results = {}
    try:
        for name in args.presets:
            results[name] = rows = measure(name, args, args.work)
            for light in LIGHTS:
                for variant in VARIANTS:
                    row = rows[light][variant]
                    extra = (
                        f", CIEDE2000 {row['delta_e']:.2f}, sRGB off by "
                        f"{row['srgb_max_difference']:.3f}"
                        if "delta_e" in row
                        else ""
                    )
                    srgb = ", ".join(f"{c:.3f}" for c in row["srgb"])
                    print(
                        f"{name} {light:6s} {variant:13s} sRGB ({srgb}){extra} "
                        f"[{row['render_s']:.1f} s]"
                    )
    finally:
        fibercloth_addon.unregister()
    result = {
        "machine": cli.machine_facts(),
        "warps": args.warps,
        "resolution": args.resolution,
        "samples": args.samples,
        "renders": flat_rows(results),
    }
    write_json(args.output, result)
    return result


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
