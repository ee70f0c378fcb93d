"""Spectra to scene-linear Rec.709 RGB (Blender's working space).

Data: CIE 1931 2-degree colour-matching functions and illuminant D65, 380-780 nm at
5 nm (CIE standard data, exported from the colour-science package), in
``fibercloth_addon/data/cie1931_2deg_d65_5nm.csv``.
XYZ -> linear sRGB/Rec.709 matrix: IEC 61966-2-1 (sRGB), D65 white.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import InputError

CIE_TABLE_PATH = Path(__file__).resolve().parent.parent / "data" / "cie1931_2deg_d65_5nm.csv"

XYZ_TO_REC709 = np.array(
    [[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]]
)


@lru_cache(maxsize=1)
def cie_table() -> dict[str, np.ndarray]:
    """The CIE table as float64 arrays: wavelength_nm, xbar, ybar, zbar, d65."""
    data = np.loadtxt(CIE_TABLE_PATH, delimiter=",", comments="#", skiprows=3)
    names = ("wavelength_nm", "xbar", "ybar", "zbar", "d65")
    table = {name: np.ascontiguousarray(data[:, i]) for i, name in enumerate(names)}
    for array in table.values():
        array.setflags(write=False)
    return table


def wavelengths_nm() -> np.ndarray:
    """The spectral grid every spectrum in the core uses (nm, 380-780 step 5)."""
    return cie_table()["wavelength_nm"]


@lru_cache(maxsize=1)
def _d65_weighted_rgb_basis() -> np.ndarray:
    """(n_wavelengths, 3) weights w so that rgb = T @ w, with T == 1 -> (1, 1, 1)."""
    t = cie_table()
    xyz_basis = np.stack([t["xbar"], t["ybar"], t["zbar"]], axis=1) * t["d65"][:, None]
    rgb_basis = xyz_basis @ XYZ_TO_REC709.T
    white = rgb_basis.sum(axis=0)
    basis = rgb_basis / white
    basis.setflags(write=False)
    return basis


def transmittance_to_rgb(transmittance: np.ndarray) -> np.ndarray:
    """Linear Rec.709 RGB of D65 light filtered by a spectral transmittance.

    ``transmittance`` has the spectral grid as its last axis; white-normalised so that
    a unit transmittance gives exactly (1, 1, 1). Out-of-gamut colours may give
    components outside [0, 1]; callers clip as their quantity requires.
    """
    spectrum = np.asarray(transmittance, dtype=np.float64)
    return spectrum @ _d65_weighted_rgb_basis()


def spectral_absorption_to_rgb(mu_a: np.ndarray, path_length_m: float) -> np.ndarray:
    """RGB absorption (1/m) whose transmittance over ``path_length_m`` has the colour of
    the spectral transmittance exp(-mu_a(lambda) * L) under D65.

    Each channel is clipped to the spectral range [min mu_a, max mu_a], which bounds
    out-of-gamut colours physically (no channel is clearer than the clearest wavelength
    or darker than the darkest) and keeps the result finite.
    """
    mu = np.asarray(mu_a, dtype=np.float64)
    if path_length_m <= 0.0 or not np.isfinite(path_length_m):
        raise InputError(f"path_length_m = {path_length_m!r} must be finite and > 0")
    if not np.all(np.isfinite(mu)) or np.any(mu < 0.0):
        raise InputError("mu_a must be finite and non-negative at every wavelength")
    optical_depth = mu * path_length_m
    tau_min = optical_depth.min(axis=-1, keepdims=True)
    # Factor out the clearest wavelength so the exponentials never all underflow.
    rgb_relative = transmittance_to_rgb(np.exp(-(optical_depth - tau_min)))
    tiny = np.finfo(np.float64).tiny
    tau = tau_min - np.log(np.maximum(rgb_relative, tiny))
    tau = np.clip(tau, tau_min, optical_depth.max(axis=-1, keepdims=True))
    return tau / path_length_m
