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

from ..base.errors import InputError

CIE_TABLE_PATH = Path(__file__).resolve().parents[2] / "data" / "cie1931_2deg_d65_5nm.csv"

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


# --- Colour difference: CIELAB and CIEDE2000 -------------------------------------------

REC709_TO_XYZ = np.linalg.inv(XYZ_TO_REC709)


@lru_cache(maxsize=1)
def _d65_xyz_basis() -> np.ndarray:
    """(n_wavelengths, 3) weights: XYZ of D65 light filtered by a transmittance, with
    the unfiltered white at Y = 1."""
    t = cie_table()
    basis = np.stack([t["xbar"], t["ybar"], t["zbar"]], axis=1) * t["d65"][:, None]
    basis = basis / basis[:, 1].sum()
    basis.setflags(write=False)
    return basis


def transmittance_to_xyz(transmittance: np.ndarray) -> np.ndarray:
    """CIE XYZ (white Y = 1) of D65 light through a spectral transmittance."""
    return np.asarray(transmittance, dtype=np.float64) @ _d65_xyz_basis()


def rgb_to_xyz(rgb: np.ndarray) -> np.ndarray:
    """Linear Rec.709 RGB -> XYZ, scaled so RGB (1, 1, 1) is D65 white at Y = 1
    (the white the spectral conversion uses, so the two compare exactly)."""
    white = transmittance_to_xyz(np.ones(len(wavelengths_nm())))
    raw = np.asarray(rgb, dtype=np.float64) @ REC709_TO_XYZ.T
    return raw * (white / (np.ones(3) @ REC709_TO_XYZ.T))


def xyz_to_lab(xyz: np.ndarray) -> np.ndarray:
    """CIE 1976 L*a*b* relative to D65 white (CIE 15:2004)."""
    white = transmittance_to_xyz(np.ones(len(wavelengths_nm())))
    r = np.asarray(xyz, dtype=np.float64) / white
    delta = 6.0 / 29.0
    f = np.where(r > delta**3, np.cbrt(np.maximum(r, 0.0)), r / (3 * delta**2) + 4.0 / 29.0)
    return np.stack(
        [
            116.0 * f[..., 1] - 16.0,
            500.0 * (f[..., 0] - f[..., 1]),
            200.0 * (f[..., 1] - f[..., 2]),
        ],
        axis=-1,
    )


def rgb_delta_e(rgb1: np.ndarray, rgb2: np.ndarray) -> np.ndarray:
    """CIEDE2000 between linear Rec.709 colours, along the last axis (``rgb_to_xyz``,
    ``xyz_to_lab``, ``ciede2000``)."""
    return ciede2000(xyz_to_lab(rgb_to_xyz(rgb1)), xyz_to_lab(rgb_to_xyz(rgb2)))


def ciede2000(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour difference (k_L = k_C = k_H = 1), after Sharma, Wu and Dalal,
    "The CIEDE2000 color-difference formula: implementation notes, supplementary test
    data, and mathematical observations", Color Res. Appl. 30(1), 2005 (eqs. 1-17)."""
    l1, a1, b1 = np.moveaxis(np.asarray(lab1, dtype=np.float64), -1, 0)
    l2, a2, b2 = np.moveaxis(np.asarray(lab2, dtype=np.float64), -1, 0)
    c_mean = 0.5 * (np.hypot(a1, b1) + np.hypot(a2, b2))
    g = 0.5 * (1.0 - np.sqrt(c_mean**7 / (c_mean**7 + 25.0**7)))
    a1p, a2p = (1.0 + g) * a1, (1.0 + g) * a2
    c1p, c2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p = np.where(c1p == 0, 0.0, np.degrees(np.arctan2(b1, a1p)) % 360.0)
    h2p = np.where(c2p == 0, 0.0, np.degrees(np.arctan2(b2, a2p)) % 360.0)
    dl, dc = l2 - l1, c2p - c1p
    dh = h2p - h1p
    dh = np.where(dh > 180.0, dh - 360.0, np.where(dh < -180.0, dh + 360.0, dh))
    dh = np.where(c1p * c2p == 0, 0.0, dh)
    dhh = 2.0 * np.sqrt(c1p * c2p) * np.sin(np.radians(dh) / 2.0)
    l_mean, cp_mean = 0.5 * (l1 + l2), 0.5 * (c1p + c2p)
    h_sum = h1p + h2p
    h_mean = np.where(
        np.abs(h1p - h2p) <= 180.0,
        0.5 * h_sum,
        np.where(h_sum < 360.0, 0.5 * (h_sum + 360.0), 0.5 * (h_sum - 360.0)),
    )
    h_mean = np.where(c1p * c2p == 0, h_sum, h_mean)
    t = (
        1.0
        - 0.17 * np.cos(np.radians(h_mean - 30.0))
        + 0.24 * np.cos(np.radians(2.0 * h_mean))
        + 0.32 * np.cos(np.radians(3.0 * h_mean + 6.0))
        - 0.20 * np.cos(np.radians(4.0 * h_mean - 63.0))
    )
    d_theta = 30.0 * np.exp(-(((h_mean - 275.0) / 25.0) ** 2))
    r_c = 2.0 * np.sqrt(cp_mean**7 / (cp_mean**7 + 25.0**7))
    s_l = 1.0 + 0.015 * (l_mean - 50.0) ** 2 / np.sqrt(20.0 + (l_mean - 50.0) ** 2)
    s_c = 1.0 + 0.045 * cp_mean
    s_h = 1.0 + 0.015 * cp_mean * t
    r_t = -np.sin(np.radians(2.0 * d_theta)) * r_c
    return np.sqrt(
        (dl / s_l) ** 2 + (dc / s_c) ** 2 + (dhh / s_h) ** 2 + r_t * (dc / s_c) * (dhh / s_h)
    )


# --- RGB absorption that holds over many chords ------------------------------------------

# Multiples of the mean chord that light paths through a yarn span: one fiber, up to the
# ~20-30 fibers a yarn is across, and beyond. Transmittances darker than 1 % of white
# are left out of the fit (and of the reported error): they are black on screen.
CHORD_COUNTS = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 11.0, 16.0, 22.0, 30.0, 40.0)
VISIBLE_Y = 0.01


def spectral_truth_lab(mu_a: np.ndarray, path_length_m: float, counts=CHORD_COUNTS) -> np.ndarray:
    """L*a*b* of D65 light through ``counts`` x ``path_length_m`` of the spectral
    absorption: the colour a spectral renderer would show, (len(counts), 3)."""
    depth = np.outer(np.asarray(counts, dtype=np.float64), np.asarray(mu_a) * path_length_m)
    return xyz_to_lab(transmittance_to_xyz(np.exp(-depth)))


def rgb_model_lab(mu_rgb: np.ndarray, path_length_m: float, counts=CHORD_COUNTS) -> np.ndarray:
    """L*a*b* of the per-channel exponential exp(-mu_rgb n L), (len(counts), 3)."""
    rgb = np.exp(
        -np.outer(np.asarray(counts, dtype=np.float64), np.asarray(mu_rgb) * path_length_m)
    )
    return xyz_to_lab(rgb_to_xyz(rgb))


def spectral_absorption_to_rgb_over_paths(
    mu_a: np.ndarray, path_length_m: float, counts=CHORD_COUNTS
) -> np.ndarray:
    """RGB absorption (1/m) whose transmittance exp(-mu_rgb n L) has, in CIEDE2000, the
    colour of the spectral transmittance over n chords for every n in ``counts`` whose
    truth is brighter than ``VISIBLE_Y`` (least squares in Delta E, Nelder-Mead in log
    mu from the one-chord match ``spectral_absorption_to_rgb``). A renderer that tracks
    three channels then keeps the dye's colour through the many fibers light crosses in
    a yarn, not only through one. Channels stay within the spectral range of mu_a."""
    from ..base.optimize import nelder_mead

    mu = np.asarray(mu_a, dtype=np.float64)
    start = spectral_absorption_to_rgb(mu, path_length_m)
    low, high = float(mu.min()), float(mu.max())
    if high <= 0.0:
        return start
    counts = np.asarray(counts, dtype=np.float64)
    truth = spectral_truth_lab(mu, path_length_m, counts)
    visible = truth[:, 0] > 116.0 * np.cbrt(VISIBLE_Y) - 16.0
    if not np.any(visible):
        return start
    floor = max(low, 1e-9 * high)

    def error(x: np.ndarray) -> float:
        mu_rgb = np.clip(np.exp(x), floor, high)
        lab = rgb_model_lab(mu_rgb, path_length_m, counts[visible])
        return float(np.sum(ciede2000(lab, truth[visible]) ** 2))

    x, _, _ = nelder_mead(
        error, np.log(np.maximum(start, floor)), step=0.3, max_evaluations=240, tolerance=1e-6
    )
    return np.clip(np.exp(x), low, high)
