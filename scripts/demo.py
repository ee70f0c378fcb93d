"""Render the FiberCloth demo headless and report each stage's time: a 10 cm cloth
hanging over a rail, woven at the detail each camera needs (representation auto:
fiber curves where fibers resolve, volume levels beyond), seen whole (--output) and
close up over the rail where its fibers resolve (<output>_closeup.png); --swatch
renders the woven swatch alone instead (--zoom > 1 for its centre); --knit a knitted
sleeve (the wool_jersey_blue preset, or a --preset with a knit) close up
(<output>_knit_closeup.png) and at a distance (<output>_knit.png).

    python scripts/demo.py --output out/drape.png          (bpy module)
    blender --background --python scripts/demo.py -- --output out/drape.png

The look options are those of ``fibercloth_cli.py`` (``--preset``, ``--fiber``,
``--dye``, ``--dos`` in %, ``--weave``, ...); without ``--preset`` the demo's look is
a silk twill 2/2 in textile units (90 ends and 40 picks per cm of 5.5 tex, single-ply
filament yarns; 8 x 8 yarns for --swatch) with 1 % Disperse Orange 3, fitted. The
pictures use Cycles' adaptive sampling (``--noise-threshold``, 0.01) and are denoised
with OpenImageDenoise (``--no-denoise`` keeps the noise); measurements elsewhere use
neither. Exit codes as the CLI's: 0 done, 2 bad options, 3 the work failed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

from fibercloth_addon.core.base.options import MAX_RESOLUTION, MAX_SAMPLES
from fibercloth_addon.core.base.validation import check_int, check_real
from fibercloth_addon.core.fiber.dyes import depth_of_shade_percent
from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_addon.core.presets.schema import default_preset
from fibercloth_addon.core.textile.fabric import Fabric
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.look_options import add_look_options, look_from_args


def demo_look():
    """The demo's own look (when no --preset is given)."""
    silk = default_preset("silk", "demo")
    fabric = Fabric("twill_2_2", 90.0, 40.0, 5.5, 5.5, packing=0.7, flattening=2.6)
    return replace(
        silk, weave="twill_2_2", warps=8, wefts=8, yarn=replace(silk.yarn, plies=1), fabric=fabric
    )


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = cli.ScriptParser(prog="demo.py", description="Render the FiberCloth demo.")
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "drape.png")
    parser.add_argument("--resolution", type=int, default=320)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--swatch", action="store_true", help="the woven swatch alone")
    parser.add_argument("--zoom", type=float, default=1.0, help="--swatch: > 1 for its centre")
    parser.add_argument("--knit", action="store_true", help="a knitted sleeve, near and far")
    parser.add_argument(
        "--noise-threshold",
        type=float,
        default=0.01,
        help="each pixel stops at this noise (Cycles' adaptive sampling; 0: every pixel "
        "takes --samples)",
    )
    parser.add_argument(
        "--no-denoise", action="store_true", help="keep the render's noise (no OpenImageDenoise)"
    )
    add_look_options(parser)
    args = parser.parse_args(argv)
    check_int("--resolution", args.resolution, 1, MAX_RESOLUTION)
    check_int("--samples", args.samples, 1, MAX_SAMPLES)
    check_real("--zoom", args.zoom, 0.0, 1e3, low_open=True)
    check_real("--noise-threshold", args.noise_threshold, 0.0, 1.0)
    if args.output.suffix.lower() != ".png":
        raise cli.ArgumentError(f"--output {args.output} must end in .png")
    return args


# The demo's two cameras: (eye, target) in m, the hanging cloth's rail along x.
DRAPE_VIEWS = {
    "": ((0.09, -0.17, 0.07), (0.0, 0.0, -0.02)),
    "_closeup": ((0.002, -0.006, 0.0155), (0.0, -0.001, 0.0102)),
}


def drape_demo(args: argparse.Namespace, preset) -> dict:
    """The hanging cloth from each camera: woven for that camera, rendered, removed."""
    import bpy

    from fibercloth_addon.blender.scene import light_scene
    from fibercloth_dev.garment_scene import hanging_cloth

    cloth, rail = hanging_cloth()
    rail.data.materials.append(_rail_material())
    light_scene(bpy.context.scene)
    return _per_view(args, preset, cloth, DRAPE_VIEWS)


def _per_view(args: argparse.Namespace, preset, cloth, views: dict) -> dict:
    """The look over ``cloth`` for each camera of ``views`` (suffix: (eye, target)):
    built with level of detail for that camera, rendered, removed."""
    import bpy

    from fibercloth_addon.blender import api
    from fibercloth_dev.garment_scene import aim_camera

    preset = replace(preset, representation="auto")
    cloth.hide_render = True
    timings, images, built = {}, [], {}
    for suffix, (eye, target) in views.items():
        aim_camera(eye, target, 50.0, args.resolution)
        t = time.perf_counter()
        objects = api.weave_onto_mesh(preset, cloth)
        timings[f"build{suffix}_s"] = time.perf_counter() - t
        lod = json.loads(objects[0]["fibercloth_lod"])
        built[suffix or "_whole"] = {"tiles": lod["tiles"], "fiber_points": lod["fiber_points"]}
        layout = (
            f"{lod['pattern']}: {lod['wales']} wales x {lod['courses']} courses"
            if "wales" in lod
            else f"{preset.weave}: {lod['warps']} x {lod['wefts']} yarns"
        )
        sys.stderr.write(
            f"built {preset.fiber_type} {layout} for camera{suffix or ' (whole)'}: tiles "
            f"{lod['tiles']}, {lod['fiber_points']} fiber points "
            f"({timings[f'build{suffix}_s']:.1f} s)\n"
        )
        images.append(_render(args, suffix, timings))
        for obj in objects:
            bpy.data.objects.remove(obj)
    return {"outputs": images, "representation": "auto", "levels": built, "timings": timings}


# The knit demo's cameras on the sleeve (apex at the origin, 2 cm along +y).
KNIT_VIEWS = {
    "_knit_closeup": ((0.0, 0.004, 0.009), (0.0, 0.01, 0.0)),
    "_knit": ((0.0, -0.03, 0.05), (0.0, 0.01, -0.003)),
}


def knit_demo(args: argparse.Namespace, preset) -> dict:
    """The look's knit over a sleeve from near and far, with level of detail."""
    import bpy

    from fibercloth_addon.blender.scene import light_scene
    from fibercloth_dev.garment_scene import sleeve

    if preset.knit is None:
        raise cli.ArgumentError("--knit: the look has no knit (use a preset with cloth.knit)")
    cloth = sleeve()
    light_scene(bpy.context.scene)
    return _per_view(args, preset, cloth, KNIT_VIEWS)


def stopping(args: argparse.Namespace) -> tuple[float, bool]:
    """(noise threshold, denoise) for the demo's pictures: adaptive sampling and
    OpenImageDenoise unless switched off (or this Blender has no denoiser)."""
    from fibercloth_addon.blender.api import denoise_available

    return args.noise_threshold, not args.no_denoise and denoise_available()


def _render(args: argparse.Namespace, suffix: str, timings: dict) -> str:
    """Render the scene camera with Cycles to ``<output stem><suffix>.png``, timed into
    ``timings[render<suffix>_s]``; returns the path."""
    import bpy

    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import set_cycles

    output = args.output.with_name(args.output.stem + suffix + args.output.suffix)
    set_cycles(bpy.context.scene, args.resolution, args.samples, *stopping(args))
    t = time.perf_counter()
    api.render_png(output.resolve())
    timings[f"render{suffix}_s"] = time.perf_counter() - t
    sys.stderr.write(
        f"rendered {args.resolution}x{args.resolution} at {args.samples} spp -> {output} "
        f"({timings[f'render{suffix}_s']:.1f} s)\n"
    )
    return str(output)


def _rail_material():
    """A plain grey rail."""
    from fibercloth_addon.blender.fiber_shaders import fresh_material

    material, tree = fresh_material("FC demo rail")
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (0.5, 0.5, 0.52, 1.0)
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(diffuse.outputs["BSDF"], output.inputs["Surface"])
    return material


def demo(args: argparse.Namespace) -> dict:
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api

    default = resolve_preset("wool_jersey_blue") if args.knit else demo_look()
    preset = look_from_args(args, default)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    timings["start_blender_s"] = time.perf_counter() - t0
    if not args.swatch:
        try:
            result = (knit_demo if args.knit else drape_demo)(args, preset)
        finally:
            fibercloth_addon.unregister()
        result["timings"] = {k: round(v, 3) for k, v in {**timings, **result["timings"]}.items()}
        result["timings"]["total_s"] = round(time.perf_counter() - t0, 3)
        return result
    try:
        t = time.perf_counter()
        objects, chosen = api.build(preset)
        timings["build_s"] = time.perf_counter() - t
        curves = [o for o in objects if o.type == "CURVES"]
        fibers = sum(len(o.data.curves) for o in curves)
        points = sum(len(o.data.points) for o in curves)
        material = objects[0].data.materials[0]
        if chosen == "volume":
            described = (
                f"{preset.volume_law} volume, {objects[0]['fibercloth_voxel_size_m'] * 1e6:.1f} um "
                f"voxels, VDB cache {objects[0]['fibercloth_cache']}"
            )
        else:
            described = f"{fibers} fibers, {points} points, {material.name}"
            if "fibercloth_fit_error" in material:
                described += (
                    f" (fit error {material['fibercloth_fit_error']:.3f}, physical "
                    f"{material['fibercloth_default_error']:.3f}; bake "
                    f"{material['fibercloth_bake_cache']})"
                )
        sys.stderr.write(
            f"built {preset.fiber_type} {preset.weave} swatch: {described}, dye {preset.dye} "
            f"at {depth_of_shade_percent(preset.depth_of_shade):g} %  "
            f"({timings['build_s']:.2f} s)\n"
        )
        t = time.perf_counter()
        threshold, denoise = stopping(args)
        api.setup_render(
            objects,
            resolution=args.resolution,
            samples=args.samples,
            zoom=args.zoom,
            noise_threshold=threshold,
            denoise=denoise,
        )
        api.render_png(args.output.resolve())
        timings["render_s"] = time.perf_counter() - t
        timings["total_s"] = time.perf_counter() - t0
        sys.stderr.write(
            f"rendered {args.resolution}x{args.resolution} at {args.samples} spp with Cycles "
            f"CPU -> {args.output} ({timings['render_s']:.2f} s)\n"
        )
    finally:
        fibercloth_addon.unregister()
    return {
        "output": str(args.output),
        "representation": chosen,
        "fibers": fibers,
        "points": points,
        "timings": {k: round(v, 3) for k, v in timings.items()},
    }


def main() -> int:
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    if "-h" in argv or "--help" in argv:
        return cli.run_guarded(lambda: parse_args(argv))[0]
    return cli.run_command(lambda: demo(parse_args(argv)), json_output=True)


if __name__ == "__main__":
    cli.exit_script(main())
