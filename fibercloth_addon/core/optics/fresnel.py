"""Dielectric Fresnel reflectance, shared by the tracer and the closure evaluator (no bpy).

Unpolarized reflectance R = (R_s + R_p) / 2 with the Fresnel amplitudes
r_s = (cos_i - eta cos_t) / (cos_i + eta cos_t), r_p = (eta cos_i - cos_t) / (eta cos_i + cos_t)
(Born and Wolf, Principles of Optics, sec. 1.5), eta = n_t / n_i.
"""

from __future__ import annotations

import numpy as np


def fresnel_dielectric(cos_i: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unpolarized Fresnel reflectance for relative index ``eta`` = n_t / n_i, and the
    cosine of the refraction angle (0 under total internal reflection)."""
    sin2_t = (1.0 - cos_i * cos_i) / (eta * eta)
    tir = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):  # 0/0 only at grazing TIR
        rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
        rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return np.where(tir, 1.0, 0.5 * (rs * rs + rp * rp)), cos_t
