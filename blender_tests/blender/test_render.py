"""A tiny real Cycles render of the first slice."""

import numpy as np

from fibercloth_addon.blender import api
from fibercloth_addon.core.yarn import YarnSpec

from render_helpers import render_pixels

YARN = YarnSpec(plies=2, fibers_per_ply=12)


def swatch_image(bpy, tmp_path, dye, name):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    objects = api.build_swatch("silk", dye, 0.03, YARN, api.swatch_weave("silk", YARN, 2, 2))
    api.setup_render(objects, resolution=48, samples=8)
    return render_pixels(bpy, tmp_path / f"{name}.png")


def test_render_is_neither_black_nor_uniform_and_dye_absorbs_blue(blender, tmp_path):
    bpy = blender
    dyed = swatch_image(bpy, tmp_path, "disperse_orange_3", "dyed")
    rgb = dyed[..., :3]
    assert rgb.max() > 0.2, "render is black"
    assert rgb.std() > 0.02, "render is uniform"
    undyed = swatch_image(bpy, tmp_path, None, "undyed")
    # Fiber pixels: brighter than the background, which is the corner colour.
    background = undyed[0, 0, :3]
    mask = np.linalg.norm(undyed[..., :3] - background, axis=-1) > 0.1
    assert mask.mean() > 0.05

    def blue_over_red(img):
        return img[..., 2][mask].mean() / img[..., 0][mask].mean()

    # Disperse Orange 3 absorbs at 443 nm: the dyed fibers lose blue relative to red.
    assert blue_over_red(dyed) < 0.8 * blue_over_red(undyed)
