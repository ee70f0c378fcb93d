"""Pictures of traced BCSDFs like the poster's: outgoing-field slices in log false colour.

    python scripts/bcsdf_pictures.py [--output-dir out] [--rays 200000]

out/bcsdf_fibers.png   one column per cross-section (polyester round, polyester
                       trilobal, silk triangular, silk flat, cotton bean, cotton
                       mercerized, wool), softly dyed (Disperse Orange 3, 0.1 %); rows:
                       theta_i = 0, 45, 80 deg at psi = 0, then the same at psi = 90.
out/bcsdf_dos.png      silk (triangular) with Disperse Orange 3, lit from
                       (theta_i, phi_i) = (45, 0) deg, columns 0.1 %, 1 %, 4 %: colour
                       is the RGB hue, brightness the log of the luminance.
Each panel: phi_o from -180 (left) to 180 deg (right), sin(theta_o) from 1 (top) to
-1 (bottom); 4 decades of log range, brightest bin white.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.fiber.crosssection import get_cross_section
from fibercloth_addon.core.fiber.dyes import depth_of_shade_percent
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.optics.baking import optics_for
from fibercloth_addon.core.optics.quality import MAX_RAYS_PER_INCIDENCE, Quality
from fibercloth_addon.core.optics.table_trace import trace_incidences
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.imaging import false_colour, log_normalize, write_png

COLUMNS = [
    ("polyester", "polyester_round"),
    ("polyester", "polyester_trilobal"),
    ("silk", "silk_triangular"),
    ("silk", "silk_flat"),
    ("cotton", "cotton_bean"),
    ("cotton_mercerized", "cotton_mercerized"),
    ("wool", "wool"),
]
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec.709 Y


def upscale(image: np.ndarray, k: int) -> np.ndarray:
    return np.repeat(np.repeat(image, k, axis=0), k, axis=1)


def panel(values: np.ndarray, k: int) -> np.ndarray:
    """(n_theta_o, n_phi_o, 3) -> false-colour panel, sin(theta_o) = 1 at the top."""
    y = values @ LUMINANCE
    return upscale(false_colour(log_normalize(y))[::-1], k)


def colour_panel(values: np.ndarray, k: int) -> np.ndarray:
    """Hue from RGB, brightness from log luminance (for dye saturation)."""
    y = values @ LUMINANCE
    brightness = log_normalize(y)
    hue = values / np.maximum(values.max(axis=-1, keepdims=True), 1e-30)
    return upscale((hue * brightness[..., None])[::-1], k)


def grid(panels: list[list[np.ndarray]], gap: int = 4) -> np.ndarray:
    h, w, _ = panels[0][0].shape
    rows, cols = len(panels), len(panels[0])
    out = np.full((rows * h + (rows + 1) * gap, cols * w + (cols + 1) * gap, 3), 0.35)
    for r, row in enumerate(panels):
        for c, image in enumerate(row):
            y, x = gap + r * (h + gap), gap + c * (w + gap)
            out[y : y + h, x : x + w] = image
    return out


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=ROOT / "out")
    parser.add_argument(
        "--rays", type=cli.bounded_int(100, MAX_RAYS_PER_INCIDENCE), default=200_000
    )
    args = parser.parse_args()
    quality = Quality(48, 96, 1, args.rays)
    thetas = np.radians([0.0, 45.0, 80.0])
    psis = np.radians([0.0, 90.0])
    start = time.perf_counter()
    columns = []
    for fiber, section_name in COLUMNS:
        section = get_cross_section(section_name)
        optics = optics_for(FIBERS[fiber], "disperse_orange_3", 0.001, section)
        table = trace_incidences(section, optics, quality, thetas, psis)
        columns.append([panel(table.values[i, j], 2) for j in range(2) for i in range(3)])
        print(
            f"  {section_name:20s} albedo (RGB, mean over slices) "
            f"{np.round(table.albedo.mean(axis=(0, 1)), 3)}"
        )
    rows = [[col[r] for col in columns] for r in range(6)]
    path = write_png(args.output_dir / "bcsdf_fibers.png", grid(rows))
    print(f"wrote {path} ({time.perf_counter() - start:.1f} s)")

    silk = get_cross_section("silk_triangular")
    dos_panels = []
    for zeta in (0.001, 0.01, 0.04):
        optics = optics_for(FIBERS["silk"], "disperse_orange_3", zeta, silk)
        table = trace_incidences(silk, optics, quality, np.radians([45.0]), np.zeros(1))
        mu = np.array(optics.mu_a) / (FIBERS["silk"].diameter_um * 1e-3)
        print(
            f"  silk DoS {depth_of_shade_percent(zeta):4.1f} %: mu_a RGB {np.round(mu, 2)} 1/mm, "
            "albedo by order R/TT/TRT/more "
            f"{np.round(table.albedo_orders[:, 0, 0].mean(axis=1), 3)}"
        )
        dos_panels.append(colour_panel(table.values[0, 0], 3))
    path = write_png(args.output_dir / "bcsdf_dos.png", grid([dos_panels]))
    print(f"wrote {path}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
