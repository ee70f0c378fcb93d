"""Appearance time against error, Cycles only: fitted and physical fiber curves and
gamma / Beer-Lambert volumes of the same swatch, front-lit as the demo, close up and at
the distance where the automatic representation switches (a fiber ~ half a pixel).
The reference is the fitted curves at many samples (the Mitsuba reference renderer of
the exact tables is not built yet): mean-colour CIEDE2000 and pixel RMS against it,
noise (RMS difference of two seeds / sqrt 2) and render time per variant.

    python scripts/bench_appearance.py [--fibers silk,cotton,polyester] [--resolution 160]
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "scripts"), str(ROOT / "blender_tests" / "blender")]

import numpy as np
from cli_contract import ScriptParser, bounded_int, int_list, name_list, run_script

from fibercloth_addon.core import colour
from fibercloth_addon.core.fibers import FIBERS
from fibercloth_addon.core.options import MAX_RESOLUTION
from fibercloth_addon.core.presets import default_preset
from fibercloth_addon.core.storage import write_json

from render_helpers import render_linear

VARIANTS = {  # name: (representation, closure, volume law)
    "curves fitted": ("curves", "fitted", "gamma"),
    "curves physical": ("curves", "physical", "gamma"),
    "volume gamma": ("volume", "fitted", "gamma"),
    "volume Beer-Lambert": ("volume", "fitted", "beer_lambert"),
}


def render(preset, zoom: float, resolution: int, samples: int, seed: int) -> tuple:
    """A fresh scene of ``preset``, framed like the demo; (linear RGB, render seconds,
    pixels a fiber's diameter covers at the swatch centre)."""
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    try:
        objects, _ = api.build(preset)
        api.setup_render(objects, resolution=resolution, samples=samples, zoom=zoom)
        bpy.context.scene.cycles.seed = seed
        low, high = api.objects_bounds(objects)
        fiber_px = api.fiber_pixels(preset.fiber_type, 0.5 * (low + high))
        start = time.perf_counter()
        pixels = render_linear()[..., :3].astype(np.float64)
        return pixels, time.perf_counter() - start, fiber_px
    finally:
        fibercloth_addon.unregister()


def mean_lab(pixels: np.ndarray) -> np.ndarray:
    return colour.xyz_to_lab(colour.rgb_to_xyz(pixels.reshape(-1, 3).mean(axis=0)))


def case(fiber: str, zoom: float, args) -> dict:
    base = default_preset(fiber, "bench")
    base = replace(
        base,
        weave="twill_2_2",
        warps=5,
        wefts=5,
        quality="draft",
        yarn=replace(base.yarn, fibers_per_ply=60),
    )
    reference, _, fiber_px = render(base, zoom, args.resolution, args.reference_samples, 0)
    rows = []
    for name, (representation, closure, law) in VARIANTS.items():
        preset = replace(base, representation=representation, closure=closure, volume_law=law)
        for samples in args.samples:
            first, seconds, _ = render(preset, zoom, args.resolution, samples, 0)
            second, _, _ = render(preset, zoom, args.resolution, samples, 1)
            rows.append(
                {
                    "variant": name,
                    "samples": samples,
                    "seconds": seconds,
                    "noise_rms": float(np.sqrt(np.mean((first - second) ** 2) / 2.0)),
                    "pixel_rms": float(np.sqrt(np.mean((first - reference) ** 2))),
                    "mean_colour_de2000": float(
                        colour.ciede2000(mean_lab(first), mean_lab(reference))
                    ),
                }
            )
            r = rows[-1]
            print(
                f"  {fiber:10s} zoom {zoom:g} ({fiber_px:.2f} px) {name:20s} {samples:4d} spp: "
                f"{seconds:6.2f} s, "
                f"dE00 {r['mean_colour_de2000']:5.2f}, pixel RMS {r['pixel_rms']:.4f}, "
                f"noise {r['noise_rms']:.4f}"
            )
    return {"fiber": fiber, "zoom": zoom, "fiber_pixels": fiber_px, "rows": rows}


def main() -> dict:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_appearance.json")
    parser.add_argument("--fibers", type=name_list(FIBERS), default=["silk", "cotton", "polyester"])
    parser.add_argument("--resolution", type=bounded_int(8, MAX_RESOLUTION), default=160)
    parser.add_argument("--samples", type=int_list(1, 4096), default=[8, 32])
    parser.add_argument("--reference-samples", type=bounded_int(1, 65536), default=256)
    parser.add_argument(
        "--zooms",
        type=int_list(1, 100),
        default=[1, 4],
        help="1: the demo framing, where a fiber is about half a pixel",
    )
    args = parser.parse_args()
    cases = [case(fiber, float(zoom), args) for fiber in args.fibers for zoom in args.zooms]
    summary = statistics.median(r["seconds"] for c in cases for r in c["rows"])
    write_json(
        args.output,
        {
            "cases": cases,
            "median_render_s": summary,
            "resolution": args.resolution,
            "reference_samples": args.reference_samples,
        },
    )
    print(f"wrote {args.output}")


if __name__ == "__main__":
    sys.exit(run_script(main))
