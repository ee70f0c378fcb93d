"""Appearance time against error, against the exact reference: the swatch front-lit as
the demo, close up and at the distance where the automatic representation switches (a
fiber ~ half a pixel), rendered by the reference renderer with the baked table itself
(scripts/reference_renderer.py) and by Cycles as the add-on builds it: fitted and
physical curves, gamma and Beer-Lambert volumes. The fitted closure is also rendered
by the reference, which splits the curves' error into the fit's part (same renderer,
closure instead of table) and the renderer's (Cycles' near-field closure and bounce
limits against the far-field reference, same closure); both for the fitted closure
(``core.optics.lobes``: Chiang lobes and a reflection lobe where the fit keeps them)
and for the old closure beside it (the fit's Chiang lobes alone, ``reflection=False``:
the closure before the reflection lobe). Mean-colour CIEDE2000, mean
radiance ratio per channel and pixel RMS against the reference; noise (RMS difference
of two seeds / sqrt 2) and render time per variant. Every Cycles render uses a 1-pixel
box filter, as the reference does; "reference settings" also turns Cycles' clamping and
glossy filter off. WORK/appearance_<fiber>_zoom<z>.png (WORK: --work, out/ unless named):
reference (table) | reference (old closure) | reference (fitted closure) | Cycles curves
old closure | Cycles curves fitted | Cycles volume gamma. With several ``--samples``,
each case's ``time_to_error``: the render time at which the fitted curves and the gamma
volume reach the least pixel RMS both reach, as an artist who stops at a noise level
waits.

    python scripts/bench_appearance.py [--fibers silk,cotton,polyester] [--resolution 96]
        [--samples 8,16,32,64] [--variants "curves fitted" "volume gamma"]
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.blender.materials import preset_table
from fibercloth_addon.core.base.options import MAX_RESOLUTION
from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber import colour
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.optics import fit
from fibercloth_addon.core.optics.lobes import LobeMix
from fibercloth_addon.core.presets.schema import default_preset
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.imaging import write_png
from fibercloth_dev.reference.scene import render_in_subprocess
from fibercloth_dev.reference.table_bcsdf import TableBCSDF
from fibercloth_dev.render_helpers import match_reference_settings, reference_scene, render_linear

EQUAL_ERROR_VARIANTS = ("curves fitted", "volume gamma")
VARIANTS = {  # name: (representation, closure, volume law, bounces: None = the add-on's)
    "curves old closure": ("curves", "old closure", "gamma", None),
    "curves fitted": ("curves", "fitted", "gamma", None),
    "curves fitted, reference settings": ("curves", "fitted", "gamma", 64),
    "curves physical": ("curves", "physical", "gamma", None),
    "volume gamma": ("volume", "fitted", "gamma", None),
    "volume Beer-Lambert": ("volume", "fitted", "beer_lambert", None),
}


def time_to_error(rows: list[dict], variants: tuple[str, ...] = EQUAL_ERROR_VARIANTS) -> dict:
    """Render time to equal error: per ``variants`` (those rendered at several sample
    counts), the seconds of the fewest samples whose pixel RMS against the reference
    is at most the least error all of them reach (the largest of their floors, 2 %
    over it); that level, and each variant's floor (its least pixel RMS). Pixel RMS
    holds both the render's noise and its bias, so a variant whose bias is above
    another's floor only reaches the common level, never the other's error."""
    curves = {
        name: sorted((r for r in rows if r["variant"] == name and "seconds" in r), key=_spp)
        for name in variants
    }
    curves = {name: runs for name, runs in curves.items() if len(runs) > 1}
    if not curves:
        return {}
    floors = {name: min(r["pixel_rms"] for r in runs) for name, runs in curves.items()}
    level = 1.02 * max(floors.values())
    reached = {
        name: next(
            {"samples": r["samples"], "seconds": r["seconds"]}
            for r in runs
            if r["pixel_rms"] <= level
        )
        for name, runs in curves.items()
    }
    return {"pixel_rms_level": level, "floors": floors, "reached": reached}


def _spp(row: dict) -> int:
    return row["samples"]


def old_closure(preset) -> LobeMix:
    """The preset's fit without its reflection lobe (cached beside the fit)."""
    return fit.fit_fiber(preset.bake_inputs(), reflection=False)[1].closure


def fresh_build(preset, zoom: float, resolution: int, samples: int, bounces, closure=None):
    """A fresh scene of ``preset`` framed like the demo (box filter; ``bounces`` of
    every kind when given; ``closure``, a LobeMix, shading the curves instead of
    the fitted closure); returns the built objects."""
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.fiber_shaders import fitted_material

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    objects, _ = api.build(preset)
    if closure is not None:
        material = fitted_material("FC bench old closure", closure)
        for obj in objects:
            obj.data.materials[0] = material
    api.setup_render(objects, resolution=resolution, samples=samples, zoom=zoom)
    scene = bpy.context.scene
    if bounces is not None:
        match_reference_settings(scene, bounces)
    scene.cycles.pixel_filter_type, scene.cycles.filter_width = "BOX", 1.0
    return objects


def cycles_render(
    preset, zoom: float, resolution: int, samples: int, seed: int, bounces, closure=None
):
    """(linear RGB, render seconds) of a fresh build (``fresh_build``)."""
    import bpy

    import fibercloth_addon

    try:
        fresh_build(preset, zoom, resolution, samples, bounces, closure)
        bpy.context.scene.cycles.seed = seed
        start = time.perf_counter()
        pixels = render_linear()[..., :3].astype(np.float64)
        return pixels, time.perf_counter() - start
    finally:
        fibercloth_addon.unregister()


def reference_renders(preset, old: LobeMix, zoom: float, args, folder: Path) -> tuple:
    """The reference of the exact table, of the fitted closure and of the ``old``
    closure, the pixels a fiber's diameter covers at the swatch centre, and the
    fitted closure (a LobeMix)."""
    import fibercloth_addon
    from fibercloth_addon.blender import api

    try:
        objects = fresh_build(preset, zoom, args.resolution, 1, None)
        low, high = api.objects_bounds(objects)
        fiber_px = api.fiber_pixels(preset.fiber_type, 0.5 * (low + high))
        table = preset_table(preset)
        materials = {o.data.materials[0] for o in objects if o.type == "CURVES"}
        fits = {m.name: LobeMix.from_dict(m["fibercloth_lobes"].to_dict()) for m in materials}
        exact = {name: TableBCSDF.from_table(table) for name in fits}
        fitted = {name: TableBCSDF.from_closure(closure) for name, closure in fits.items()}
        before = {name: TableBCSDF.from_closure(old) for name in fits}
        scenes = [
            reference_scene(tables, samples=args.reference_samples, max_depth=args.max_depth)
            for tables in (exact, fitted, before)
        ]
        start = time.perf_counter()
        rendered = render_in_subprocess(scenes, folder, reuse=args.reuse_references)
        print(f"  reference: {time.perf_counter() - start:.0f} s for three")
        return *rendered, fiber_px, next(iter(fits.values()))
    finally:
        fibercloth_addon.unregister()


def errors(image: np.ndarray, reference: np.ndarray) -> dict:
    """Mean-colour CIEDE2000, per-channel mean ratio and pixel RMS against ``reference``."""
    return {
        "mean_colour_de2000": float(
            colour.rgb_delta_e(image.mean(axis=(0, 1)), reference.mean(axis=(0, 1)))
        ),
        "mean_ratio": (image.mean(axis=(0, 1)) / reference.mean(axis=(0, 1))).tolist(),
        "pixel_rms": float(np.sqrt(np.mean((image - reference) ** 2))),
    }


def report(fiber: str, zoom: float, fiber_px: float, row: dict) -> None:
    ratio = ", ".join(f"{x:.2f}" for x in row["mean_ratio"])
    samples = f"{row['samples']:4d} spp" if "samples" in row else "        "
    timing = f"{row['seconds']:6.2f} s, " if "seconds" in row else " " * 10
    print(
        f"  {fiber:10s} zoom {zoom:g} ({fiber_px:.2f} px) {row['variant']:26s} {samples}: "
        f"{timing}dE00 {row['mean_colour_de2000']:5.2f}, ratio ({ratio}), "
        f"pixel RMS {row['pixel_rms']:.4f}"
        + (f", noise {row['noise_rms']:.4f}" if "noise_rms" in row else "")
    )


def bench_preset(fiber: str):
    """The bench's swatch of ``fiber``: a 5 x 5 twill 2/2 of 60 fibers a ply, draft
    table, fitted closure, as curves."""
    base = default_preset(fiber, "bench")
    return replace(
        base,
        weave="twill_2_2",
        warps=5,
        wefts=5,
        quality="draft",
        closure="fitted",
        representation="curves",
        yarn=replace(base.yarn, fibers_per_ply=60),
    )


def case(fiber: str, zoom: float, args) -> dict:
    base = bench_preset(fiber)
    folder = args.work / "bench_appearance_reference" / f"{fiber}_zoom{zoom:g}"
    old = old_closure(base)
    truth, closure, single, fiber_px, fitted = reference_renders(base, old, zoom, args, folder)
    # The reference renderer's rows run bottom-up, render_linear's top-down.
    reference, closure, single = (image["mean"][::-1] for image in (truth, closure, single))
    rows = []
    for name, image in (("reference, old closure", single), ("reference, fitted closure", closure)):
        rows.append({"variant": name, **errors(image, reference)})
        report(fiber, zoom, fiber_px, rows[-1])
    pictures = [reference, single, closure]
    for name in args.variants:
        representation, closure_name, law, bounces = VARIANTS[name]
        override = old if closure_name == "old closure" else None
        closure_name = "fitted" if override is not None else closure_name
        preset = replace(base, representation=representation, closure=closure_name, volume_law=law)
        for samples in args.samples:
            first, seconds, second = (
                *cycles_render(preset, zoom, args.resolution, samples, 0, bounces, override),
                cycles_render(preset, zoom, args.resolution, samples, 1, bounces, override)[0],
            )
            shown = ("curves old closure", "curves fitted", "volume gamma")
            if samples == args.samples[-1] and name in shown:
                pictures.append(0.5 * (first + second))
            rows.append(
                {
                    "variant": name,
                    "samples": samples,
                    "seconds": seconds,
                    "noise_rms": float(np.sqrt(np.mean((first - second) ** 2) / 2.0)),
                    **errors(0.5 * (first + second), reference),
                }
            )
            report(fiber, zoom, fiber_px, rows[-1])
    strip = np.concatenate(pictures, axis=1)
    write_png(args.work / f"appearance_{fiber}_zoom{zoom:g}.png", strip ** (1 / 2.2))
    reference_noise = float(np.sqrt(np.mean(truth["stderr"] ** 2)))
    return {
        "fiber": fiber,
        "zoom": zoom,
        "fiber_pixels": fiber_px,
        "fitted_lobes": len(fitted.lobes),
        "fitted_reflection_weight": 0.0 if fitted.reflection is None else fitted.reflection.weight,
        "old_lobes": len(old.lobes),
        "reference_noise_rms": reference_noise,
        "reference_mean": reference.mean(axis=(0, 1)).tolist(),
        "rows": rows,
        "time_to_error": time_to_error(rows),
    }


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_appearance.json")
    parser.add_argument(
        "--work",
        type=Path,
        default=ROOT / "out",
        help="folder of the reference renders and the comparison pictures",
    )
    parser.add_argument(
        "--fibers", type=cli.name_list(FIBERS), default=["silk", "cotton", "polyester"]
    )
    parser.add_argument("--resolution", type=cli.bounded_int(8, MAX_RESOLUTION), default=96)
    parser.add_argument(
        "--samples",
        type=cli.int_list(1, 4096),
        default=[32],
        help="Cycles samples per pixel; several give each variant's time to equal error",
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=tuple(VARIANTS),
        default=list(VARIANTS),
        help="the Cycles variants to render (each name quoted)",
    )
    parser.add_argument("--reference-samples", type=cli.bounded_int(1, 65536), default=64)
    parser.add_argument("--max-depth", type=cli.bounded_int(1, 1024), default=64)
    parser.add_argument(
        "--reuse-references",
        action="store_true",
        help="keep reference renders whose scene is unchanged (WORK/bench_appearance_reference)",
    )
    parser.add_argument(
        "--zooms",
        type=cli.int_list(1, 100),
        default=[1, 4],
        help="1: the demo framing, where a fiber is about half a pixel",
    )
    args = parser.parse_args()
    cases = [case(fiber, float(zoom), args) for fiber in args.fibers for zoom in args.zooms]
    summary = statistics.median(r["seconds"] for c in cases for r in c["rows"] if "seconds" in r)
    write_json(
        args.output,
        {
            "machine": cli.machine_facts(),
            "cases": cases,
            "median_render_s": summary,
            "resolution": args.resolution,
            "reference_samples": args.reference_samples,
            "reference_max_depth": args.max_depth,
        },
    )
    print(f"wrote {args.output}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
