"""Fit benchmark: the Chiang closure fitted to each fiber's baked table, against the
physical default, with the time per material.

    python scripts/bench_fit.py [--output out/bench_fit.json] [--quality default]

For every fiber type and cross-section variant (dyed: Disperse Orange 3 on polyester
and silk, Reactive Blue 19 on the cottons and wool, 1 %), bakes (or loads) the table,
fits (``core.fit.fit_table``), and reports the relative L1 energy error, against the
table's psi average, of the fit and of the physical default (``fit.physical_default``:
an R lobe as wide as the facets make it, radial roughness tan(beta), mean IOR, the
dye's sigma, the cuticle tilt), and the psi floor (the psi average's own error against
the psi-resolved table). Writes out/fit_<section>.png: table | fit | default, theta_i = 45
deg, psi = 0, log false colour (phi_o across, sin theta_o down).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.options import MAX_RESOLUTION, MAX_SAMPLES
from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.optics import fit
from fibercloth_addon.core.optics.baking import BakeInputs
from fibercloth_addon.core.optics.chiang import far_field
from fibercloth_addon.core.optics.quality import QUALITIES
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.imaging import false_colour, log_normalize, write_png
from fibercloth_dev.render_helpers import render_linear

CASES = [
    ("polyester", "polyester_round", "disperse_orange_3"),
    ("polyester", "polyester_trilobal", "disperse_orange_3"),
    ("silk", "silk_triangular", "disperse_orange_3"),
    ("silk", "silk_flat", "disperse_orange_3"),
    ("cotton", "cotton_bean", "reactive_blue_19"),
    ("cotton_mercerized", "cotton_mercerized", "reactive_blue_19"),
    ("wool", "wool", "reactive_blue_19"),
]
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def slice_picture(table, params_list, path: Path) -> None:
    theta_o, phi_o = table.exit_bin_centres()
    t, p = np.meshgrid(theta_o[::-1], phi_o, indexing="ij")
    theta_i = math.radians(45.0)
    panels = [table.eval(theta_i, 0.0, t, p) @ LUMINANCE]
    panels += [far_field(params, theta_i, t, p) @ LUMINANCE for params in params_list]
    top = max(float(np.max(x)) for x in panels)
    images = [
        np.repeat(
            np.repeat(
                false_colour(log_normalize(np.append(x.ravel(), top))[:-1].reshape(x.shape)), 6, 0
            ),
            6,
            1,
        )
        for x in panels
    ]
    gap = np.zeros((images[0].shape[0], 4, 3))
    write_png(path, np.concatenate([images[0], gap, images[1], gap, images[2]], axis=1))


def shader_timings(resolution: int, samples: int) -> dict:
    """The same silk yarn with the fitted closure as native nodes and as OSL, rendered
    in one run (median of 3 each): time and the mean absolute pixel difference."""
    import statistics

    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api

    images, times = {}, {}
    for shading in ("svm", "osl"):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        fibercloth_addon.register()
        yarn = api.generate_yarn(
            [api.default_path(3e-3)],
            "silk",
            "disperse_orange_3",
            0.01,
            closure="fitted",
            quality="default",
            shading=shading,
        )
        api.setup_render(
            [yarn],
            resolution=resolution,
            samples=samples,
            elevation_deg=70.0,
            azimuth_deg=-90.0,
            zoom=2.5,
        )
        bpy.context.scene.cycles.shading_system = shading == "osl"
        runs = []
        for _ in range(3):
            start = time.perf_counter()
            images[shading] = render_linear()[..., :3]
            runs.append(time.perf_counter() - start)
        times[shading] = statistics.median(runs)
        fibercloth_addon.unregister()
    difference = float(np.abs(images["svm"] - images["osl"]).mean())
    print(
        f"fitted silk yarn, {resolution}^2 x {samples} spp: nodes {times['svm']:.2f} s, OSL "
        f"{times['osl']:.2f} s, mean |difference| {difference:.4f} "
        f"(mean level {images['svm'].mean():.4f})"
    )
    return {
        "seconds": times,
        "mean_abs_difference": difference,
        "mean_level": float(images["svm"].mean()),
        "resolution": resolution,
        "samples": samples,
    }


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_fit.json")
    parser.add_argument("--quality", default="default", choices=sorted(QUALITIES))
    parser.add_argument("--resolution", type=cli.bounded_int(1, MAX_RESOLUTION), default=200)
    parser.add_argument("--samples", type=cli.bounded_int(1, MAX_SAMPLES), default=16)
    args = parser.parse_args()
    rows = []
    for fiber, section, dye in CASES:
        start = time.perf_counter()
        table, result = fit.fit_fiber(BakeInputs(fiber, dye, 0.01, section, args.quality))
        bake_s = time.perf_counter() - start - (0.0 if result.cache == "hit" else result.seconds)
        slice_picture(
            table, [result.params, result.default], args.output.parent / f"fit_{section}.png"
        )
        row = {
            "fiber": fiber,
            "section": section,
            "dye": dye,
            "bake_seconds": bake_s,
            "bake_cache": table.meta["cache"],
            "fit_error": result.error,
            "default_error": result.default_error,
            "ratio": result.error / result.default_error,
            "psi_floor": result.floor,
            "fit_seconds": result.seconds,
            "evaluations": result.evaluations,
            "fit_cache": result.cache,
            "params": result.params.as_dict(),
        }
        rows.append(row)
        p = result.params
        print(
            f"{section:20s} fit {result.error:.3f}  default {result.default_error:.3f}  "
            f"ratio {row['ratio']:.2f}  psi floor {result.floor:.3f}  "
            f"({result.seconds:.1f} s, {result.evaluations} evals, "
            f"bake {bake_s:.1f} s {table.meta['cache']})  b_m {p.roughness:.3f} "
            f"b_n {p.radial_roughness:.3f} "
            f"tilt {math.degrees(p.tilt_rad):+.2f} deg ior {p.ior:.3f} coat {p.coat:.2f}"
        )
    renders = shader_timings(args.resolution, args.samples)
    result = {
        "machine": cli.machine_facts(),
        "quality": args.quality,
        "rows": rows,
        "renders": renders,
    }
    write_json(args.output, result)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
