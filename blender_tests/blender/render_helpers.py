"""Render helpers for the Blender tests."""

from pathlib import Path

import numpy as np


def render_pixels(bpy, path: Path) -> np.ndarray:
    """Render the scene camera to ``path`` (PNG) and return its pixels, (h, w, 4) in [0, 1]."""
    from fibercloth_addon.blender import api

    api.render_png(str(path))
    return load_pixels(bpy, path)


def load_pixels(bpy, path: Path) -> np.ndarray:
    """The pixels of an image file, (h, w, 4) in [0, 1], read with Blender's loader."""
    image = bpy.data.images.load(str(path))
    try:
        w, h = image.size
        pixels = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    return pixels.reshape(h, w, 4)
