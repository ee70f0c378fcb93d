"""The Chiang et al. 2016 closure's far field against the smooth-fiber analytic
solution, energy conservation and reciprocity (no bpy)."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.optics.chiang import ChiangParams, far_field, logistic_scale

from support.references import smooth_circle_reference

N_PHI = 72


def sphere_grid(theta_centre, n_theta=48, n_phi=720, half_width=0.25):
    """theta_o in a band around the specular cone (the lobes' support at low
    roughness), phi_o over the circle; with the energy weight cos^2(theta_o) dtheta dphi.
    The longitudinal lobes are smooth, near-Gaussian of std >= 0.03 rad at b_m = 0.04:
    about three of the band's 0.0106-rad steps, which the rectangle rule integrates
    nearly exactly (the test below misses by the same fractions of its tolerance, to
    three digits, on a grid of 160 steps, in 5x the time)."""
    theta = np.linspace(theta_centre - half_width, theta_centre + half_width, n_theta)
    phi = -math.pi + (np.arange(n_phi) + 0.5) * 2 * math.pi / n_phi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    weight = np.cos(t) ** 2 * (theta[1] - theta[0]) * (2 * math.pi / n_phi)
    return t, p, weight


@pytest.mark.parametrize("theta_i", [0.0, 0.5])
def test_smooth_limit_matches_the_analytic_azimuthal_energy(theta_i):
    """At b_m = b_n = 0.04 the lobes are narrow: the energy per 5-degree azimuth bin of
    R, TT and TRT must equal the analytic smooth-fiber integral over h
    (Marschner/d'Eon), blurred in azimuth by the closure's own logistic (s = 0.01 rad,
    which moves caustic energy across bin edges), to 2 % of the lobe's total + 1e-4;
    TRT to 4 %: its caustic sits where the Bravais index puts it, which the closure
    evaluates at theta_o across its 4v-wide longitudinal lobe (std 0.08 rad here)."""
    eta, mu = 1.55, 0.8  # mu per unit diameter; the closure's sigma per radius
    params = ChiangParams(0.04, 0.04, 0.0, eta, (0.5 * mu,) * 3)
    t, p, weight = sphere_grid(-theta_i)
    fine = smooth_circle_reference(theta_i, eta, mu, n_phi=N_PHI * 20, n_h=200_000)
    x = (np.arange(N_PHI * 20) - N_PHI * 10) * 2 * math.pi / (N_PHI * 20)
    scale = logistic_scale(0.04)
    kernel = np.exp(-np.abs(x) / scale) / (1 + np.exp(-np.abs(x) / scale)) ** 2
    kernel = np.fft.ifftshift(kernel / kernel.sum())
    blurred = np.real(np.fft.ifft(np.fft.fft(fine, axis=1) * np.fft.fft(kernel)[None], axis=1))
    expected = blurred.reshape(3, N_PHI, 20).sum(axis=2)
    bins = np.minimum(((p + math.pi) / (2 * math.pi) * N_PHI).astype(int), N_PHI - 1)
    for order in range(3):
        s = far_field(params, theta_i, t, p, n_h=128, orders=(order,))[..., 0]
        energy = np.bincount(bins.ravel(), (s * weight).ravel(), minlength=N_PHI)
        tolerance = (0.04 if order == 2 else 0.02) * expected[order].sum() + 1e-4
        assert np.max(np.abs(energy - expected[order])) <= tolerance, (
            order,
            np.abs(energy - expected[order]).max(),
        )


@pytest.mark.parametrize("theta_o", [0.0, 0.7, 1.2])
def test_white_furnace_close_to_one(theta_o):
    """No absorption, a fixed view direction: integral over light directions of
    S cos(theta_i) dw_i (Cycles' rendering integral) is 1 within 5 %, the bound
    pbrt-v3's furnace test puts on this model (M_p is normalized on its own, not with
    A_p, and A_p follows the view direction, so the model is not exactly conserving
    nor reciprocal)."""
    params = ChiangParams(0.3, 0.3, 0.0, 1.55, (0.0, 0.0, 0.0))
    theta = np.linspace(-math.pi / 2, math.pi / 2, 241)[1:-1]
    phi = -math.pi + (np.arange(360) + 0.5) * 2 * math.pi / 360
    t, p = np.meshgrid(theta, phi, indexing="ij")
    s = far_field(params, t, theta_o, p, n_h=24)[..., 0]
    energy = np.sum(s * np.cos(t) ** 2) * (theta[1] - theta[0]) * (2 * math.pi / 360)
    assert energy == pytest.approx(1.0, abs=0.05)


def test_azimuthally_symmetric_and_finite_everywhere():
    params = ChiangParams(0.25, 0.4, 0.05, 1.55, (0.3, 1.0, 3.0))
    rng = np.random.default_rng(0)
    ti, to = rng.uniform(-1.4, 1.4, (2, 200))
    po = rng.uniform(-math.pi, math.pi, 200)
    np.testing.assert_allclose(
        far_field(params, ti, to, po), far_field(params, ti, to, -po), rtol=1e-9
    )
    extreme = far_field(
        ChiangParams(0.0, 0.0, 0.3, 1.01, (1e6, 0.0, 1e3)),
        np.array([0.0, 1.5]),
        np.array([-1.5, 0.0]),
        np.array([3.1, 0.0]),
    )
    assert np.all(np.isfinite(extreme)) and np.all(extreme >= 0)
    with pytest.raises(ValueError, match="radial_roughness"):
        ChiangParams(0.3, 1.5, 0.0, 1.55, (0, 0, 0))


def test_bin_mean_in_azimuth_is_the_average_of_fine_samples():
    """phi_bin integrates the logistic exactly: equal to the mean of 400 samples across
    the bin (midpoint rule, error far below 1e-4 relative), including a bin that
    straddles phi = +-pi."""
    params = ChiangParams(0.05, 0.05, 0.0, 1.55, (0.3, 0.3, 0.3))
    width = 2 * math.pi / 48
    for centre in (0.1, math.pi - 0.5 * width, 2.0):
        fine = centre + (np.arange(400) + 0.5) / 400 * width - 0.5 * width
        samples = far_field(params, 0.4, -0.4, fine, n_h=32)[..., 0].mean()
        binned = far_field(params, 0.4, -0.4, centre, n_h=32, phi_bin=width)[..., 0]
        assert binned == pytest.approx(samples, rel=1e-4)
