"""Pictures of designed cloth: denim close up and far, a gingham piece on a mesh at
three distances, a heathered jersey swatch.

    python scripts/design_pictures.py [--output docs/images] [--resolution 256] [--samples 16]

* ``denim_close_far.png``: the denim preset (3/1 twill, Reactive Blue 19 warp standing
  in for indigo, undyed weft) over a 6 x 6 cm sheet in soft folds, level of detail,
  seen 4 cm and 40 cm from its centre.
* ``gingham_distances.png``: the gingham over the same sheet from 5, 15 and 45 cm.
* ``heather_jersey.png``: the heathered wool jersey preset as a knitted swatch.

Each build uses the scene camera's level of detail (``representation='auto'``); the
build and render seconds and each picture's level tiles print as JSON.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np

from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_dev import cli_contract as cli

SHEET_M = 0.06


def on_sheet(preset_name: str, distance_m: float, resolution: int, samples: int) -> np.ndarray:
    """The preset over a folded sheet seen from ``distance_m`` above-front of its centre
    (linear RGB)."""
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import light_scene, render_linear, set_cycles
    from fibercloth_dev.garment_scene import aim_camera, folded_scarf

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    sheet = folded_scarf(SHEET_M, SHEET_M, 400.0, fold_m=0.004, sag=0.0)
    eye = np.array([0.0, -0.5, 0.85]) * distance_m
    aim_camera(tuple(eye), (0.0, 0.0, 0.0), 50.0, resolution)
    light_scene(bpy.context.scene)
    start = time.perf_counter()
    preset = resolve_preset(preset_name).replace(representation="auto")
    objects = api.weave_onto_mesh(preset, sheet, directory=str(ROOT / "out" / "design_vdb"))
    built = time.perf_counter() - start
    sheet.hide_render = True
    set_cycles(bpy.context.scene, resolution, samples)
    start = time.perf_counter()
    picture = render_linear(bpy.context.scene)[..., :3]
    row = {"preset": preset_name, "distance_m": distance_m, "build_s": built}
    row["render_s"] = time.perf_counter() - start
    row["tiles"] = json.loads(objects[0]["fibercloth_lod"])["tiles"]
    print(json.dumps(row), flush=True)
    fibercloth_addon.unregister()
    return picture


def swatch(preset_name: str, resolution: int, samples: int) -> np.ndarray:
    """The preset's own swatch, framed (linear RGB)."""
    import bpy

    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import render_linear

    bpy.ops.wm.read_factory_settings(use_empty=True)
    objects, _ = api.build(resolve_preset(preset_name))
    api.setup_render(objects, resolution=resolution, samples=samples, elevation_deg=60)
    return render_linear(bpy.context.scene)[..., :3]


def main() -> dict:
    parser = cli.picture_parser("design_pictures.py", __doc__, ROOT / "docs" / "images", 256)
    args = parser.parse_args()
    from fibercloth_dev.imaging import write_png

    size, spp = args.resolution, args.samples

    def save(name: str, pictures: list) -> None:
        row = np.concatenate(pictures, axis=1)
        write_png(args.output / name, np.clip(row, 0.0, 1.0) ** (1 / 2.2))

    save(
        "denim_close_far.png", [on_sheet("cotton_denim_indigo", d, size, spp) for d in (0.04, 0.4)]
    )
    save(
        "gingham_distances.png",
        [on_sheet("cotton_gingham_blue", d, size, spp) for d in (0.05, 0.15, 0.45)],
    )
    save("heather_jersey.png", [swatch("wool_jersey_heather", size, spp)])
    names = ("denim_close_far.png", "gingham_distances.png", "heather_jersey.png")
    return {"written": [str(args.output / n) for n in names]}


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
