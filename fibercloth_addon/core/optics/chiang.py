"""Far-field BCSDF of the Chiang et al. 2016 hair closure (Cycles' Principled Hair
BSDF, model CHIANG; OSL ``hair_chiang``), in the parametrization of our tables.

Chiang, Bitterli, Tappan, Burley 2016, "A Practical and Controllable Hair and Fur
Model for Production Path Tracing" (CGF 35(2)); the lobe forms follow d'Eon et al.
2011 (longitudinal M_p), Marschner et al. 2003 (azimuth Phi_p) and pbrt-v3's
description of the model:

* per offset h in [-1, 1]: S(h) = sum_{p=0..2} M_p A_p N_p + M_3 A_3 / (2 pi), with
  A_0 = F, A_p = (1 - F)^2 T^p F^(p-1), A_3 = A_2 F T / (1 - F T), F the dielectric
  Fresnel factor at cos = cos(theta_o) cos(gamma_o), T = exp(-sigma_a 2 cos(gamma_t) /
  cos(theta_t)) with sigma_a per unit fiber radius;
* M_p: d'Eon's normalized longitudinal lobe of variance v_p (v_0 from the roughness
  times 1 - coat, v_1 = v/4, v_2 = v_3 = 4v),
  tilted by the cuticle angle alpha (R by -2 alpha, TT by +alpha, TRT by +4 alpha);
* N_p: a logistic of scale s in the azimuth around Phi_p = 2 p gamma_t - 2 gamma_o + p pi,
  trimmed to [-pi, pi];
* roughness maps as in Chiang et al.: v = (0.726 b_m + 0.812 b_m^2 + 3.7 b_m^20)^2,
  s = sqrt(pi / 8) (0.265 b_n + 1.194 b_n^2 + 5.372 b_n^22).

The far field averages S(h) over h (Gauss-Legendre nodes). Our tables use
L_o = integral S L_i cos(theta_i) dw_i and integral S cos(theta_o) dw_o = albedo, so the
returned S is the closure's sum divided by cos(theta_i). Angles: theta from the fiber's
normal plane, light from phi_i = 0, exit azimuth phi_o; the specular cone is
theta_o = -theta_i.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..base.validation import check_real
from .fresnel import fresnel_dielectric

# I0(x) = sum_k (x^2 / 4)^k / (k!)^2, to k = 19 (below x = 12 the rest is < 1e-16 of it)
I0_SERIES = tuple(1.0 / math.factorial(k) ** 2 for k in range(20))

SQRT_PI_OVER_8 = math.sqrt(math.pi / 8.0)


@dataclass(frozen=True)
class ChiangParams:
    """Closure inputs as Cycles takes them: longitudinal and azimuthal roughness in
    [0, 1], cuticle tilt (rad), IOR, RGB absorption per unit fiber radius, and the
    coat: the R lobe's roughness is roughness x (1 - coat) (Cycles' Coat input)."""

    roughness: float
    radial_roughness: float
    tilt_rad: float
    ior: float
    absorption: tuple[float, float, float]
    coat: float = 0.0

    def __post_init__(self) -> None:
        check_real("roughness", self.roughness, 0.0, 1.0)
        check_real("radial_roughness", self.radial_roughness, 0.0, 1.0)
        check_real("tilt_rad", self.tilt_rad, -0.5, 0.5)
        check_real("ior", self.ior, 1.0, 3.0, low_open=True)
        check_real("coat", self.coat, 0.0, 1.0)
        for i, a in enumerate(self.absorption):
            check_real(f"absorption[{i}]", a, 0.0, 1e6)

    @classmethod
    def from_dict(cls, record: dict) -> "ChiangParams":
        """The parameters an ``as_dict`` record holds (range-checked; TypeError or
        KeyError for a malformed record)."""
        return cls(**{**record, "absorption": tuple(record["absorption"])})

    def as_dict(self) -> dict[str, object]:
        return {
            "roughness": self.roughness,
            "radial_roughness": self.radial_roughness,
            "tilt_rad": self.tilt_rad,
            "ior": self.ior,
            "absorption": list(self.absorption),
            "coat": self.coat,
        }


def longitudinal_variance(roughness: float) -> float:
    """v from the user roughness b_m (Chiang et al. 2016, eq. 7)."""
    b = roughness
    return (0.726 * b + 0.812 * b * b + 3.7 * b**20) ** 2


def logistic_scale(radial_roughness: float) -> float:
    """s from the user radial roughness b_n (Chiang et al. 2016, eq. 8)."""
    b = radial_roughness
    return SQRT_PI_OVER_8 * (0.265 * b + 1.194 * b * b + 5.372 * b**22)


def _log_i0(x: np.ndarray) -> np.ndarray:
    """log of the modified Bessel function I0, stable for large x: its power series
    (Horner in (x/2)^2) below 12, the asymptotic expansion above."""
    small = x < 12.0
    quarter_square = np.where(small, 0.25 * x * x, 0.0)
    series = np.full_like(x, I0_SERIES[-1])
    for coefficient in I0_SERIES[-2::-1]:
        series *= quarter_square
        series += coefficient
    big = np.where(small, 1.0, x)
    asymptotic = (
        big
        - 0.5 * np.log(2.0 * math.pi * big)
        + np.log1p(1.0 / (8.0 * big) + 9.0 / (128.0 * big * big))
    )
    return np.where(small, np.log(series), asymptotic)


def _m_p(cos_i, cos_o, sin_i, sin_o, v: float) -> np.ndarray:
    """d'Eon et al. 2011 longitudinal scattering of variance v (normalized over
    theta_o with the cos(theta_o) measure)."""
    a = cos_i * cos_o / v
    b = sin_i * sin_o / v
    # exp(-b) I0(a) / (2 v sinh(1/v)), in logs: sinh(1/v) = exp(1/v) (1 - exp(-2/v)) / 2.
    log_norm = -1.0 / v - math.log(v) - math.log1p(-math.exp(-2.0 / v))
    return np.exp(_log_i0(a) - b + log_norm)


def _logistic_cdf(y, s: float):
    return 0.5 * (1.0 + np.tanh(0.5 * y / s))


def _trimmed_logistic(x: np.ndarray, s: float) -> np.ndarray:
    """Logistic density of scale s trimmed to [-pi, pi] (x already wrapped there)."""
    y = np.abs(x)
    e = np.exp(-y / s)
    return e / (s * (1.0 + e) ** 2) / (_logistic_cdf(math.pi, s) - _logistic_cdf(-math.pi, s))


def _trimmed_logistic_bin(start: np.ndarray, width: float, s: float) -> np.ndarray:
    """Mean of the trimmed logistic over [start, start + width] (start wrapped to
    [-pi, pi), width < 2 pi), exactly, so lobes narrower than a bin are not aliased.

    The cumulative from -pi is (L(x) - L(-pi)) / norm, continued past pi by adding 1;
    in the difference of two the L(-pi) cancel, leaving two tanh per value."""
    norm = _logistic_cdf(math.pi, s) - _logistic_cdf(-math.pi, s)
    end = start + width
    past_pi = end > math.pi
    wrapped_end = np.where(past_pi, end - 2.0 * math.pi, end)
    rise = 0.5 * (np.tanh(0.5 * wrapped_end / s) - np.tanh(0.5 * start / s)) / norm
    return (rise + past_pi) / width


@functools.lru_cache(maxsize=8)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (read-only, computed once per n)."""
    nodes, weights = np.polynomial.legendre.leggauss(n)
    nodes.flags.writeable = weights.flags.writeable = False
    return nodes, weights


def far_field(
    params: ChiangParams,
    theta_i,
    theta_o,
    phi_o,
    n_h: int = 24,
    orders: tuple[int, ...] = (0, 1, 2, 3),
    phi_bin: float = 0.0,
) -> np.ndarray:
    """S(theta_i -> theta_o, phi_o) in 1/sr, RGB (shape (..., 3)), of the closure
    averaged over the fiber width (``n_h`` Gauss-Legendre nodes in h); ``orders``
    selects lobes (0 R, 1 TT, 2 TRT, 3 the residual). With ``phi_bin`` > 0 the value
    is the mean over the azimuth bin of that width centred on ``phi_o``, integrated
    exactly."""
    # Each factor is computed on the shape of the angles it depends on (the azimuth
    # on theta_o and phi_o, M_p on theta_i and theta_o) and broadcast only in the sum.
    theta_i, theta_o, phi_o = (np.asarray(x, np.float64) for x in (theta_i, theta_o, phi_o))
    grid = np.broadcast_shapes(theta_i.shape, theta_o.shape, phi_o.shape)
    nodes, weights = _gauss_legendre(n_h)
    h = nodes.reshape((1,) * len(grid) + (n_h,))
    wh = weights.reshape(h.shape) * 0.5  # average over h in [-1, 1]
    # The exit direction is the BSDF's w_o, the light direction w_i (pbrt's naming).
    sin_o, cos_o = np.sin(theta_o)[..., None], np.cos(theta_o)[..., None]
    sin_i, cos_i = np.sin(theta_i)[..., None], np.cos(theta_i)[..., None]
    phi = phi_o[..., None]
    eta = params.ior
    v = max(longitudinal_variance(params.roughness), 1e-4)  # a delta lobe cannot be evaluated
    v_r = max(longitudinal_variance(params.roughness * (1.0 - params.coat)), 1e-4)
    variances = (v_r, 0.25 * v, 4.0 * v, 4.0 * v)
    s = max(logistic_scale(params.radial_roughness), 1e-4)
    gamma_o = np.arcsin(np.clip(h, -1.0, 1.0))
    cos_gamma_o = np.cos(gamma_o)
    sin_t = sin_o / eta
    cos_t = np.sqrt(np.maximum(1.0 - sin_t * sin_t, 1e-12))
    eta_p = np.sqrt(np.maximum(eta * eta - sin_o * sin_o, 1e-12)) / np.maximum(cos_o, 1e-12)
    sin_gt = np.clip(h / eta_p, -1.0, 1.0)
    gamma_t = np.arcsin(sin_gt)
    cos_gt = np.cos(gamma_t)
    fresnel = fresnel_dielectric(np.clip(cos_o * cos_gamma_o, 0.0, 1.0), eta)[0]

    # Cuticle tilt: rotate theta_o per lobe (R by 2 alpha one way, TT by alpha, TRT by 4
    # alpha), the direction Fresnel and the offset h use. This is what Cycles computes in
    # our frame (Offset = -alpha): goniometric renders agree to 0.4 % up to theta_i = 69
    # deg, where rotating theta_i instead would be off by up to 24 % (test_closure_render).
    alpha = params.tilt_rad
    tilts = (-2.0 * alpha, alpha, 4.0 * alpha)
    # Each lobe's longitudinal and azimuthal factors do not depend on the absorption:
    # computed once, then weighted per channel by its attenuation A_p.
    shapes = {}
    for p in (q for q in orders if q < 3):
        sin_op = sin_o * math.cos(tilts[p]) + cos_o * math.sin(tilts[p])
        cos_op = np.abs(cos_o * math.cos(tilts[p]) - sin_o * math.sin(tilts[p]))
        m = _m_p(cos_i, cos_op, sin_i, sin_op, variances[p])
        centre = 2 * p * gamma_t - 2 * gamma_o + p * math.pi
        if phi_bin > 0.0:
            start = np.mod(phi - 0.5 * phi_bin - centre + math.pi, 2 * math.pi) - math.pi
            azimuth = _trimmed_logistic_bin(start, phi_bin, s)
        else:
            azimuth = _trimmed_logistic(np.mod(phi - centre + math.pi, 2 * math.pi) - math.pi, s)
        shapes[p] = m * azimuth
    if 3 in orders:
        shapes[3] = _m_p(cos_i, cos_o, sin_i, sin_o, variances[3]) / (2.0 * math.pi)
    out = np.zeros(grid + (3,))
    done: dict[float, int] = {}
    for channel in range(3):
        sigma = float(params.absorption[channel])
        if sigma in done:  # equal absorptions: evaluate once
            out[..., channel] = out[..., done[sigma]]
            continue
        done[sigma] = channel
        transmit = np.exp(-sigma * 2.0 * cos_gt / cos_t)
        a = [fresnel, (1 - fresnel) ** 2 * transmit]
        a.append(a[1] * transmit * fresnel)
        a.append(a[2] * fresnel * transmit / np.maximum(1.0 - transmit * fresnel, 1e-12))
        # sum over lobes and offsets of shape x A_p x weight, contracted over h by einsum
        # (no temporary of the full grid per lobe)
        out[..., channel] = sum(
            np.einsum("...h,...h->...", *np.broadcast_arrays(shape, a[p] * wh))
            for p, shape in shapes.items()
        )
    return out / np.maximum(np.cos(theta_i), 1e-12)[..., None]
