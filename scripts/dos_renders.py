"""Renders of one silk yarn with the fitted shader at three depths of shade.

    python scripts/dos_renders.py [--output out/dos_fitted.png] [--quality draft]

Silk (default yarn, 3 x 90), Disperse Orange 3 at 0.1 %, 1 % and 4 %, each with the
Chiang closure fitted to its own baked table; 200 x 200 at 32 spp, side by side.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.base.options import MAX_RESOLUTION, MAX_SAMPLES
from fibercloth_addon.core.fiber.dyes import depth_of_shade_percent
from fibercloth_addon.core.optics.quality import QUALITIES
from fibercloth_dev import cli_contract as cli
from fibercloth_dev.render_helpers import render_linear


def main() -> None:
    parser = cli.ScriptParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "dos_fitted.png")
    parser.add_argument("--quality", default="draft", choices=sorted(QUALITIES))
    parser.add_argument("--resolution", type=cli.bounded_int(1, MAX_RESOLUTION), default=200)
    parser.add_argument("--samples", type=cli.bounded_int(1, MAX_SAMPLES), default=32)
    args = parser.parse_args()
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_dev.imaging import write_png

    panels = []
    for dos in (0.001, 0.01, 0.04):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        fibercloth_addon.register()
        start = time.perf_counter()
        yarn = api.generate_yarn(
            [api.default_path(3e-3)],
            "silk",
            "disperse_orange_3",
            dos,
            closure="fitted",
            quality=args.quality,
        )
        material = yarn.data.materials[0]
        api.setup_render(
            [yarn],
            resolution=args.resolution,
            samples=args.samples,
            elevation_deg=70.0,
            azimuth_deg=-90.0,
            zoom=2.5,
        )
        pixels = render_linear()[..., :3]
        bpy.context.scene.view_settings.view_transform = "Standard"
        panels.append(np.clip(pixels, 0, 1) ** (1 / 2.2))
        print(
            f"DoS {depth_of_shade_percent(dos):g} %: "
            f"fit error {material['fibercloth_fit_error']:.3f} "
            f"(physical {material['fibercloth_default_error']:.3f}), absorption "
            f"{np.round(material['fibercloth_fit']['absorption'], 3).tolist()} per radius, "
            f"{time.perf_counter() - start:.1f} s"
        )
        fibercloth_addon.unregister()
    gap = np.zeros((panels[0].shape[0], 4, 3))
    write_png(args.output, np.concatenate([panels[0], gap, panels[1], gap, panels[2]], axis=1))
    print(f"wrote {args.output}")


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
