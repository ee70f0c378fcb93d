"""Designed cloth on this machine: does level of detail keep a check, and what does a
design cost?

* ``checks``: the gingham preset (8-end blue and white checks, 30 x 28 /cm) over a flat
  7 x 7 cm sheet, seen straight down from 1.1 and 1.5 times the distance where its
  yarns span the policy's ``yarn_px`` pixels - past it, level of detail builds volume
  levels only. Every fiber, level of detail ('auto': the level of one look refined to
  the voxels its checks need, ``LevelPolicy.refined_designs``) and level of detail
  building the finer level itself (``refined_designs=False``), rendered at each
  distance; each check's mean
  colour (its pixels found from the camera and the layout, one yarn trimmed at each
  edge) and CIEDE2000 from every fiber per check, by kind of check (warp look x weft
  look), beside the noise floor (every fiber, another seed).
* ``scarf``: the gingham woven onto a 20 x 60 cm scarf with level of detail from the
  whole-scarf camera (refined, and the finer level) against the same cloth in its
  main look alone: build time and the process's peak memory, each case in its own
  process, cold (an empty cache: tables, closure fits, look fits made) and warm (those
  cached, the VDBs built again).

    python scripts/bench_design.py [--cases checks,scarf] [--resolution 256] [--samples 16]

Writes out/bench_design.json (or --output), and per distance out/design_checks_<d>.png
(every fiber | level of detail | the finer level) and
out/design_checks_<d>.json (every check).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber import colour
from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_dev import cli_contract as cli

OUT = ROOT / "out"
SHEET_M = 0.07
LENS_MM, SENSOR_MM = 50.0, 36.0
DISTANCE_FACTORS = (1.1, 1.5)


def gingham(representation: str, design: bool = True):
    """The bundled gingham (draft tables), or its main look alone."""
    preset = resolve_preset("cotton_gingham_blue").replace(representation=representation)
    return preset if design else preset.replace(warp_sequence=None, weft_sequence=None, looks=())


def switch_distance_m(resolution: int) -> float:
    """Where the gingham's warp spacing spans ``LevelPolicy.yarn_px`` pixels straight down."""
    from fibercloth_addon.core.lod.plan import LevelPolicy

    spacing = gingham("auto").fabric.warp_spacing_m
    pixel_per_m_at_1m = resolution / (SENSOR_MM / LENS_MM)
    return spacing * pixel_per_m_at_1m / LevelPolicy().yarn_px


def render_sheet(
    representation: str, height_m: float, resolution: int, samples: int, seeds, refined=True
):
    """Linear pictures of the sheet from ``height_m`` (one per seed), the build time
    and the level of detail's tiles; ``refined``: ``LevelPolicy.refined_designs``."""
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import light_scene, render_linear, set_cycles
    from fibercloth_addon.core.lod.plan import LevelPolicy
    from fibercloth_dev.garment_scene import aim_camera, folded_scarf

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    sheet = folded_scarf(SHEET_M, SHEET_M, 100.0, fold_m=0.0, sag=0.0)
    aim_camera((0.0, 0.0, height_m), (0.0, 0.0, 0.0), LENS_MM, resolution)
    light_scene(bpy.context.scene)
    start = time.perf_counter()
    objects = api.weave_onto_mesh(
        gingham(representation),
        sheet,
        directory=str(OUT / "design_vdb"),
        policy=LevelPolicy(refined_designs=refined),
    )
    build_s = time.perf_counter() - start
    sheet.hide_render = True
    set_cycles(bpy.context.scene, resolution, samples)
    pictures = []
    for seed in seeds:
        bpy.context.scene.cycles.seed = seed
        pictures.append(render_linear(bpy.context.scene)[..., :3].astype(np.float64))
    lod = objects[0].get("fibercloth_lod")
    fibercloth_addon.unregister()
    return pictures, build_s, json.loads(lod)["tiles"] if lod else None


def check_labels(resolution: int, height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel of the straight-down view, its check's number (-1 where trimmed or
    off the sheet) and per check the looks of its warp and weft ("main" or "blue"):
    each pixel's point on the sheet gives its warp and weft yarn indices (warp i at
    y = -w/2 + (i + 1/2) spacing across the flat sheet, as ``surface_layout`` lays
    them), a check is 8 x 8 of them, and one yarn at each edge of a check is trimmed."""
    preset = gingham("auto")
    fabric = preset.fabric
    centres = (np.arange(resolution) + 0.5) / resolution - 0.5
    extent = SENSOR_MM / LENS_MM * height_m
    x = centres[None, :] * extent  # columns along +x
    y = -centres[:, None] * extent  # the top row is +y (the camera's up)
    warp = np.floor((y + 0.5 * SHEET_M) / fabric.warp_spacing_m).astype(int)
    weft = np.floor((x + 0.5 * SHEET_M) / fabric.weft_spacing_m).astype(int)
    warp, weft = np.broadcast_arrays(warp, weft)
    stripe = preset.warp_sequence.repeat // len(preset.warp_sequence.entries)
    inner = ((warp % stripe) % (stripe - 1) != 0) & ((weft % stripe) % (stripe - 1) != 0)
    on = (warp >= 0) & (weft >= 0) & (warp < SHEET_M / fabric.warp_spacing_m)
    on &= weft < SHEET_M / fabric.weft_spacing_m
    row, column = warp // stripe, weft // stripe
    labels = np.where(inner & on, row * 1000 + column, -1)
    numbers = np.unique(labels[labels >= 0])
    names = np.array(preset.warp_sequence.names())
    looks = np.stack(
        [
            names[preset.warp_sequence.slots(numbers // 1000 * stripe)],
            names[preset.weft_sequence.slots(numbers % 1000 * stripe)],
        ],
        1,
    )
    return np.searchsorted(numbers, labels) * (labels >= 0) - (labels < 0), looks


def check_colours(reference: np.ndarray, pictures: dict, height_m: float) -> list[dict]:
    """Each check's mean colour difference (CIEDE2000) to ``reference`` of every picture."""
    labels, looks = check_labels(reference.shape[0], height_m)
    checks = []
    for number, (warp_look, weft_look) in enumerate(looks):
        mask = labels == number
        mean = reference[mask].mean(axis=0)
        row = {"warp": str(warp_look), "weft": str(weft_look), "pixels": int(mask.sum())}
        row["rgb"] = mean.round(4).tolist()
        for name, picture in pictures.items():
            row[name] = float(colour.rgb_delta_e(mean, picture[mask].mean(axis=0)))
        checks.append(row)
    return checks


def by_kind(checks: list[dict], key: str) -> dict:
    """Median and maximum of ``key`` per kind of check (warp look x weft look) and over all."""
    kinds: dict[str, list[float]] = {"all": []}
    for check in checks:
        kinds.setdefault(f"{check['warp']} x {check['weft']}", []).append(check[key])
        kinds["all"].append(check[key])
    return {k: {"median": float(np.median(v)), "max": float(np.max(v))} for k, v in kinds.items()}


def checks_case(resolution: int, samples: int) -> dict:
    """The checks at each distance (see the module docstring)."""
    from fibercloth_dev.imaging import write_png

    switch = switch_distance_m(resolution)
    rows = []
    for factor in DISTANCE_FACTORS:
        height = factor * switch
        (fibers, again), fibers_s, _ = render_sheet("curves", height, resolution, samples, (0, 1))
        (lod,), lod_s, tiles = render_sheet("auto", height, resolution, samples, (0,))
        (coarse,), coarse_s, coarse_tiles = render_sheet(
            "auto", height, resolution, samples, (0,), refined=False
        )
        pictures = {"lod": lod, "lod_finer_level": coarse, "noise_floor": again}
        checks = check_colours(fibers, pictures, height)
        write_png(
            OUT / f"design_checks_{factor:g}.png",
            np.clip(np.concatenate([fibers, lod, coarse], axis=1), 0, 1) ** (1 / 2.2),
        )
        summary = {key: by_kind(checks, key) for key in pictures}
        rows.append(
            {
                "distance_m": height,
                "distance_over_switch": factor,
                "checks": len(checks),
                "de2000": summary,
                "lod_tiles": tiles,
                "lod_finer_level_tiles": coarse_tiles,
                "fibers_build_s": fibers_s,
                "lod_build_s": lod_s,
                "lod_finer_level_build_s": coarse_s,
            }
        )
        write_json(OUT / f"design_checks_{factor:g}.json", checks)
        print(json.dumps(rows[-1]), flush=True)
    return {"switch_distance_m": switch, "checks": rows}


# Each scarf: (designed, LevelPolicy.refined_designs).
SCARF_CASES = {
    "gingham": (True, True),
    "gingham_finer_level": (True, False),
    "one look": (False, True),
}


def scarf_child(case: str) -> dict:
    """One scarf build (``SCARF_CASES``) in this process: time and peak memory."""
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import light_scene
    from fibercloth_addon.core.lod.plan import LevelPolicy
    from fibercloth_dev.garment_scene import aim_camera, folded_scarf

    design, refined = SCARF_CASES[case]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    scarf = folded_scarf(0.2, 0.6)
    aim_camera((0.3, -0.75, 0.5), (0.0, 0.0, 0.0), 50.0, 512)
    light_scene(bpy.context.scene)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        objects = api.weave_onto_mesh(
            gingham("auto", design),
            scarf,
            directory=folder,
            policy=LevelPolicy(refined_designs=refined),
        )
        build_s = time.perf_counter() - start
    return {
        "case": case,
        "design": design,
        "objects": len(objects),
        "build_s": build_s,
        "peak_rss_gb": peak_rss_gb(),
        "tiles": json.loads(objects[0]["fibercloth_lod"])["tiles"],
    }


def peak_rss_gb() -> float:
    """This process's peak resident memory since it started its program (VmHWM: the
    rusage maximum would carry over the parent's peak across fork and exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024**2
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def scarf_case() -> dict:
    """Each scarf (``SCARF_CASES``), cold then warm, each build its own process."""
    rows = []
    for case in SCARF_CASES:
        with tempfile.TemporaryDirectory() as cache:
            for state in ("cold", "warm"):
                command = [sys.executable, __file__, "--case", f"scarf:{case}"]
                done = subprocess.run(
                    command,
                    capture_output=True,
                    text=True,
                    env={**os.environ, "FIBERCLOTH_CACHE": cache},
                )
                lines = [x for x in done.stdout.splitlines() if x.startswith("CASE ")]
                if done.returncode or not lines:
                    raise RuntimeError(f"scarf case failed: {done.stderr[-800:]}")
                rows.append({"cache": state, **json.loads(lines[-1][5:])})
                print(json.dumps(rows[-1]), flush=True)

    def ratio(case: str, state: str, key: str) -> float:
        pick = {r["case"]: r[key] for r in rows if r["cache"] == state}
        return pick[case] / pick["one look"]

    return {
        "scarf_builds": rows,
        **{
            f"scarf_{case}_over_one_look": {
                state: {key: ratio(case, state, key) for key in ("build_s", "peak_rss_gb")}
                for state in ("cold", "warm")
            }
            for case in ("gingham", "gingham_finer_level")
        },
    }


def main() -> dict:
    parser = cli.ScriptParser(prog="bench_design.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--cases", type=cli.name_list(["checks", "scarf"]), default=["checks", "scarf"]
    )
    parser.add_argument("--resolution", type=cli.bounded_int(64, 2048), default=256)
    parser.add_argument("--samples", type=cli.bounded_int(1, 4096), default=16)
    parser.add_argument("--output", type=Path, default=OUT / "bench_design.json")
    parser.add_argument("--case", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        print("CASE " + json.dumps(scarf_child(args.case.split(":", 1)[1])))
        return None
    result = {"machine": cli.machine_facts(), "resolution": args.resolution}
    result["samples"] = args.samples
    if "checks" in args.cases:
        result.update(checks_case(args.resolution, args.samples))
    if "scarf" in args.cases:
        result.update(scarf_case())
    write_json(args.output, result)
    return result


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
