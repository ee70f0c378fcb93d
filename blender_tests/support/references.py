"""Independent analytic references shared by the core tests."""

import math

import numpy as np


def smooth_circle_reference(theta_i, eta, mu, n_phi=72, n_h=400_000):
    """Energy per (order p, phi bin) for a smooth circular fiber of unit diameter.

    Marschner et al. 2003 / d'Eon et al. 2011: offset h in [-1, 1], gamma_i = asin h,
    Bravais index eta' = sqrt(eta^2 - sin^2 theta) / cos theta, gamma_t = asin(h/eta'),
    exit azimuth phi_p = 2 p gamma_t - 2 gamma_i + p pi; attenuation
    A_0 = F, A_p = (1 - F)^2 F^(p-1) T^p with F the unpolarized Fresnel factor at the
    3-D incidence angle (cos = cos theta cos gamma) and T = exp(-mu * 2 r cos gamma_t /
    cos theta_t), r = 1/2, sin theta_t = sin theta / eta. Integrated by the midpoint
    rule over h; result normalized per unit diameter of offset.
    """
    h = -1.0 + (np.arange(n_h) + 0.5) * 2.0 / n_h
    gamma_i = np.arcsin(h)
    eta_p = math.sqrt(eta * eta - math.sin(theta_i) ** 2) / math.cos(theta_i)
    gamma_t = np.arcsin(h / eta_p)
    cos_in = math.cos(theta_i) * np.cos(gamma_i)
    sin_t2 = (1 - cos_in**2) / eta**2
    cos_t = np.sqrt(1 - sin_t2)
    rs = (cos_in - eta * cos_t) / (cos_in + eta * cos_t)
    rp = (eta * cos_in - cos_t) / (eta * cos_in + cos_t)
    fresnel = 0.5 * (rs**2 + rp**2)
    theta_t = math.asin(math.sin(theta_i) / eta)
    transmit = np.exp(-mu * 2 * 0.5 * np.cos(gamma_t) / math.cos(theta_t))
    out = np.zeros((3, n_phi))
    for p in range(3):
        attenuation = fresnel if p == 0 else (1 - fresnel) ** 2 * fresnel ** (p - 1) * transmit**p
        phi = np.mod(2 * p * gamma_t - 2 * gamma_i + p * math.pi + math.pi, 2 * math.pi) - math.pi
        bins = np.minimum(((phi + math.pi) / (2 * math.pi) * n_phi).astype(int), n_phi - 1)
        out[p] = np.bincount(bins, weights=attenuation, minlength=n_phi) / n_h  # dh/2 = 1/n_h
    return out
