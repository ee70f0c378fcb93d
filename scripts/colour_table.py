"""Colour through many fibers: CIEDE2000 between the RGB absorption model and the
spectral truth, every dye at 0.1 / 1 / 4 % depth of shade, over n = 1, 3, 10, 30 mean
chords; and the gamut floor (the closest colour any non-negative linear Rec.709
transmittance can show, which no RGB renderer can beat).

    python scripts/colour_table.py [--output out/colour_table.json]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.optimize import nelder_mead
from fibercloth_addon.core.base.storage import write_json
from fibercloth_addon.core.fiber import colour
from fibercloth_addon.core.fiber.dyes import DYES, absorption_coefficient, depth_of_shade_percent
from fibercloth_dev.cli_contract import ScriptParser, exit_script, run_script

COUNTS = np.array([1.0, 3.0, 10.0, 30.0])
FIBER_FOR_CLASS = {"reactive": "cotton", "disperse": "silk"}


def gamut_floor(target_lab: np.ndarray) -> float:
    """Smallest Delta E from ``target_lab`` to any colour exp(x) in linear Rec.709."""

    def distance(x: np.ndarray) -> float:
        lab = colour.xyz_to_lab(colour.rgb_to_xyz(np.exp(x)))
        return float(colour.ciede2000(lab, target_lab))

    starts = ([-1.0, -1.0, -1.0], [-4.0, -1.0, -4.0], [-1.0, -4.0, -6.0], [-6.0, -4.0, -1.0])
    return min(
        nelder_mead(distance, np.array(s), step=1.0, max_evaluations=800, tolerance=1e-9)[1]
        for s in starts
    )


def row(dye: str, dos: float) -> dict:
    fiber = FIBER_FOR_CLASS[DYES[dye].dye_class]
    a = absorption_coefficient(dye, dos, fiber)
    length = a.rgb_path_length_m
    truth = colour.spectral_truth_lab(a.spectral, length, COUNTS)
    visible = truth[:, 0] > 116.0 * np.cbrt(colour.VISIBLE_Y) - 16.0
    one_chord = colour.spectral_absorption_to_rgb(a.spectral, length)
    errors = {
        name: colour.ciede2000(colour.rgb_model_lab(mu, length, COUNTS), truth)
        for name, mu in (("one_chord", one_chord), ("many_chords", a.rgb))
    }
    floor = np.array([gamut_floor(t) for t in truth])

    def keep(e):
        return [round(float(x), 2) if v else None for x, v in zip(e, visible, strict=True)]

    return {
        "dye": dye,
        "fiber": fiber,
        "dos_percent": depth_of_shade_percent(dos),
        "chords": COUNTS.tolist(),
        "one_chord": keep(errors["one_chord"]),
        "many_chords": keep(errors["many_chords"]),
        "gamut_floor": keep(floor),
        "mu_rgb_per_mm": (a.rgb * 1e-3).round(3).tolist(),
    }


def main() -> dict:
    parser = ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "colour_table.json")
    args = parser.parse_args()
    start = time.perf_counter()
    rows = [row(dye, dos) for dye in DYES for dos in (0.001, 0.01, 0.04)]

    def fmt(values):
        return " / ".join("-" if v is None else f"{v:.1f}" for v in values)

    print("| dye (fiber) | DoS | one-chord RGB | many-chord RGB | gamut floor |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['dye']} ({r['fiber']}) | {r['dos_percent']:g} % | {fmt(r['one_chord'])} | "
            f"{fmt(r['many_chords'])} | {fmt(r['gamut_floor'])} |"
        )
    write_json(args.output, {"rows": rows, "seconds": time.perf_counter() - start})
    print(f"wrote {args.output}")


if __name__ == "__main__":
    exit_script(run_script(main))
