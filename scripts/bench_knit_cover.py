"""Cover of relaxed jersey at normal incidence: for plain wool jersey at three gauges,
the light a flat patch passes straight through its fibers (explicit rays against every
fiber capsule, as the level match traces them: ``level_match.fibers_transmittance``)
beside the cover its yarns give (the fraction of the same rays whose line passes within
a course's section in projection: ``knit.yarn_reaches``, bulky where free, narrowed on
the side where pressed): the yarn's own
openness (fibers at the knit's packing) is the difference. Rays fall on the central
2 x 2 stitches of a 6 x 6 patch, stratified; core only.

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


def yarn_cover(paths: list[np.ndarray], points: np.ndarray, reaches) -> float:
    """Fraction of ``points`` (N, 2) covered in xy by a yarn's section: within half its
    width of its middle (``reaches``: the knit's ``yarn_reaches``, each centreline
    point's reach to either side), segment by segment."""
    bands = []
    for path in paths:
        reach = reaches(path)
        middle = path + 0.5 * (reach[:, 1] - reach[:, 0])[:, None] * fabric_frames(path)[2]
        bands.append((middle[:, :2], 0.5 * reach.sum(axis=1)))
    a = np.concatenate([m[:-1] for m, _ in bands])
    b = np.concatenate([m[1:] for m, _ in bands])
    half = np.concatenate([0.5 * (h[:-1] + h[1:]) for _, h in bands])
    covered = np.zeros(len(points), bool)
    for start in range(0, len(points), 1024):
        q = points[start : start + 1024, None, :]
        ab = b - a
        t = np.clip(np.einsum("pnk,nk->pn", q - a, ab) / np.einsum("nk,nk->n", ab, ab), 0, 1)
        distance = np.linalg.norm(q - (a + t[..., None] * ab), axis=2)
        covered[start : start + 1024] = (distance <= half).any(axis=1)
    return float(covered.mean())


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
    cover = yarn_cover(paths, points, yarn_reaches(knit, shape))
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
