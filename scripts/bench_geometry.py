"""Geometry benchmark: fiber points generated per second, Curves build time, swatch size.

    python scripts/bench_geometry.py [--output out/bench_geometry.json] [--repeats 5]

1. Points per second of ``yarn_bundles`` (cotton default, 3 plies x 90 fibers with loop
   and hair flyaways, along a 20 mm curved
   path), median of the repeats.
2. Time to build a Blender Curves object of ~1 million points from fiber bundles
   (``curves_from_fibers``: add_curves + foreach_set), median of the repeats.
3. The default demo swatch: curves, points, memory of the point data, and the Cycles
   render time at the demo resolution.
4. Knits (the wool_jersey_blue preset's stockinette, 5 x 7 /cm of 60 tex): relaxing
   the loop, the course centrelines of a beanie (52 x 22 cm: points per second), the
   fibers of a 6 x 6 cm patch (points per second, peak memory added), and the fiber
   points the whole beanie would need; the beanie (a 52 x 22 cm cylinder) knitted
   with level of detail for a camera framing it and one 6 cm from it (512^2): build
   time, peak RSS, fiber points, segments and occupied voxels per level, one process
   per camera (core only: the VDB grids built, nothing rendered).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.options import MAX_RESOLUTION, MAX_SAMPLES
from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.textile.yarn import default_yarn, yarn_bundles
from fibercloth_dev import cli_contract as cli


def curved_path(length_m: float = 20e-3, samples: int = 200) -> np.ndarray:
    t = np.linspace(0.0, 1.0, samples)
    return np.stack([t * length_m, 2e-3 * np.sin(6.0 * t), 1e-3 * np.cos(4.0 * t)], axis=1)


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def knit_figures(repeats: int) -> dict:
    """Section 4 of the module docstring (core only, no bpy)."""
    import resource

    from fibercloth_addon.core.presets.library import resolve_preset
    from fibercloth_addon.core.textile.knit import course_paths, knit_bundles, stitch_types

    look = resolve_preset("wool_jersey_blue")
    knit = look.knit
    relax_s = median_time(lambda: knit.geometry("wool"), repeats)
    shape = knit.geometry("wool")
    wales, courses = round(52 * knit.wales_per_cm), round(22 * knit.courses_per_cm)
    types = stitch_types(knit.pattern, wales, courses + 1)
    paths_s = median_time(lambda: course_paths(knit, shape, types), repeats)
    paths = course_paths(knit, shape, types)
    path_points = sum(len(p) for p in paths)
    patch = course_paths(knit, shape, stitch_types(knit.pattern, 30, 43))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    bundles = knit_bundles(knit, "wool", look.yarn, patch)
    fibers_s = time.perf_counter() - start
    added = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    fiber_points = sum(b.point_count for b in bundles)
    one = knit_bundles(knit, "wool", look.yarn, patch[:1])
    beanie = int(sum(b.point_count for b in one) / len(patch[0]) * path_points)  # per point
    print(
        f"knit: relax {relax_s:.2f} s; beanie {wales} x {courses} stitches, "
        f"{path_points:,d} centreline points in {paths_s:.2f} s "
        f"({path_points / paths_s / 1e6:.2f} M/s); 6 x 6 cm patch of fibers: "
        f"{fiber_points:,d} points in {fibers_s:.1f} s ({fiber_points / fibers_s / 1e6:.2f} M/s, "
        f"+{added:.0f} MB peak); the whole beanie as fibers: ~{beanie / 1e6:.0f} M points"
    )
    return {
        "relax_seconds_median": relax_s,
        "beanie_stitches": [wales, courses],
        "beanie_centreline_points": path_points,
        "beanie_centreline_seconds_median": paths_s,
        "patch_fiber_points": fiber_points,
        "patch_fiber_seconds": fibers_s,
        "patch_peak_added_mb": added,
        "beanie_fiber_points_estimate": beanie,
    }


# Cameras on the beanie (a 52 x 22 cm knit around a cylinder, its front at y = -R).
BEANIE_VIEWS = {
    "whole": ((0.0, -0.55, 0.11), (0.0, 0.0, 0.11)),
    "closeup": ((0.0, -0.14, 0.12), (0.0, -0.08, 0.11)),
}


def beanie_surface():
    """A 52 x 22 cm cylinder (the beanie's body, its seam at the back), UV 0-1."""
    from fibercloth_addon.core.textile.surface import UVSurface
    from fibercloth_dev.meshes import grid_mesh

    radius = 0.52 / (2.0 * np.pi)
    pos, tri, uv = grid_mesh(
        208,
        44,
        lambda s, t: (
            radius * np.sin(2 * np.pi * s - np.pi),
            radius * np.cos(2 * np.pi * s - np.pi),
            0.22 * t,
        ),
        lambda s, t: (s, t),
    )
    return UVSurface(pos, tri, uv)


def beanie_lod(look, view: str) -> dict:
    """The beanie knitted with level of detail for one camera (512^2, 40 deg): build
    time, peak RSS, fiber points, segments and voxels per level (core only)."""
    import resource

    from fibercloth_addon.core.lod.camera import CameraView
    from fibercloth_addon.core.lod.knit_garment import knit_garment_on_surface

    eye, target = (np.asarray(v, float) for v in BEANIE_VIEWS[view])
    back = (eye - target) / np.linalg.norm(eye - target)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    rotation = np.stack([right, np.cross(back, right), back], axis=1)
    tan = float(np.tan(np.radians(20.0)))
    camera = CameraView(eye, rotation, (-tan, tan, -tan, tan), 512, 512)
    surface = beanie_surface()
    start = time.perf_counter()
    parts = knit_garment_on_surface(surface, look.knit, "wool", look.yarn, camera)
    grids = {j: v.grid() for j, v in parts.volumes.items()}
    build_s = time.perf_counter() - start
    voxels = {str(j): int(np.count_nonzero(g.sigma_mean)) for j, g in grids.items()}
    row = {
        "view": view,
        "tiles": parts.plan.counts(),
        "fiber_points": parts.summary["fiber_points"],
        "volume_segments": parts.summary["volume_segments"],
        "occupied_voxels": voxels,
        "build_seconds": build_s,
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2,
    }
    return row


def beanie_figures() -> list[dict]:
    """``beanie_lod`` for each view, one process each (its own peak memory)."""
    import subprocess

    rows = []
    for view in BEANIE_VIEWS:
        done = subprocess.run(
            [sys.executable, __file__, "--beanie", view], capture_output=True, text=True
        )
        lines = [x for x in done.stdout.splitlines() if x.startswith("BEANIE ")]
        rows.append(json.loads(lines[-1][7:]) if lines else {"view": view, "error": done.stderr})
        print(f"knit beanie, {view}: {rows[-1]}")
    return rows


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_geometry.json")
    parser.add_argument("--repeats", type=cli.bounded_int(1, 1000), default=5)
    parser.add_argument("--resolution", type=cli.bounded_int(1, MAX_RESOLUTION), default=320)
    parser.add_argument("--samples", type=cli.bounded_int(1, MAX_SAMPLES), default=32)
    parser.add_argument("--beanie", choices=list(BEANIE_VIEWS), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.beanie:
        from fibercloth_addon.core.presets.library import resolve_preset

        print("BEANIE " + json.dumps(beanie_lod(resolve_preset("wool_jersey_blue"), args.beanie)))
        return
    radius = FIBERS["silk"].radius_m
    spec = default_yarn("cotton", fibers_per_ply=90)  # the hairiest default, 3 x 90
    yarn = yarn_bundles(curved_path(), spec, radius)
    yarn_points = sum(b.point_count for b in yarn)
    yarn_fibers = sum(b.fiber_count for b in yarn)
    gen_s = median_time(lambda: yarn_bundles(curved_path(), spec, radius), args.repeats)
    points_per_s = yarn_points / gen_s
    print(
        f"yarn_bundles: {yarn_fibers} fibers ({yarn[-1].fiber_count} hairs) = "
        f"{yarn_points:,d} points in {gen_s * 1e3:.1f} ms -> {points_per_s / 1e6:.2f} M points/s"
    )

    knit_result = {**knit_figures(args.repeats), "beanie_level_of_detail": beanie_figures()}
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.curves import curves_from_fibers

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    copies = int(np.ceil(1_000_000 / yarn_points))
    bundles = yarn * copies
    million = copies * yarn_points

    def build() -> None:
        obj = curves_from_fibers(bundles, "bench")
        data = obj.data
        assert len(data.points) == million and len(data.curves) == copies * yarn_fibers
        bpy.data.objects.remove(obj)
        bpy.data.hair_curves.remove(data)

    build_s = median_time(build, args.repeats)
    print(
        f"Curves object of {million:,d} points ({copies * yarn_fibers:,d} curves): {build_s:.2f} s"
    )

    bpy.ops.wm.read_factory_settings(use_empty=True)
    swatch_yarn = default_yarn("silk", plies=3, fibers_per_ply=60)  # the demo's
    weave = api.swatch_weave("silk", swatch_yarn, 5, 5, "twill_2_2")
    objects = api.build_swatch("silk", "disperse_orange_3", 0.01, swatch_yarn, weave)
    curves = sum(len(o.data.curves) for o in objects)
    points = sum(len(o.data.points) for o in objects)
    api.setup_render(objects, resolution=args.resolution, samples=args.samples)
    start = time.perf_counter()
    api.render_png(str(ROOT / "out" / "bench_geometry_swatch.png"))
    render_s = time.perf_counter() - start
    print(
        f"demo swatch: {curves} curves, {points:,d} points "
        f"({points * 16 / 2**20:.1f} MiB positions + radii), render {render_s:.1f} s "
        f"at {args.resolution}^2 x {args.samples} spp"
    )
    fibercloth_addon.unregister()

    result = {
        "machine": cli.machine_facts(),
        "yarn_points": yarn_points,
        "yarn_fibers": yarn_fibers,
        "yarn_seconds_median": gen_s,
        "points_per_second": points_per_s,
        "curves_points": million,
        "curves_build_seconds_median": build_s,
        "knit": knit_result,
        "swatch": {
            "curves": curves,
            "points": points,
            "render_seconds": render_s,
            "resolution": args.resolution,
            "samples": args.samples,
        },
    }
    write_json(args.output, result)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
