"""The evaluator of Cycles' Hair Reflection lobe (``core.optics.hair_reflection``)
against quadratures of its own point values (Cycles' renders pin the values
themselves: blender_tests/blender/test_closure_render.py)."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.optics.hair_reflection import ReflectionLobe, albedo_over_light, shape

LOBES = [
    ReflectionLobe(1.0, (1.0, 1.0, 1.0), 0.08, 0.18, -0.02),
    ReflectionLobe(1.0, (1.0, 1.0, 1.0), 0.3, 0.45, 0.1),
]


@pytest.mark.parametrize("lobe", LOBES)
def test_the_bin_mean_is_the_mean_of_the_point_values(lobe):
    """The exact azimuth-bin mean against a 4 001-point midpoint mean of the point
    values over each of 24 bins (error of the midpoint rule on this smooth lobe,
    with its kinks at the support's ends, well under 1e-4 of its peak)."""
    n_bins, n_fine = 24, 4001
    width = 2.0 * math.pi / n_bins
    centres = -math.pi + (np.arange(n_bins) + 0.5) * width
    binned = shape(lobe, 0.3, -0.25, centres, phi_bin=width)
    fine = centres[:, None] + ((np.arange(n_fine) + 0.5) / n_fine - 0.5) * width
    expected = shape(lobe, 0.3, -0.25, fine).mean(axis=1)
    np.testing.assert_allclose(binned, expected, atol=1e-4 * expected.max())


@pytest.mark.parametrize("lobe", LOBES)
def test_over_the_light_sphere_the_lobe_scatters_its_lit_width(lobe):
    """Cycles normalizes the lobe over the light's direction; on a thick fiber only
    the width whose normal faces the light is lit, a fraction (1 + cos phi) / 2, so
    integral S cos(theta_i) dw_i = integral h(phi) (1 + cos phi) / 2 dphi with h the
    unit raised cosine cos(phi / (2 r2)) / (4 r2) on |phi| < pi r2 (its own 1-D
    quadrature): a 2-D midpoint quadrature over the light sphere (uniform in
    theta_i: 4 000 x 720) agrees to 1e-3, and ``albedo_over_light`` (closed form) to
    the 1-D quadrature."""
    theta = -0.5 * math.pi + (np.arange(4000) + 0.5) * math.pi / 4000
    phi = -math.pi + (np.arange(720) + 0.5) * 2.0 * math.pi / 720
    ti, pp = np.meshgrid(theta, phi, indexing="ij")
    values = shape(lobe, ti, -0.2, pp, phi_bin=2.0 * math.pi / 720)
    sphere = np.sum(values * np.cos(ti) ** 2) * (math.pi / 4000) * (2.0 * math.pi / 720)
    r2 = lobe.radial_roughness
    x = np.linspace(-math.pi * r2, math.pi * r2, 200001)
    h = np.cos(x / (2.0 * r2)) / (4.0 * r2)
    lit = np.trapz(h * (1.0 + np.cos(x)) / 2.0, x)
    assert sphere == pytest.approx(lit, rel=1e-3)
    assert albedo_over_light(lobe) == pytest.approx(lit, rel=1e-6)
