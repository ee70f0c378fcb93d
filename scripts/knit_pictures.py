"""Pictures of knits close up: plain jersey's face and back at 60 and 90 tex, and seed
stitch, on the demo's sleeve from its close-up camera (``demo.py --knit``).

    python scripts/knit_pictures.py [--output docs/images] [--resolution 320] [--samples 16]

* ``jersey_face_back_60_90.png``: the wool_jersey_blue preset (5 x 7 /cm) knitted as
  jersey (K: the face) and as reverse jersey (P: the back), 60 tex above, 90 tex below.
* ``jersey_closeup.png``: the preset's own jersey, 60 tex.
* ``seed_stitch_closeup.png``: the same yarn and densities in seed stitch (KP/PK).

Each build uses the camera's level of detail (``representation='auto'``); the build and
render seconds, the level tiles and the knit's densities print as JSON.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # fibercloth_addon and fibercloth_dev

import numpy as np
from demo import KNIT_VIEWS  # noqa: E402

from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_dev import cli_contract as cli

PRESET = "wool_jersey_blue"


def knit_closeup(stitches: str, tex: float, resolution: int, samples: int) -> np.ndarray:
    """The preset knitted in ``stitches`` of ``tex`` yarn on the sleeve, seen from the
    knit demo's close-up camera (linear RGB)."""
    import bpy

    import fibercloth_addon
    from fibercloth_addon.blender import api
    from fibercloth_addon.blender.scene import light_scene, render_linear, set_cycles
    from fibercloth_dev.garment_scene import aim_camera, sleeve

    bpy.ops.wm.read_factory_settings(use_empty=True)
    fibercloth_addon.register()
    cloth = sleeve()
    light_scene(bpy.context.scene)
    aim_camera(*KNIT_VIEWS["_knit_closeup"], 50.0, resolution)
    preset = resolve_preset(PRESET)
    knit = replace(preset.knit, pattern=stitches, tex=tex)
    preset = preset.replace(knit=knit, representation="auto")
    start = time.perf_counter()
    objects = api.weave_onto_mesh(preset, cloth)
    built = time.perf_counter() - start
    cloth.hide_render = True
    set_cycles(bpy.context.scene, resolution, samples)
    start = time.perf_counter()
    picture = render_linear(bpy.context.scene)[..., :3]
    lod = json.loads(objects[0]["fibercloth_lod"])
    row = {"stitches": stitches, "tex": tex, "build_s": built}
    row.update(render_s=time.perf_counter() - start, tiles=lod["tiles"])
    row["densities"] = lod.get("densities")
    print(json.dumps(row), flush=True)
    fibercloth_addon.unregister()
    return picture


def main() -> dict:
    parser = cli.picture_parser("knit_pictures.py", __doc__, ROOT / "docs" / "images", 320)
    args = parser.parse_args()
    from fibercloth_dev.imaging import write_png

    def save(name: str, rows: list) -> str:
        picture = np.concatenate([np.concatenate(row, axis=1) for row in rows], axis=0)
        write_png(args.output / name, np.clip(picture, 0.0, 1.0) ** (1 / 2.2))
        return str(args.output / name)

    size, spp = args.resolution // 2, args.samples
    quarters = [[knit_closeup(s, tex, size, spp) for s in ("K", "P")] for tex in (60.0, 90.0)]
    written = [save("jersey_face_back_60_90.png", quarters)]
    written.append(save("jersey_closeup.png", [[knit_closeup("K", 60.0, args.resolution, spp)]]))
    seed = knit_closeup("KP/PK", 60.0, args.resolution, spp)
    written.append(save("seed_stitch_closeup.png", [[seed]]))
    return {"written": written}


if __name__ == "__main__":
    cli.exit_script(cli.run_script(main))
