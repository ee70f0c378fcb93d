"""Render the default FiberCloth swatch headless and report each stage's time.

    python scripts/demo.py --output out/swatch.png          (bpy module)
    blender --background --python scripts/demo.py -- --output out/swatch.png
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def parse_args() -> argparse.Namespace:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description="Render the default FiberCloth swatch.")
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "swatch.png")
    parser.add_argument("--fiber", default="silk")
    parser.add_argument("--dye", default="disperse_orange_3", help="dye name, or 'none'")
    parser.add_argument("--depth-of-shade", type=float, default=0.01, help="fraction, 0.01 = 1 %%")
    parser.add_argument("--weave", default="twill_2_2",
                        help="plain, twill_2_1, twill_2_2, twill_3_1 or satin_5")
    parser.add_argument("--warps", type=int, default=5)
    parser.add_argument("--plies", type=int, default=3)
    parser.add_argument("--fibers-per-ply", type=int, default=60)
    parser.add_argument("--resolution", type=int, default=320)
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--zoom", type=float, default=1.0, help="> 1 for a close-up of the centre")
    parser.add_argument("--closure", choices=("fitted", "physical"), default="fitted",
                        help="Chiang closure fitted to the baked table, or the unfitted physical Huang")
    parser.add_argument("--quality", default="draft", help="bake quality of the table: draft, default, high")
    parser.add_argument("--representation", choices=("curves", "volume"), default="curves",
                        help="explicit fiber curves, or a structured (gamma) volume of them")
    return parser.parse_args(argv)


def main() -> None:
    args = parse_args()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    import bpy
    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.core.yarn import default_yarn

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    timings["start_blender_s"] = time.perf_counter() - t0

    t = time.perf_counter()
    dye = None if args.dye.lower() == "none" else args.dye
    yarn = default_yarn(args.fiber, plies=args.plies, fibers_per_ply=args.fibers_per_ply)
    weave = api.swatch_weave(args.fiber, yarn, args.warps, args.warps, args.weave)
    if args.representation == "volume":
        objects = [api.build_swatch_volume(args.fiber, dye, args.depth_of_shade, yarn, weave)]
        fibers = points = 0
        described = (f"gamma volume, {objects[0]['fibercloth_voxel_size_m'] * 1e6:.1f} um voxels, "
                     f"VDB cache {objects[0]['fibercloth_cache']}")
    else:
        objects = api.build_swatch(args.fiber, dye, args.depth_of_shade, yarn, weave,
                                   closure=args.closure, quality=args.quality)
        fibers = sum(len(o.data.curves) for o in objects)
        points = sum(len(o.data.points) for o in objects)
        material = objects[0].data.materials[0]
        described = f"{fibers} fibers, {points} points, {material.name}"
        if args.closure == "fitted":
            described += (f" (fit error {material['fibercloth_fit_error']:.3f}, physical "
                          f"{material['fibercloth_default_error']:.3f}; bake {material['fibercloth_bake_cache']})")
    timings["build_geometry_s"] = time.perf_counter() - t
    print(f"built {args.fiber} {args.weave} swatch: {described}, "
          f"dye {dye} at {args.depth_of_shade * 100:g} %  ({timings['build_geometry_s']:.2f} s)")

    t = time.perf_counter()
    api.setup_render(objects, resolution=args.resolution, samples=args.samples, zoom=args.zoom)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    api.render_png(str(args.output.resolve()))
    timings["render_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - t0
    print(f"rendered {args.resolution}x{args.resolution} at {args.samples} spp with Cycles CPU "
          f"-> {args.output} ({timings['render_s']:.2f} s)")
    print(json.dumps({"output": str(args.output), "fibers": fibers, "points": points,
                      "timings": {k: round(v, 3) for k, v in timings.items()}}))
    fibercloth_addon.unregister()


if __name__ == "__main__":
    main()
