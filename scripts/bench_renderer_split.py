"""Where Cycles and the reference renderer part on one closure: the appearance bench's
swatch (scripts/bench_appearance.py) and two known packings of straight fibers in its
place, each rendered by both with the fitted closure (the reference shading it as a
table of the closure averaged over the fiber's width, Cycles evaluating it at each hit's
offset across the fiber) at growing path depths (1: direct light on the first fiber
met; Cycles' bounces = depth - 1). Per case and depth: both mean colours, their ratio,
CIEDE2000 and what each added scattering order contributes - which says whether a
difference is the renderers' (it shows on spaced layers, where no fiber hides part of
another) or the packing's (only where fibers shade parts of each other's width, which a
width-averaged table cannot know).

    python scripts/bench_renderer_split.py [--fibers polyester] [--zooms 4]
        [--depths 1,2,64] [--geometries swatch,spaced,packed]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np
from bench_appearance import bench_preset, fresh_build  # noqa: E402

from fibercloth_addon.core.base.options import MAX_RESOLUTION
from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber import colour
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.optics.lobes import LobeMix
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.reference.scene import render_in_subprocess
from fibercloth_dev.reference.table_bcsdf import TableBCSDF
from fibercloth_dev.render_helpers import fiber_layers, reference_scene, render_linear

GEOMETRIES = {  # name: (pitch, layer spacing) in fiber diameters; None: the swatch's yarns
    "swatch": None,
    "spaced": (3.0, 1.1),  # a fiber's width of gap in a layer, the layers apart
    "packed": (2.0, 0.5),  # the second layer in the first's gaps: a closed sheet
}


def build(preset, zoom: float, resolution: int, samples: int, depth: int, geometry: str):
    """The bench's scene at ``depth`` (Cycles bounces depth - 1) with ``geometry``'s
    fibers; returns the fitted closure of its fibers (a LobeMix)."""
    objects = fresh_build(preset, zoom, resolution, samples, depth - 1)
    if GEOMETRIES[geometry] is not None:
        pitch, spacing = GEOMETRIES[geometry]
        fiber_layers(objects, pitch, spacing)
    material = next(o for o in objects if o.type == "CURVES").data.materials[0]
    return LobeMix.from_dict(material["fibercloth_lobes"].to_dict())


def means(preset, zoom: float, depth: int, geometry: str, args) -> dict:
    """Both renderers' mean linear RGB of one case, from one build (the reference's
    with its standard error) and Cycles' render seconds."""
    import bpy

    import fibercloth_addon

    try:
        closure = build(preset, zoom, args.resolution, args.samples, depth, geometry)
        materials = {
            o.data.materials[0].name
            for o in bpy.context.scene.objects
            if o.type == "CURVES" and not o.hide_render
        }
        tables = {name: TableBCSDF.from_closure(closure) for name in materials}
        scene = reference_scene(tables, samples=args.reference_samples, max_depth=depth)
        folder = args.work / "bench_renderer_split" / f"{preset.fiber_type}_{zoom:g}_{geometry}"
        reference = render_in_subprocess([scene], folder / f"depth{depth}", reuse=True)[0]
        start = time.perf_counter()
        cycles = render_linear()[..., :3].astype(np.float64)
        seconds = time.perf_counter() - start
    finally:
        fibercloth_addon.unregister()
    pixels = reference["mean"].shape[0] * reference["mean"].shape[1]
    return {
        "reference": reference["mean"].mean(axis=(0, 1)),
        "reference_stderr": np.sqrt((reference["stderr"] ** 2).sum(axis=(0, 1))) / pixels,
        "cycles": cycles.mean(axis=(0, 1)),
        "cycles_seconds": seconds,
    }


def case(fiber: str, zoom: float, geometry: str, args) -> dict:
    preset = bench_preset(fiber)
    rows, before = [], None
    for depth in args.depths:
        m = means(preset, zoom, depth, geometry, args)
        row = {
            "depth": depth,
            "reference": m["reference"].tolist(),
            "reference_stderr": m["reference_stderr"].tolist(),
            "cycles": m["cycles"].tolist(),
            "ratio": (m["cycles"] / m["reference"]).tolist(),
            "de2000": float(colour.rgb_delta_e(m["cycles"], m["reference"])),
            "cycles_seconds": m["cycles_seconds"],
        }
        if before is not None:  # what the scattering orders this depth adds contribute
            added_ref = m["reference"] - before["reference"]
            added_cycles = m["cycles"] - before["cycles"]
            row["added_ratio"] = (added_cycles / np.maximum(added_ref, 1e-12)).tolist()
        before = m
        rows.append(row)
        ratio = ", ".join(f"{x:.3f}" for x in row["ratio"])
        print(
            f"  {fiber:10s} zoom {zoom:g} {geometry:7s} depth {depth:3d}: "
            f"Cycles / reference ({ratio}), dE00 {row['de2000']:.2f}"
            + (
                ", added orders " + ", ".join(f"{x:.2f}" for x in row["added_ratio"])
                if "added_ratio" in row
                else ""
            ),
            flush=True,
        )
    return {"fiber": fiber, "zoom": zoom, "geometry": geometry, "rows": rows}


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_renderer_split.json")
    parser.add_argument("--work", type=Path, default=ROOT / "out")
    parser.add_argument("--fibers", type=cli.name_list(FIBERS), default=["polyester"])
    parser.add_argument("--zooms", type=cli.int_list(1, 100), default=[4])
    parser.add_argument("--depths", type=cli.int_list(1, 1024), default=[1, 2, 64])
    parser.add_argument("--geometries", type=cli.name_list(GEOMETRIES), default=list(GEOMETRIES))
    parser.add_argument("--resolution", type=cli.bounded_int(8, MAX_RESOLUTION), default=96)
    parser.add_argument("--samples", type=cli.bounded_int(1, 4096), default=64)
    parser.add_argument("--reference-samples", type=cli.bounded_int(1, 65536), default=64)
    args = parser.parse_args()
    args.depths = sorted(set(args.depths))
    cases = [
        case(fiber, float(zoom), geometry, args)
        for fiber in args.fibers
        for zoom in args.zooms
        for geometry in args.geometries
    ]
    write_json(
        args.output,
        {
            "machine": cli.machine_facts(),
            "resolution": args.resolution,
            "cycles_samples": args.samples,
            "reference_samples": args.reference_samples,
            "cases": cases,
        },
    )
    print(f"wrote {args.output}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
