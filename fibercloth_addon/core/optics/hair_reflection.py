"""Far field of Cycles' Hair BSDF, Reflection component (the node ShaderNodeBsdfHair;
OSL ``hair_reflection``): a coloured lobe scattered back toward the light, which a
fiber closure adds to its Chiang lobes for what they cannot hold (no bpy).

Silk's traced table returns a warm, narrow sheen at the specular cone around phi = 0
(0.09 1/sr red at theta_i = 11 deg, summed over theta_o, against 0.022 for the fitted
Chiang lobe): light that crossed the fiber and came back off its flat facets. Chiang's
back-scattered orders are the white R lobe and the TRT lobe, four times the R lobe's
longitudinal variance, so no Chiang lobe places coloured light there.

The lobe, as Cycles defines it (kernel/closure/bsdf_hair.h, a form from OSL's
testrender; the formulas are re-derived here, not copied): for the view direction at
longitudinal angle theta_v and light at theta_l, azimuth phi between their projections
on the fiber's normal plane,
    eval = g(theta_l) h(phi) / cos(theta_l),
    g = r1 / (2 (t^2 + r1^2) (a - b)),   t = (theta_l + theta_v) / 2 - offset,
    a, b = atan(((+-pi/2 + theta_v) / 2 - offset) / r1),
    h = cos(phi / (2 r2)) / (4 r2) for |phi| < pi r2 (and cos(phi) >= 0), else 0:
a Cauchy lobe in the half angle around the specular cone (theta_l = -theta_v at zero
offset) and a raised cosine in azimuth, both normalized over the light's direction
(eval integrates to 1 over the sphere). Cycles evaluates it only for light on the
shading normal's side; on a thick curve the visible normal's azimuth is uniform in the
offset h across the width, which keeps a fraction (1 + cos phi) / 2 of the width lit.
In our tables' convention (``chiang``: L_o = integral S L_i cos(theta_i) dw_i) the
width-averaged S is eval (1 + cos phi) / (2 cos(theta_l)); Cycles' node Offset is the
negative of ``offset_rad`` (the kernel negates it). Cycles' sampling of the lobe makes
no such test (a path it samples into the fiber carries the whole lobe), so its
indirect light sees up to 1 / ``albedo_over_light`` more of a wide lobe: the fit keeps
RoughnessV small (``fit.REFLECTION_BOUNDS``), where the two agree within 4 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from ..base.validation import check_real

GRAZING = 1e-3  # rad from the fiber axis where Cycles returns zero


@dataclass(frozen=True)
class ReflectionLobe:
    """Cycles' Hair Reflection lobe: ``weight`` of the closure it takes (the Mix
    Shader's Fac), its RGB ``colour`` in [0, 1], longitudinal ``roughness`` (rad,
    Cycles' RoughnessU), azimuthal ``radial_roughness`` (RoughnessV; at most 0.5, so
    the lobe stays in the back half) and the cone's ``offset_rad``."""

    weight: float
    colour: tuple[float, float, float]
    roughness: float
    radial_roughness: float
    offset_rad: float = 0.0

    def __post_init__(self) -> None:
        check_real("reflection weight", self.weight, 0.0, 1.0)
        check_real("reflection roughness", self.roughness, 0.001, 1.0)
        check_real("reflection radial_roughness", self.radial_roughness, 0.001, 0.5)
        check_real("reflection offset_rad", self.offset_rad, -0.5, 0.5)
        if len(self.colour) != 3:
            raise InputError(f"reflection colour needs 3 channels, got {len(self.colour)}")
        for i, c in enumerate(self.colour):
            check_real(f"reflection colour[{i}]", c, 0.0, 1.0)

    def as_dict(self) -> dict[str, object]:
        return {
            "weight": self.weight,
            "colour": list(self.colour),
            "roughness": self.roughness,
            "radial_roughness": self.radial_roughness,
            "offset_rad": self.offset_rad,
        }

    @classmethod
    def from_dict(cls, record: dict) -> "ReflectionLobe":
        """The lobe an ``as_dict`` record holds (range-checked; KeyError or TypeError
        for a malformed record)."""
        return cls(**{**record, "colour": tuple(float(c) for c in record["colour"])})


def shape(lobe: ReflectionLobe, theta_i, theta_o, phi_o, phi_bin: float = 0.0) -> np.ndarray:
    """S (1/sr) of the lobe at colour 1 for light at ``theta_i``, exit (view)
    ``theta_o``, azimuth ``phi_o`` (broadcast); with ``phi_bin`` > 0 the mean over the
    azimuth bin of that width centred on ``phi_o``, integrated exactly."""
    theta_i, theta_o, phi_o = (np.asarray(x, np.float64) for x in (theta_i, theta_o, phi_o))
    r1, r2, offset = lobe.roughness, lobe.radial_roughness, lobe.offset_rad
    upper = np.arctan(((0.5 * math.pi + theta_o) * 0.5 - offset) / r1)
    lower = np.arctan(((-0.5 * math.pi + theta_o) * 0.5 - offset) / r1)
    t = 0.5 * (theta_i + theta_o) - offset
    g = r1 / (2.0 * (t * t + r1 * r1) * (upper - lower))
    cos_i = np.cos(theta_i)
    longitudinal = np.where(
        0.5 * math.pi - np.abs(theta_i) < GRAZING, 0.0, g / np.maximum(cos_i, 1e-9) ** 2
    )
    phi = np.mod(phi_o + math.pi, 2.0 * math.pi) - math.pi
    if phi_bin > 0.0:
        azimuth = (
            _azimuth_integral(phi + 0.5 * phi_bin, r2) - _azimuth_integral(phi - 0.5 * phi_bin, r2)
        ) / phi_bin
    else:
        k = 0.5 / r2
        inside = np.abs(phi) < min(math.pi * r2, 0.5 * math.pi)
        azimuth = np.where(inside, np.cos(k * phi) * (1.0 + np.cos(phi)) / (8.0 * r2), 0.0)
    return longitudinal * azimuth


def _azimuth_integral(x: np.ndarray, r2: float) -> np.ndarray:
    """Integral from 0 to x of cos(phi / (2 r2)) (1 + cos phi) / (8 r2), the lobe's
    width-averaged azimuth, held constant past its support |phi| < min(pi r2, pi / 2)
    (bins never wrap past +-pi: the support is in the back half)."""
    x = np.clip(x, -min(math.pi * r2, 0.5 * math.pi), min(math.pi * r2, 0.5 * math.pi))
    k = 0.5 / r2
    total = np.sin(k * x) / k
    for m in (k + 1.0, k - 1.0):  # cos(kx) cos(x) = (cos((k+1)x) + cos((k-1)x)) / 2
        total = total + (0.5 * np.sin(m * x) / m if abs(m) > 1e-12 else 0.5 * x)
    return total / (8.0 * r2)


def albedo_over_light(lobe: ReflectionLobe) -> float:
    """What a path tracer sees the lobe scatter (at colour 1) for any view: its
    integral of S cos(theta_i) over the light's sphere, the lit width's share of the
    azimuth lobe (the longitudinal lobe integrates to 1)."""
    edge = min(math.pi * lobe.radial_roughness, 0.5 * math.pi)
    r2 = lobe.radial_roughness
    return float(_azimuth_integral(np.array(edge), r2) - _azimuth_integral(np.array(-edge), r2))


def far_field(lobe: ReflectionLobe, theta_i, theta_o, phi_o, phi_bin: float = 0.0) -> np.ndarray:
    """S (1/sr, RGB: shape (..., 3)) of the lobe with its colour (its weight not
    applied: the mix weighs it)."""
    values = shape(lobe, theta_i, theta_o, phi_o, phi_bin)
    return values[..., None] * np.asarray(lobe.colour, np.float64)
