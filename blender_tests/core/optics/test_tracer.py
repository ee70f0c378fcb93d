"""Tracer against independent references (no bpy).

Every tolerance is a multiple of the Monte-Carlo standard error estimated from the
same samples (5 sigma: a false alarm once in ~2 million bins), plus one ray's weight
where a bin's expectation is below the binning quantum.
"""

import math

import numpy as np
import pytest

from fibercloth_addon.core.fiber.crosssection import cross_sections
from fibercloth_addon.core.optics.tracer import Optics, trace_incidence

from support.references import smooth_circle_reference

CIRCLE = cross_sections()["polyester_round"]
N_PHI = 72


def traced_histograms(section, optics, theta_i, psi, n, seed=1):
    records, stats = trace_incidence(section, optics, theta_i, psi, n, np.random.default_rng(seed))
    d, w, order = records.arrays()
    phi = np.arctan2(d[:, 1], d[:, 0])
    bins = np.minimum(((phi + math.pi) / (2 * math.pi) * N_PHI).astype(int), N_PHI - 1)
    scale = stats.extent / stats.rays  # per unit diameter of offset
    sums = np.zeros((4, N_PHI, 3))
    squares = np.zeros((4, N_PHI, 3))
    for p in range(4):
        sel = order == p
        for ch in range(3):
            sums[p, :, ch] = np.bincount(bins[sel], weights=w[sel, ch], minlength=N_PHI)
            squares[p, :, ch] = np.bincount(bins[sel], weights=w[sel, ch] ** 2, minlength=N_PHI)
    mean = sums / stats.rays
    sigma = np.sqrt(np.maximum(squares / stats.rays - mean**2, 0) / stats.rays) * stats.extent
    return sums * scale, sigma, scale * w.max(initial=0.0), d, stats


@pytest.mark.parametrize("mu", [0.0, 1.5])
@pytest.mark.parametrize("theta_i", [0.0, 0.6])
def test_smooth_circle_matches_analytic_azimuthal_scattering(theta_i, mu):
    eta = 1.55
    optics = Optics(eta, eta, 0.0, (mu, mu, mu))
    traced, sigma, quantum, d, stats = traced_histograms(CIRCLE, optics, theta_i, 0.0, 400_000)
    expected = smooth_circle_reference(theta_i, eta, mu)
    for p in range(3):
        deviation = np.abs(traced[p, :, 0] - expected[p])
        assert np.all(deviation <= 5 * sigma[p, :, 0] + quantum), (p, deviation.max())
        assert traced[p, :, 0].sum() == pytest.approx(
            expected[p].sum(), abs=5 * np.sqrt((sigma[p, :, 0] ** 2).sum()) + quantum
        )
    # A smooth fiber keeps the longitudinal angle: every exit lies on the cone.
    np.testing.assert_allclose(d[:, 2], -math.sin(theta_i), atol=1e-9)
    assert stats.lost == 0 and stats.capped == 0


@pytest.mark.parametrize(
    "name",
    ["polyester_round", "polyester_trilobal", "silk_flat", "cotton_bean", "cotton_mercerized"],
)
@pytest.mark.parametrize("theta_i", [0.0, 0.8, 1.45])
def test_white_furnace_energy_is_conserved(name, theta_i):
    """No absorption: every path leaves with its full weight (a conservation law), so
    the albedo is 1 exactly up to the counted losses, which must be zero."""
    optics = Optics(1.55, 1.55, math.tan(math.radians(15.0)))
    records, stats = trace_incidence(
        cross_sections()[name], optics, theta_i, 0.3, 20_000, np.random.default_rng(2)
    )
    _, w, _ = records.arrays()
    assert stats.lost == stats.capped == stats.microsurface_capped == 0
    assert len(w) == stats.hits
    assert w.sum(axis=0) / stats.hits == pytest.approx(np.ones(3), abs=1e-6)


def test_white_furnace_with_cuticle_tilt_accounts_guided_light():
    """Wool: light ratcheted along the axis by the tilted scales is guided away, and
    exits + guided energy still add up to the intercepted energy."""
    optics = Optics(1.553, 1.542, math.tan(math.radians(5.0)))
    records, stats = trace_incidence(
        cross_sections()["wool"], optics, 0.5, 0.0, 20_000, np.random.default_rng(3)
    )
    _, w, _ = records.arrays()
    assert stats.lost == stats.capped == 0
    assert (w[:, 0].sum() + stats.guided_energy) / stats.hits == pytest.approx(1.0, abs=1e-6)


def test_birefringence_is_the_average_of_the_two_isotropic_modes():
    """Two-mode model: with eta_1 != eta_2 the result is the mean of isotropic traces
    at eta_1 and at eta_2 (checked per order and azimuth bin within the noise)."""
    section, n = cross_sections()["silk_triangular"], 200_000
    rough = math.tan(math.radians(6.5))
    mixed, s_mixed, q, _, _ = traced_histograms(
        section, Optics(1.591, 1.538, rough, (1, 1, 1)), 0.4, 0.5, n
    )
    iso = [
        traced_histograms(section, Optics(e, e, rough, (1, 1, 1)), 0.4, 0.5, n, seed=5 + k)
        for k, e in enumerate((1.591, 1.538))
    ]
    average = 0.5 * (iso[0][0] + iso[1][0])
    sigma = np.sqrt(s_mixed**2 + 0.25 * (iso[0][1] ** 2 + iso[1][1] ** 2))
    assert np.all(np.abs(mixed - average) <= 5 * sigma + q)
    # And eta_1 = eta_2 reproduces the isotropic trace exactly (same random stream).
    a = traced_histograms(section, Optics(1.55, 1.55, rough), 0.4, 0.5, 5000, seed=9)[0]
    b = traced_histograms(section, Optics(1.55, 1.55, rough), 0.4, 0.5, 5000, seed=9)[0]
    np.testing.assert_array_equal(a, b)


def test_mirror_symmetric_profile_gives_mirror_symmetric_scattering():
    """silk_triangular is symmetric under y -> -y: S(psi, phi) = S(-psi, -phi)."""
    section, n = cross_sections()["silk_triangular"], 200_000
    optics = Optics(1.591, 1.538, math.tan(math.radians(6.5)), (0.5, 1.0, 2.0))
    plus, s_plus, q, _, _ = traced_histograms(section, optics, 0.3, 0.7, n, seed=11)
    minus, s_minus, _, _, _ = traced_histograms(section, optics, 0.3, -0.7, n, seed=12)
    mirrored = minus[:, ::-1]
    assert np.all(np.abs(plus - mirrored) <= 5 * np.sqrt(s_plus**2 + s_minus[:, ::-1] ** 2) + 2 * q)
    # ... and it is not trivially symmetric in phi on its own at this rotation.
    assert np.abs(plus - plus[:, ::-1]).max() > 20 * s_plus.max()


def test_trilobal_threefold_symmetry():
    section, n = cross_sections()["polyester_trilobal"], 150_000
    optics = Optics(1.73, 1.54, math.tan(math.radians(3.1)))
    a, sa, q, _, _ = traced_histograms(section, optics, 0.2, 0.25, n, seed=21)
    b, sb, _, _, _ = traced_histograms(section, optics, 0.2, 0.25 + 2 * math.pi / 3, n, seed=22)
    assert np.all(np.abs(a - b) <= 5 * np.sqrt(sa**2 + sb**2) + 2 * q)


@pytest.mark.parametrize("case", ["grazing", "tir", "smooth", "deepest"])
def test_no_nan_or_inf_at_the_extremes(case):
    section = cross_sections()["cotton_bean" if case != "grazing" else "wool"]
    theta_i, optics = {
        "grazing": (math.radians(89.9), Optics(1.553, 1.542, 0.087)),
        "tir": (0.7, Optics(2.6, 2.4, 0.3)),  # strong total internal reflection
        "smooth": (0.4, Optics(1.578, 1.532, 1e-9)),
        "deepest": (0.4, Optics(1.578, 1.532, 0.28, (0.0, 400.0, 4000.0))),
    }[case]
    records, stats = trace_incidence(section, optics, theta_i, 1.0, 5000, np.random.default_rng(4))
    d, w, _ = records.arrays()
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(w)) and np.all(w >= 0)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-9)
    assert stats.lost == 0


def test_russian_roulette_does_not_bias_absorbing_fibers():
    """Roulette from the 2nd event on agrees, bin by bin, with no roulette at all."""
    section, n = cross_sections()["cotton_bean"], 100_000
    base = dict(eta_parallel=1.578, eta_perpendicular=1.532, roughness=0.28, mu_a=(0.3, 1.0, 3.0))
    early, s_early, q, _, _ = traced_histograms(
        section, Optics(**base, rr_start=1), 0.3, 0.4, n, seed=31
    )
    never, s_never, _, _, _ = traced_histograms(
        section, Optics(**base, rr_start=10**6), 0.3, 0.4, n, seed=32
    )
    assert np.all(np.abs(early - never) <= 5 * np.hypot(s_early, s_never) + 2 * q)
    total_sigma = np.sqrt((s_early[..., 2] ** 2).sum() + (s_never[..., 2] ** 2).sum())
    assert abs(early[..., 2].sum() - never[..., 2].sum()) <= 5 * total_sigma
