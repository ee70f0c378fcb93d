"""The camera as level of detail sees it (no bpy): its frustum and the pixel footprint
(metres per pixel) at a point - the one pixel-footprint rule of FiberCloth."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from ..base.validation import check_int

NEAREST_M = 1e-4  # tiles closer than this to the camera plane count as this close


@dataclass(frozen=True)
class CameraView:
    """A camera: ``position`` (3,) m, ``rotation`` (3, 3) world-from-camera (columns:
    right, up, backwards; it looks along -z), ``frame`` (x_min, x_max, y_min, y_max)
    of the image on the plane at unit depth (perspective) or in metres
    (orthographic), and the image size in pixels."""

    position: np.ndarray
    rotation: np.ndarray
    frame: tuple[float, float, float, float]
    width_px: int
    height_px: int
    orthographic: bool = False

    def __post_init__(self) -> None:
        x0, x1, y0, y1 = (float(v) for v in self.frame)
        if not (x1 > x0 and y1 > y0) or not all(map(math.isfinite, (x0, x1, y0, y1))):
            raise InputError(f"camera frame must have x_min < x_max, y_min < y_max: {self.frame}")
        check_int("width_px", self.width_px, 1, 65536)
        check_int("height_px", self.height_px, 1, 65536)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) in camera space (x right, y up, depth = -z)."""
        return (np.asarray(points, np.float64) - self.position) @ np.asarray(self.rotation)

    def metres_per_pixel(self, depth: np.ndarray) -> np.ndarray:
        """Width of one pixel (m) at ``depth`` (m) in front of the camera."""
        x0, x1 = self.frame[:2]
        scale = (x1 - x0) / self.width_px
        return np.full_like(depth, scale) if self.orthographic else scale * depth

    def footprint_m(self, points: np.ndarray, nearer_m: "float | np.ndarray" = 0.0) -> np.ndarray:
        """Metres per pixel at ``points`` (N, 3): at each one's depth less ``nearer_m``,
        at least ``NEAREST_M`` - the one pixel-footprint rule every choice of
        representation applies (a tile's levels, a swatch's curves or volume)."""
        depth = -self.to_camera(points)[:, 2] - nearer_m
        return self.metres_per_pixel(np.maximum(depth, NEAREST_M))

    def sees(self, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Whether each sphere (centres (N, 3), radii (N,) m) reaches into the frustum
        (its side planes and the camera's front)."""
        p = self.to_camera(centres)
        depth = -p[:, 2]
        inside = depth >= -radii
        x0, x1, y0, y1 = self.frame
        for coord, low, high in ((p[:, 0], x0, x1), (p[:, 1], y0, y1)):
            if self.orthographic:
                inside &= (coord >= low - radii) & (coord <= high + radii)
            else:  # signed distance to the plane coord = bound * depth
                inside &= (low * depth - coord) / math.hypot(1.0, low) <= radii
                inside &= (coord - high * depth) / math.hypot(1.0, high) <= radii
        return inside
