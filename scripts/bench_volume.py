"""Structured-volume benchmark: the poster's transmittance experiment, the sub-voxel
scale, voxelization and VDB cost, and Cycles render time against error.

    python scripts/bench_volume.py [--output out/bench_volume.json] [--rays 2000]
                                   [--skip-render]

1. Poster experiment (core, no bpy). For generated yarns of four fiber types (their
   default yarns, 3 mm straight), rays start uniformly in the void of occupied voxels
   and travel along x (the yarn axis), y and z. The fraction unblocked against distance
   from explicit capsule tracing (GT) is compared with Beer-Lambert on the voxel mean,
   the gamma law per voxel chord, the gamma law as Cycles integrates it (sigma_eff at
   the voxel size) and the gamma law with the shader's tensor approximation for the
   direction. Voxels are a quarter of the yarn radius; the sub-voxel scale is one fiber
   diameter (``subvoxels_for``). RMS over 33 distances from 0 to 2 yarn radii.
   Writes out/volume_transmittance.png (rows: yarns; columns: x, y, z; white GT, red
   Beer-Lambert, green gamma) and a table of the RMS error against the sub-voxel scale.
2. Voxelization of >= 1 million fiber segments into a 128^3 grid (median of 3), and
   the size and write time of its VDB (the 8 grids the directional gamma shader reads).
3. Cycles (bpy): a backlit swatch seen whole, as cloth at a distance (silk 3 x 60,
   8 x 8 twill 2/2, black fibers, ~2 fiber diameters per pixel at 128^2) as explicit
   curves and as Beer-Lambert and gamma volumes at several sample counts; the gamma
   volume also as the OSL shader, timed in the same run as the node group.
   Noise = RMS to the same representation at the highest count; error = difference to
   the curves at the highest count. Reports the time ratio at equal noise.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.options import MAX_RESOLUTION
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.textile.yarn import default_yarn, yarn_bundles
from fibercloth_addon.core.volume import transmittance as tr
from fibercloth_addon.core.volume.voxelize import fiber_segments, subvoxels_for, voxelize
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.imaging import line_chart, write_png
from fibercloth_dev.render_helpers import black_material, render_linear, setup_backlit

YARNS = ("silk", "polyester", "cotton", "wool")
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
MODELS = ("beer_lambert", "gamma", "gamma_cycles", "gamma_tensor")
SUBVOXEL_SCALES = (None, 2.0, 1.0, 0.5, 0.25)  # sub-voxel size in fiber diameters; None: k = 1


def yarn_case(fiber: str, length_m: float = 3e-3):
    spec = default_yarn(fiber)
    radius = FIBERS[fiber].radius_m
    path = np.array([[0.0, 0.0, 0.0], [length_m, 0.0, 0.0]])
    segments = fiber_segments(yarn_bundles(path, spec, radius, seed=1))
    return spec, radius, segments


def transmittance_experiment(fiber: str, rays: int, rng: np.random.Generator, subvoxel_scale=1.0):
    """Curves and RMS errors of each model per axis for one yarn."""
    spec, radius, segs = yarn_case(fiber)
    h = spec.yarn_radius_m(radius) / 4.0
    k = 1 if subvoxel_scale is None else max(1, round(h / (subvoxel_scale * 2.0 * radius)))
    d = np.linspace(0.0, 2.0 * spec.yarn_radius_m(radius), 33)
    perpendicular = voxelize(segs, voxel_size_m=h, subvoxels=k)
    out = {
        "voxel_size_um": h * 1e6,
        "subvoxels": k,
        "fiber_diameter_um": 2e6 * radius,
        "segments": segs.count,
        "axes": {},
    }
    for axis, w in AXES.items():
        grid = voxelize(segs, voxel_size_m=h, subvoxels=k, direction=w)
        origins = tr.void_origins(segs, grid, rays, rng)
        truth = tr.explicit_transmittance(tr.first_hits(segs, origins, w, d.max()), d)
        curves = tr.grid_transmittance(grid.sigma_mean, grid.sigma_var, grid, origins, w, d)
        mean_t, var_t = perpendicular.statistics_for(w)
        curves["gamma_tensor"] = tr.grid_transmittance(mean_t, var_t, perpendicular, origins, w, d)[
            "gamma"
        ]
        rms = {m: float(np.sqrt(np.mean((curves[m] - truth) ** 2))) for m in MODELS}
        out["axes"][axis] = {
            "rms": rms,
            "distance_um": (d * 1e6).tolist(),
            "gt": truth.tolist(),
            **{m: curves[m].tolist() for m in MODELS},
        }
    out["mean_rms"] = {
        m: float(np.mean([a["rms"][m] for a in out["axes"].values()])) for m in MODELS
    }
    return out


def plot_experiment(results: dict, path: Path) -> None:
    rows = []
    for fiber in YARNS:
        panels = []
        for axis in AXES:
            a = results[fiber]["axes"][axis]
            x = np.array(a["distance_um"])
            panels.append(
                line_chart(
                    [
                        (x, a["gt"], (1.0, 1.0, 1.0)),
                        (x, a["beer_lambert"], (0.95, 0.25, 0.2)),
                        (x, a["gamma"], (0.3, 0.9, 0.35)),
                    ],
                    (0.0, float(x.max())),
                )
            )
            panels.append(np.zeros((panels[-1].shape[0], 6, 3)))
        rows.append(np.concatenate(panels[:-1], axis=1))
        rows.append(np.zeros((6, rows[-1].shape[1], 3)))
    write_png(path, np.concatenate(rows[:-1], axis=0))


def voxelization_benchmark(out_dir: Path) -> dict:
    """>= 1 M segments into 128^3, and the VDB of the directional gamma shader: a cube
    of 19 layers of 19 parallel silk yarns (3 x 20 fibers), alternately along x and y."""
    spec = default_yarn("silk", fibers_per_ply=20)
    radius = FIBERS["silk"].radius_m
    pitch = 2.0 * spec.yarn_radius_m(radius)
    side = 19 * pitch
    bundles = []
    for layer in range(19):
        for i in range(19):
            a, b = (i + 0.5) * pitch, (layer + 0.5) * pitch
            ends = [[0.0, a, b], [side, a, b]] if layer % 2 == 0 else [[a, 0.0, b], [a, side, b]]
            bundles += yarn_bundles(np.array(ends), spec, radius, seed=layer * 19 + i)
    segs = fiber_segments(bundles)
    h = float(np.max(np.ptp(np.concatenate([segs.start, segs.end]), axis=0))) / 128
    k = subvoxels_for(h, 2.0 * radius)
    times = []
    for _ in range(3):
        start = time.perf_counter()
        grid = voxelize(segs, resolution=128, subvoxels=k)
        times.append(time.perf_counter() - start)
    result = {
        "segments": segs.count,
        "grid_shape": list(grid.shape),
        "occupied_voxels": grid.occupied,
        "voxel_size_um": grid.voxel_size_m * 1e6,
        "subvoxels": k,
        "voxelize_seconds_median": statistics.median(times),
    }
    try:
        from fibercloth_addon.blender import volume  # needs bpy

        start = time.perf_counter()
        path = volume.write_vdb(
            grid, out_dir / "bench_volume.vdb", volume.grids_read("gamma", True)
        )
        result["vdb_write_seconds"] = time.perf_counter() - start
        result["vdb_bytes"] = path.stat().st_size
        result["vdb_grids"] = list(volume.grids_read("gamma", True))
    except ImportError:
        pass
    return result


def render_benchmark(out_dir: Path, resolution: int, warps: int, crop: float) -> dict:
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    yarn = default_yarn("silk", fibers_per_ply=60)
    weave = api.swatch_weave("silk", yarn, warps, warps, "twill_2_2")
    curves = api.build_swatch("silk", None, 0.0, yarn, weave)
    for obj in curves:
        obj.data.materials.clear()
        obj.data.materials.append(black_material())

    def timed(samples: int) -> tuple[np.ndarray, float]:
        bpy.context.scene.cycles.samples = samples
        start = time.perf_counter()
        image = render_linear()[..., 0]
        return image, time.perf_counter() - start

    setup_backlit(curves, resolution=resolution, samples=1, crop=crop)
    curve_runs = {s: timed(s) for s in (1, 2, 4, 8, 16, 32, 64, 256)}
    for obj in curves:
        obj.hide_render = True
    volumes = {}
    for variant, law, directional, shading in (
        ("beer_lambert", "beer_lambert", True, "svm"),
        ("gamma", "gamma", True, "svm"),
        ("gamma_isotropic", "gamma", False, "svm"),
        ("gamma_osl", "gamma", True, "osl"),
    ):
        start = time.perf_counter()
        vol = api.build_swatch_volume(
            "silk",
            None,
            0.0,
            yarn,
            weave,
            law=law,
            albedo=(0, 0, 0),
            anisotropy=0.0,
            directional=directional,
            shading=shading,
            directory=str(out_dir / "volumes"),
            name=f"bench_{variant}",
        )
        build_s = time.perf_counter() - start
        bpy.context.scene.cycles.shading_system = shading == "osl"
        runs = {s: timed(s) for s in (1, 2, 4, 8, 16)}
        volumes[variant] = (vol, build_s, runs, vol["fibercloth_cache"])
        vol.hide_render = True
    reference = curve_runs[256][0]

    def summary(runs: dict) -> dict:
        converged = runs[max(runs)][0]
        return {
            str(s): {
                "seconds": t,
                "noise_rms": float(np.sqrt(np.mean((img - converged) ** 2))),
                "mean": float(img.mean()),
                "error_rms": float(np.sqrt(np.mean((img - reference) ** 2))),
                "error_mean": float(img.mean() - reference.mean()),
            }
            for s, (img, t) in runs.items()
        }

    result = {
        "resolution": resolution,
        "warps": warps,
        "crop": crop,
        "curves": summary(curve_runs),
        "reference_mean": float(reference.mean()),
        "curves_count": sum(len(o.data.curves) for o in curves),
    }
    for variant, (vol, build_s, runs, cache) in volumes.items():
        result[variant] = {
            "build_seconds": build_s,
            "cache": cache,
            "runs": summary(runs),
            "voxel_size_um": vol["fibercloth_voxel_size_m"] * 1e6,
            "subvoxels": vol["fibercloth_subvoxels"],
        }
    for variant in ("gamma", "gamma_isotropic"):
        result[variant]["equal_noise"] = _equal_noise(result, variant, curve_runs)
    fibercloth_addon.unregister()
    return result


def _equal_noise(result: dict, variant: str, curve_runs: dict) -> dict:
    """Time the curves need to reach the volume's noise at 1 sample (log interpolation
    between measured sample counts), against the volume's time."""
    target = result[variant]["runs"]["1"]["noise_rms"]
    samples = [s for s in sorted(curve_runs) if s < 256]
    noise = [result["curves"][str(s)]["noise_rms"] for s in samples]
    seconds = [result["curves"][str(s)]["seconds"] for s in samples]
    if target >= noise[0]:
        curve_time = seconds[0]
    elif target <= noise[-1]:
        curve_time = seconds[-1] * (noise[-1] / max(target, 1e-12)) ** 2  # noise ~ 1/sqrt(time)
    else:
        i = int(np.searchsorted(-np.array(noise), -target))
        f = (np.log(noise[i - 1]) - np.log(target)) / (np.log(noise[i - 1]) - np.log(noise[i]))
        curve_time = float(np.exp((1 - f) * np.log(seconds[i - 1]) + f * np.log(seconds[i])))
    volume_time = result[variant]["runs"]["1"]["seconds"]
    return {
        "noise_rms": target,
        "curves_seconds": curve_time,
        "volume_seconds": volume_time,
        "speedup": curve_time / volume_time,
    }


def run_experiment(rays: int, rng: np.random.Generator, out_dir: Path):
    """Part 1: per-yarn curves and errors, the picture, and the sub-voxel scale table."""
    experiment = {}
    for fiber in YARNS:
        start = time.perf_counter()
        experiment[fiber] = transmittance_experiment(fiber, rays, rng)
        r = experiment[fiber]
        print(
            f"{fiber:10s} h {r['voxel_size_um']:.1f} um, k {r['subvoxels']} "
            f"({time.perf_counter() - start:.1f} s)  RMS to GT per axis x/y/z:"
        )
        for model in MODELS:
            per_axis = " ".join(f"{r['axes'][a]['rms'][model]:.4f}" for a in AXES)
            print(f"    {model:13s} {per_axis}   mean {r['mean_rms'][model]:.4f}")
    average = {m: float(np.mean([experiment[f]["mean_rms"][m] for f in YARNS])) for m in MODELS}
    print(
        "average RMS over yarns and axes:",
        {m: round(v, 4) for m, v in average.items()},
        f"gamma / Beer-Lambert = {average['gamma'] / average['beer_lambert']:.3f}",
    )
    plot_experiment(experiment, out_dir / "volume_transmittance.png")

    scale_table = {}
    for fiber in YARNS:
        scale_table[fiber] = {}
        for scale in SUBVOXEL_SCALES:
            r = transmittance_experiment(fiber, rays // 2, rng, subvoxel_scale=scale)
            key = "none" if scale is None else f"{scale:g}d"
            scale_table[fiber][key] = {"subvoxels": r["subvoxels"], **r["mean_rms"]}
            print(
                f"  sub-voxel {key:5s} {fiber:10s} k {r['subvoxels']:2d}: "
                f"BL {r['mean_rms']['beer_lambert']:.4f} gamma {r['mean_rms']['gamma']:.4f}"
            )

    return experiment, average, scale_table


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_volume.json")
    parser.add_argument("--rays", type=cli.bounded_int(1, 10_000_000), default=2000)
    parser.add_argument("--resolution", type=cli.bounded_int(1, MAX_RESOLUTION), default=128)
    parser.add_argument(
        "--warps", type=cli.bounded_int(1, 64), default=8, help="swatch size (warps = wefts)"
    )
    parser.add_argument(
        "--crop",
        type=cli.bounded_float(0.0, 1.0, low_open=True),
        default=0.9,
        help="camera width / swatch width",
    )
    parser.add_argument("--skip-render", action="store_true")
    parser.add_argument("--only-render", action="store_true")
    args = parser.parse_args()
    out_dir = args.output.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)

    experiment, average, scale_table, voxel = {}, {}, {}, {}
    if not args.only_render:
        experiment, average, scale_table = run_experiment(args.rays, rng, out_dir)
        voxel = voxelization_benchmark(out_dir)
        print(
            f"voxelize {voxel['segments']:,d} segments into {voxel['grid_shape']}: "
            f"{voxel['voxelize_seconds_median']:.2f} s; "
            f"VDB {voxel.get('vdb_bytes', 0) / 2**20:.1f} MiB "
            f"in {voxel.get('vdb_write_seconds', float('nan')):.2f} s"
        )

    render = (
        None
        if args.skip_render
        else render_benchmark(out_dir, args.resolution, args.warps, args.crop)
    )
    if render:
        print(
            f"backlit swatch ({render['curves_count']} curves), "
            f"reference mean {render['reference_mean']:.4f}"
        )
        for name in ("curves",):
            for s, r in render[name].items():
                print(f"  curves {s:>3s} spp: {r['seconds']:.2f} s, noise {r['noise_rms']:.4f}")
        for variant in ("beer_lambert", "gamma", "gamma_isotropic", "gamma_osl"):
            for s, r in render[variant]["runs"].items():
                print(
                    f"  {variant} volume {s:>2s} spp: {r['seconds']:.2f} s, "
                    f"noise {r['noise_rms']:.4f}, mean {r['mean']:.4f} "
                    f"(error {r['error_mean']:+.4f}), RMS error {r['error_rms']:.4f}"
                )
        for variant in ("gamma", "gamma_isotropic"):
            eq = render[variant]["equal_noise"]
            print(
                f"  equal noise {eq['noise_rms']:.4f}: curves {eq['curves_seconds']:.2f} s, "
                f"{variant} volume {eq['volume_seconds']:.2f} s -> {eq['speedup']:.1f}x"
            )

    result = {
        "machine": cli.machine_facts(),
        "experiment": experiment,
        "average_rms": average,
        "subvoxel_scale": scale_table,
        "voxelization": voxel,
        "render": render,
    }
    args.output.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.output} and {out_dir / 'volume_transmittance.png'}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
