"""Tracer benchmark: path segments per second, and bake time against error per fiber.

    python scripts/bench_tracer.py [--output out/bench_tracer.json] [--fibers silk,wool]

1. Throughput: a trilobal profile with 64 and with 256 spline segments, IOR 1.55,
   absorbing (mu_a = 0.5, 1, 2 per diameter), smooth, over 12 incidences, with one and
   with two processes. "Segments" are boundary-to-boundary path segments (one
   intersection query each). Where Mitsuba 3 and LLVM 19 are installed, the same
   fiber traced by Mitsuba (``fibercloth_dev.mitsuba_tracer``: the outline as a prism
   of 4 edges per spline segment) on one and two threads, alternated with ours.
2. Time against error: for each fiber (its default profile, the poster's pale orange
   dye, 0.1 %), tables at four ray budgets against a reference with 16x the largest.
   Error = relative L1 over the sphere, sum |S - S_ref| cos(theta_o) dw / sum S_ref
   cos(theta_o) dw, averaged over a stratified subset of the incidence nodes (every
   third theta_i; first and middle psi), where the reference is traced; the time is
   that of the full bake (all nodes the profile needs) at that budget, two processes.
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

from fibercloth_addon.core.base.errors import WorkError
from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber.crosssection import get_cross_section, trilobal_profile
from fibercloth_addon.core.fiber.fibers import FIBERS, own_cross_section
from fibercloth_addon.core.optics.baking import optics_for
from fibercloth_addon.core.optics.quality import (
    MAX_RAYS_PER_INCIDENCE,
    QUALITIES,
    Quality,
    incidence_nodes,
    quality_for,
)
from fibercloth_addon.core.optics.table_trace import trace_incidences, trace_table
from fibercloth_addon.core.optics.tables import Table
from fibercloth_addon.core.optics.tracer import Optics, line_grid
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.mitsuba_tracer import trace_throughput
from fibercloth_dev.reference.geometry import use_llvm19


def _mitsuba_available() -> bool:
    try:
        use_llvm19()
        import mitsuba  # noqa: F401
    except (ImportError, WorkError) as error:
        print(f"  (no Mitsuba yardstick: {error})")
        return False
    return True


def throughput(repeats: int) -> list[dict]:
    """Our tracer and, where installed, Mitsuba 3 on the same profile and incidences,
    alternated repeat by repeat (one process or thread, then two)."""
    rows = []
    optics = Optics(1.55, 1.55, 0.0, (0.5, 1.0, 2.0))
    quality = Quality(8, 32, 7, 100_000)  # 4 theta_i x 3 psi nodes
    mitsuba = _mitsuba_available()
    for segments in (64, 256):
        section = trilobal_profile(segments)
        grid = line_grid(section)
        theta, psi = incidence_nodes(section, quality)
        incidences = [(float(t), float(p)) for t in theta for p in psi]
        for workers in (1, 2):
            rates, theirs = [], []
            for _ in range(repeats):
                start = time.perf_counter()
                table = trace_table(section, optics, quality, workers=workers)
                rates.append(table.meta["stats"]["segments"] / (time.perf_counter() - start))
                if mitsuba:
                    run = trace_throughput(
                        section, optics, incidences, quality.rays_per_incidence, workers
                    )
                    theirs.append(run.segments_per_s)
            row = {
                "profile_segments": segments,
                "workers": workers,
                "segments_per_s_median": statistics.median(rates),
                "segments_per_s_all": rates,
                "candidates_per_cell_mean": grid.mean_candidates,
            }
            line = f"{statistics.median(rates) / 1e6:5.2f} M segments/s"
            if theirs:
                row["mitsuba_segments_per_s_median"] = statistics.median(theirs)
                row["mitsuba_segments_per_s_all"] = theirs
                ratio = statistics.median(rates) / statistics.median(theirs)
                line += f", Mitsuba 3 {statistics.median(theirs) / 1e6:5.2f} M/s ({ratio:.2f}x)"
            rows.append(row)
            print(
                f"  {segments:4d}-segment profile, {workers} process(es): {line} "
                f"(median of {repeats})"
            )
    return rows


def _subset(theta: np.ndarray, psi: np.ndarray) -> list[tuple[int, int]]:
    psi_idx = sorted({0, len(psi) // 2})
    return [(i, j) for i in range(1, len(theta), 3) for j in psi_idx]


def _relative_l1(values: np.ndarray, reference: np.ndarray, table: Table) -> float:
    """sum |S - S_ref| cos(theta_o) / sum S_ref cos(theta_o) over one incidence's bins."""
    theta_o, _ = table.exit_bin_centres()
    w = np.cos(theta_o)[:, None, None]
    return float(np.sum(np.abs(values - reference) * w) / np.sum(reference * w))


def time_error(fiber: str, budgets: list[int]) -> dict:
    spec = FIBERS[fiber]
    resolution = quality_for("default", spec)
    section = get_cross_section(own_cross_section(fiber))
    optics = optics_for(spec, "disperse_orange_3", 0.001, section)
    theta, psi = incidence_nodes(section, resolution)
    nodes = _subset(theta, psi)
    ref_quality = replace(resolution, rays_per_incidence=16 * max(budgets))
    start = time.perf_counter()
    reference = {
        (i, j): trace_incidences(
            section, optics, ref_quality, theta[[i]], psi[[j]], seed=10_000 + k
        )
        for k, (i, j) in enumerate(nodes)
    }
    ref_seconds = time.perf_counter() - start
    rows = []
    for rays in budgets:
        table = trace_table(
            section, optics, replace(resolution, rays_per_incidence=rays), seed=rays
        )
        error = statistics.mean(
            _relative_l1(table.values[i, j], reference[(i, j)].values[0, 0], table)
            for i, j in nodes
        )
        seconds = table.meta["bake_seconds"]
        rows.append(
            {
                "rays_per_incidence": rays,
                "bake_seconds": seconds,
                "relative_l1": error,
                "segments": table.meta["stats"]["segments"],
            }
        )
        print(
            f"  {fiber:18s} {rays:>9,d} rays/incidence: {seconds:6.1f} s, "
            f"relative L1 {100 * error:5.2f} %"
        )
    return {
        "fiber": fiber,
        "section": section.name,
        "incidences": len(theta) * len(psi),
        "exit_bins": [resolution.n_theta_o, resolution.n_phi_o],
        "error_nodes": len(nodes),
        "reference_rays_per_incidence": ref_quality.rays_per_incidence,
        "reference_seconds": ref_seconds,
        "curve": rows,
    }


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_tracer.json")
    parser.add_argument("--fibers", type=cli.name_list(FIBERS), default=list(FIBERS))
    parser.add_argument(
        "--budgets",
        type=cli.int_list(100, MAX_RAYS_PER_INCIDENCE),
        default=[27500, 55000, 110000, 220000],
    )
    parser.add_argument(
        "--repeats", type=cli.bounded_int(0, 100), default=3, help="throughput repeats (0: skip)"
    )
    args = parser.parse_args()
    budgets = args.budgets
    default = QUALITIES["default"]
    print("throughput")
    rows = throughput(args.repeats) if args.repeats > 0 else []
    print("time against error (default quality; exit bins per fiber in the JSON)")
    curves = [time_error(f, budgets) for f in args.fibers]
    result = {
        "machine": cli.machine_facts(),
        "throughput": rows,
        "time_error": curves,
        "default_quality": default.__dict__,
    }
    write_json(args.output, result)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
