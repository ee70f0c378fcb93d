"""Minimal image output for pictures and diagnostics: PNG encoding and false colour."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

# Control points of a perceptually ordered dark-to-bright map (black, purple, red,
# orange, yellow, white), interpolated linearly in sRGB.
_FALSE_COLOUR = (
    np.array(
        [
            [0, 0, 0],
            [40, 11, 84],
            [136, 34, 106],
            [212, 72, 66],
            [249, 142, 9],
            [252, 230, 100],
            [255, 255, 255],
        ],
        dtype=np.float64,
    )
    / 255.0
)


def false_colour(values: np.ndarray) -> np.ndarray:
    """Map values in [0, 1] (clipped; NaN -> 0) to RGB in [0, 1], shape (..., 3)."""
    v = np.clip(np.nan_to_num(np.asarray(values, dtype=np.float64)), 0.0, 1.0)
    x = v * (len(_FALSE_COLOUR) - 1)
    i = np.minimum(x.astype(int), len(_FALSE_COLOUR) - 2)
    f = (x - i)[..., None]
    return (1.0 - f) * _FALSE_COLOUR[i] + f * _FALSE_COLOUR[i + 1]


def log_normalize(values: np.ndarray, decades: float = 4.0) -> np.ndarray:
    """log10 scale onto [0, 1]: the maximum maps to 1, ``decades`` below it to 0."""
    v = np.asarray(values, dtype=np.float64)
    top = np.max(v) if np.any(v > 0) else 1.0
    with np.errstate(divide="ignore"):
        return np.clip(1.0 + np.log10(np.maximum(v, 0.0) / top) / decades, 0.0, 1.0)


def write_png(path: "str | Path", rgb: np.ndarray) -> Path:
    """Write an (h, w, 3) float image in [0, 1] (display-referred) as 8-bit PNG."""
    data = (np.clip(np.nan_to_num(rgb), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    h, w, _ = data.shape
    raw = b"".join(b"\x00" + data[y].tobytes() for y in range(h))

    def chunk(kind: bytes, payload: bytes) -> bytes:
        return (
            struct.pack(">I", len(payload))
            + kind
            + payload
            + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF)
        )

    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png)
    return path


def line_chart(
    curves: "list[tuple[np.ndarray, np.ndarray, tuple[float, float, float]]]",
    x_range: tuple[float, float],
    y_range: tuple[float, float] = (0.0, 1.0),
    size: tuple[int, int] = (160, 220),
    background: float = 0.08,
) -> np.ndarray:
    """Rasterize (x, y, rgb) polylines into an (h, w, 3) image with a frame and grid
    lines at quarters; curves are drawn 2 px wide by dense sampling of each segment."""
    h, w = size
    image = np.full((h, w, 3), background)
    for q in (0.25, 0.5, 0.75):
        image[int((1 - q) * (h - 1)), :] = background + 0.1
        image[:, int(q * (w - 1))] = background + 0.1
    image[[0, -1], :] = image[:, [0, -1]] = 0.5
    for x, y, colour in curves:
        px = (np.asarray(x, float) - x_range[0]) / (x_range[1] - x_range[0]) * (w - 1)
        py = (1.0 - (np.asarray(y, float) - y_range[0]) / (y_range[1] - y_range[0])) * (h - 1)
        t = np.linspace(0.0, 1.0, 24)[None, :]
        xs = (px[:-1, None] * (1 - t) + px[1:, None] * t).ravel()
        ys = (py[:-1, None] * (1 - t) + py[1:, None] * t).ravel()
        for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
            cx = np.clip(np.round(xs).astype(int) + dx, 0, w - 1)
            cy = np.clip(np.round(ys).astype(int) + dy, 0, h - 1)
            image[cy, cx] = colour
    return image
