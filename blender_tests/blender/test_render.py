"""A tiny real Cycles render of the first slice."""

import numpy as np

from fibercloth_addon.blender import api
from fibercloth_addon.core.textile.yarn import YarnSpec
from fibercloth_dev.render_helpers import render_pixels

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


def test_pixels_read_top_row_first(blender, tmp_path):
    """An emitting square above the camera's axis (world +y, the camera's up) is in
    the first rows of the pixels, rendered to an EXR and read back, and as a PNG."""
    bpy = blender
    from fibercloth_addon.blender.scene import set_cycles
    from fibercloth_dev.render_helpers import emission_material, render_linear

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera  # at the origin looking down -z, up +y
    mesh = bpy.data.meshes.new("Upper")
    mesh.from_pydata([(-1, 0.05, -1), (1, 0.05, -1), (1, 1, -1), (-1, 1, -1)], [], [(0, 1, 2, 3)])
    mesh.materials.append(emission_material("FC Glow", 5.0))
    scene.collection.objects.link(bpy.data.objects.new("Upper", mesh))
    set_cycles(scene, 16, 1)
    for pixels in (render_linear(), render_pixels(bpy, tmp_path / "upper.png")):
        rows = pixels[..., :3].mean(axis=(1, 2))
        assert rows[:6].min() > 0.5 and rows[-6:].max() < 0.05, rows


def test_pictures_stop_at_a_noise_threshold_and_are_denoised(blender):
    """Measurements take every sample undenoised (``setup_render``'s defaults: Cycles'
    own would stop pixels at 0.01 and denoise); asked for, adaptive sampling is on at
    the threshold and OpenImageDenoise runs in this bpy build: at 4 spp the denoised
    64^2 swatch is nearer a 128 spp render than the noisy one (the same samples: a
    denoiser that did not run would leave them equal), and bad settings are refused
    by name."""
    import pytest

    from fibercloth_addon.blender.scene import render_linear
    from fibercloth_addon.core.base.errors import InputError

    bpy = blender
    scene = bpy.context.scene
    objects = api.build_swatch(
        "silk", "disperse_orange_3", 0.03, YARN, api.swatch_weave("silk", YARN, 2, 2)
    )
    images = {}
    for name, samples, threshold, denoise in (
        ("reference", 128, 0.0, False),
        ("noisy", 4, 0.0, False),
        ("denoised", 4, 0.0, True),
    ):
        api.setup_render(objects, 64, samples, noise_threshold=threshold, denoise=denoise)
        assert not scene.cycles.use_adaptive_sampling and scene.cycles.use_denoising == denoise
        images[name] = render_linear(scene)[..., :3].astype(np.float64)
    error = {k: float(np.sqrt(np.mean((images[k] - images["reference"]) ** 2))) for k in images}
    print("RMS against 128 spp", error)
    assert error["denoised"] < 0.7 * error["noisy"], error
    api.setup_render(objects, 32, 64, noise_threshold=0.05)
    assert scene.cycles.use_adaptive_sampling
    assert scene.cycles.adaptive_threshold == pytest.approx(0.05)
    with pytest.raises(InputError, match="noise_threshold"):
        api.setup_render(objects, 32, 4, noise_threshold=2.0)
    with pytest.raises(InputError, match="denoise"):
        api.setup_render(objects, 32, 4, denoise="yes")
