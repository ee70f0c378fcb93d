"""Cameras and planes the level-of-detail tests look at."""

import math

import numpy as np

from fibercloth_addon.core.lod.camera import CameraView
from fibercloth_addon.core.textile.surface import UVSurface
from fibercloth_dev.meshes import grid_mesh

TAN20 = math.tan(math.radians(20.0))


def look_at(eye, target, width_px=256, height_px=256, up=(0.0, 0.0, 1.0)) -> CameraView:
    """A 40-degree perspective camera at ``eye`` looking at ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    back = (eye - target) / np.linalg.norm(eye - target)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    rotation = np.stack([right, np.cross(back, right), back], axis=1)
    return CameraView(eye, rotation, (-TAN20, TAN20, -TAN20, TAN20), width_px, height_px)


def plane(size_m: float, quads: int = 16) -> UVSurface:
    pos, tri, uv = grid_mesh(
        quads, quads, lambda s, t: (size_m * s, size_m * t, 0 * s), lambda s, t: (s, t)
    )
    return UVSurface(pos, tri, uv)
