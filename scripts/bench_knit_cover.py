"""Cover of relaxed jersey at normal incidence: for plain wool jersey at three gauges,
the light a flat patch passes straight through its fibers (explicit rays against every
fiber capsule, as the level match traces them: ``level_match.fibers_transmittance``)
beside the cover its yarns give (the fraction of the same rays whose line passes within
a course's section in projection: ``knit.yarn_reaches``, bulky where free, narrowed on
the side where pressed) and the light the yarns would pass were their fibers laid at
random in those sections (Poisson, ``yarn_bands``): the yarn's own openness is the
difference between the first two, and its fibers' arrangement what is left beside the
third. Rays fall on the central 2 x 2 stitches of a 6 x 6 patch, stratified; core only.

    python scripts/bench_knit_cover.py [--rays 16384] [--output out/bench_knit_cover.json]
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.lod.knit_garment import fibers_per_ply
from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_addon.core.textile.knit import (
    Knit,
    knit_bundles,
    knit_densities,
    knit_paths,
    yarn_reaches,
)
from fibercloth_addon.core.textile.paths import fabric_frames
from fibercloth_addon.core.volume.level_match import fibers_transmittance
from fibercloth_addon.core.volume.voxelize import fiber_segments
from fibercloth_dev import cli_contract as cli

PATCH, CENTRE = 6, 2  # stitches of the patch, and of its centre the rays fall on
GAUGES = {  # name: (wales/cm, courses/cm, tex)
    "fine, 25 tex 8 x 11 /cm": (8.0, 11.0, 25.0),
    "the preset's, 60 tex 5 x 7 /cm": (5.0, 7.0, 60.0),
    "bulky, 120 tex at Munden K 1.2": (3.8 / 0.9129, 5.0 / 0.9129, 120.0),
}


def ray_origins(knit: Knit, rays: int, seed: int = 7) -> np.ndarray:
    """``rays`` points (x, y) stratified over the patch's central stitches (m)."""
    side = int(math.sqrt(rays))
    w, c = knit.wale_spacing_m, knit.course_spacing_m
    low = (PATCH - CENTRE) / 2
    cells = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)
    jitter = np.random.default_rng(seed).random(cells.shape)
    unit = (cells + jitter) / side
    return np.stack([(low + CENTRE * unit[:, 0]) * w, (low + CENTRE * unit[:, 1]) * c], 1)


def yarn_bands(
    paths: list[np.ndarray], points: np.ndarray, reaches, projected_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per point of ``points`` (N, 2): whether a yarn's section covers it in xy (within
    half its width of its middle, ``reaches``: the knit's ``yarn_reaches``, each
    centreline point's reach to either side), and the optical depth its yarns' fibers
    would have there if they lay at random in their sections (Poisson): a yarn of
    fibers whose widths sum to ``projected_m`` (N_f d_f) spread over a section W wide
    has tau = (4 / pi) (N_f d_f / W) sqrt(1 - xi^2) at xi half-widths from its middle
    (the chord of the elliptical section times the fibers met per length, 4 phi / (pi
    d_f), phi = N_f pi d_f^2 / (pi W d): the mean over the section is N_f d_f / W), summed
    over the yarns whose sections cover the point (each yarn's nearest segment)."""
    covered = np.zeros(len(points), bool)
    depth = np.zeros(len(points))
    for path in paths:
        reach = reaches(path)
        middle = (path + 0.5 * (reach[:, 1] - reach[:, 0])[:, None] * fabric_frames(path)[2])[:, :2]
        a, b = middle[:-1], middle[1:]
        width = 0.5 * (reach[:-1].sum(axis=1) + reach[1:].sum(axis=1))
        ab = b - a
        for start in range(0, len(points), 2048):
            q = points[start : start + 2048, None, :]
            t = np.clip(np.einsum("pnk,nk->pn", q - a, ab) / np.einsum("nk,nk->n", ab, ab), 0, 1)
            distance = np.linalg.norm(q - (a + t[..., None] * ab), axis=2)
            xi = 2.0 * distance / width  # in half-widths, per segment
            nearest = np.argmin(xi, axis=1)
            xi_near = xi[np.arange(len(xi)), nearest]
            inside = xi_near < 1.0
            covered[start : start + 2048] |= inside
            tau = (
                4.0
                / math.pi
                * projected_m
                / width[nearest]
                * np.sqrt(np.maximum(1 - xi_near**2, 0))
            )
            depth[start : start + 2048] += np.where(inside, tau, 0.0)
    return covered, depth


def gauge_row(name: str, knit: Knit, yarn, rays: int) -> dict:
    start = time.perf_counter()
    paths, shape = knit_paths(knit, "wool", PATCH, PATCH)
    segments = fiber_segments(knit_bundles(knit, "wool", yarn, paths))
    points = ray_origins(knit, rays)
    above = shape.thickness_m + 4 * shape.diameter_m
    origins = np.concatenate([points, np.full((len(points), 1), above)], axis=1)
    passed, error = fibers_transmittance(
        segments, [origins], np.array([[0.0, 0.0, -1.0]]), 2.0 * above
    )
    wool = get_fiber("wool")
    count = yarn.plies * fibers_per_ply(knit, wool, yarn)
    projected = count * 2.0 * wool.radius_m
    covered, depth = yarn_bands(paths, points, yarn_reaches(knit, shape), projected)
    cover = float(covered.mean())
    return {
        "gauge": name,
        **knit_densities(knit, shape),
        "yarn_diameter_mm": 1e3 * shape.diameter_m,
        "rays": len(points),
        "fibers_pass": passed,
        "fibers_pass_stderr": error,
        "yarn_cover": cover,
        "yarns_pass": 1.0 - cover,
        "light_through_the_yarns": passed - (1.0 - cover),
        "fibers_per_yarn": count,
        "random_fibers_pass": float(np.mean(np.exp(-depth))),
        "random_depth_in_sections": float(depth[covered].mean()),
        "seconds": time.perf_counter() - start,
    }


def main() -> dict:
    parser = cli.ScriptParser(prog="bench_knit_cover.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--rays", type=cli.bounded_int(256, 1 << 20), default=16384)
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench_knit_cover.json")
    args = parser.parse_args()
    yarn = resolve_preset("wool_jersey_blue").yarn
    rows = []
    for name, (wales, courses, tex) in GAUGES.items():
        rows.append(gauge_row(name, Knit("stockinette", wales, courses, tex), yarn, args.rays))
        print(rows[-1], flush=True)
    result = {"machine": cli.machine_facts(), "gauges": rows}
    write_json(args.output, result)
    return result


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
