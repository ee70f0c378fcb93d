"""Transmittance laws against quadrature, their stress limits, and the explicit ground
truth against the exact Boolean-model law."""

import itertools
import math

import numpy as np
import pytest

from fibercloth_addon.core.volume.transmittance import (
    _frame_along,
    _ray_segment_distance_x,
    beer_lambert,
    clearances,
    effective_extinction,
    explicit_transmittance,
    first_hits,
    gamma_transmittance,
    segment_spheres,
)
from fibercloth_addon.core.volume.voxelize import Segments

EXTREMES = [0.0, 1e-12, 1e-6, 1e-3, 1.0, 1e3, 1e6, 1e12]


def gamma_expectation(m, v, d):
    """E[exp(-mu d)] for mu ~ Gamma(alpha = m^2/v, rate m/v), by the trapezoid rule in
    log(mu) (the integrand mu f(mu) exp(-mu d) is smooth there and decays doubly
    exponentially above and like mu^alpha below, so the rule converges geometrically)."""
    alpha, rate = m * m / v, m / v
    # Below the mean the integrand falls like mu^alpha: reach e^-40 of it.
    y = np.linspace(-max(60.0, 40.0 / alpha), 12.0, 400_001) + math.log(m)
    mu = np.exp(y)
    log_f = alpha * math.log(rate) + alpha * y - rate * mu - math.lgamma(alpha)
    weights = np.exp(log_f - mu * d)
    norm = np.exp(log_f)
    return np.trapz(weights, y) / np.trapz(norm, y)


@pytest.mark.parametrize(
    "m, v, d",
    [(1e4, 1e7, 1e-4), (1e4, 1e9, 3e-4), (50.0, 2500.0, 0.1), (2.0, 40.0, 5.0), (1e5, 1e8, 1e-5)],
)
def test_gamma_law_equals_the_gamma_mixture_of_exponentials(m, v, d):
    expected = gamma_expectation(m, v, d)
    assert gamma_transmittance(m, v, d) == pytest.approx(expected, rel=1e-6)


def test_zero_variance_is_beer_lambert_to_machine_precision():
    m = np.array([1e-3, 1.0, 7.5e3, 2e5])
    d = np.array([1e-4, 0.3, 2e-4, 1e-5])
    for v in (0.0, 1e-300, 1e-30):
        np.testing.assert_allclose(gamma_transmittance(m, v, d), np.exp(-m * d), rtol=4e-16, atol=0)
    np.testing.assert_allclose(effective_extinction(m, 0.0, 1e-5), m, rtol=1e-15)
    np.testing.assert_allclose(beer_lambert(m, d), np.exp(-m * d), rtol=0)


def test_stress_finite_bounded_monotone_over_extremes():
    """m, v and d each over {0, 1e-12, ..., 1e12}: finite, in [0, 1], non-increasing in
    d; the in-medium shape is never above the surface one; sigma_eff in [0, m]."""
    d = np.array(sorted(EXTREMES + [2e-12, 0.5, 2.0, 5e11]))
    for m, v in itertools.product(EXTREMES, EXTREMES):
        for from_medium in (False, True):
            t = gamma_transmittance(m, v, d, from_medium=from_medium)
            assert np.all(np.isfinite(t)), (m, v, from_medium)
            assert np.all((t >= 0) & (t <= 1)), (m, v)
            assert np.all(np.diff(t) <= 0), (m, v, from_medium)
        assert np.all(gamma_transmittance(m, v, d, True) <= gamma_transmittance(m, v, d) + 1e-300)
        for h in (1e-12, 1e-6, 1.0, 1e12):
            s = effective_extinction(m, v, h)
            assert np.isfinite(s) and 0.0 <= s <= m * (1 + 1e-12), (m, v, h)
        assert np.all(gamma_transmittance(m, v, d) >= beer_lambert(m, d) * (1 - 1e-12))  # Jensen
    assert gamma_transmittance(0.0, 0.0, 1.0) == 1.0
    with pytest.raises(ValueError, match="var"):
        gamma_transmittance(1.0, float("nan"), 1.0)
    with pytest.raises(ValueError, match="d must"):
        gamma_transmittance(1.0, 1.0, -1.0)


def test_effective_extinction_reproduces_the_law_over_one_step():
    m, v, h = 3e4, 5e8, 2e-5
    assert math.exp(-effective_extinction(m, v, h) * h) == pytest.approx(
        gamma_transmittance(m, v, h), rel=1e-12
    )


def test_in_medium_shape_is_the_derivative_of_the_surface_law():
    m, v = 2e3, 8e6
    d = np.linspace(0.0, 2e-3, 9)
    eps = 1e-9
    derivative = -(gamma_transmittance(m, v, d + eps) - gamma_transmittance(m, v, d)) / eps / m
    np.testing.assert_allclose(
        gamma_transmittance(m, v, d, from_medium=True), derivative, rtol=1e-5
    )


def test_first_hits_single_capsule_exact():
    """Rays along +x at heights y past a capsule along z at x = 1 (radius 0.2), and a
    ray hitting the end sphere of a capsule lying along x."""
    seg = Segments(np.array([[1.0, 0.0, -1.0]]), np.array([[1.0, 0.0, 1.0]]), np.array([0.2]))
    y = np.array([0.0, 0.1, 0.19, 0.25])
    origins = np.stack([np.zeros(4), y, np.zeros(4)], 1)
    hits = first_hits(seg, origins, (1.0, 0.0, 0.0), 10.0)
    expected = 1.0 - np.sqrt(np.maximum(0.2**2 - y**2, 0.0))
    np.testing.assert_allclose(hits[:3], expected[:3], rtol=1e-12)
    assert hits[3] == np.inf
    along = Segments(np.array([[2.0, 0.0, 0.0]]), np.array([[3.0, 0.0, 0.0]]), np.array([0.5]))
    hit = first_hits(along, np.array([[0.0, 0.3, 0.0]]), (1.0, 0.0, 0.0), 10.0)
    assert hit[0] == pytest.approx(2.0 - math.sqrt(0.25 - 0.09), rel=1e-12)
    inside = first_hits(along, np.array([[2.5, 0.1, 0.0]]), (0.0, 1.0, 1.0), 10.0)
    assert inside[0] == 0.0


def test_clearances_single_segment_exact():
    """A ray along +x past a segment along z at x = 1: its clearance is its height
    over the radius; a ray too short to reach the segment sees the distance from its
    end; a ray starting beside a segment lying along x sees the gap between them."""
    seg = Segments(np.array([[1.0, 0.0, -1.0]]), np.array([[1.0, 0.0, 1.0]]), np.array([0.2]))
    y = np.array([0.0, 0.1, 0.19])
    origins = np.stack([np.zeros(3), y, np.zeros(3)], 1)
    np.testing.assert_allclose(clearances(seg, origins, (1.0, 0.0, 0.0), 10.0), y / 0.2)
    short = clearances(seg, np.array([[0.0, 0.1, 0.0]]), (1.0, 0.0, 0.0), 0.9)
    assert short[0] == pytest.approx(math.hypot(0.1, 0.1) / 0.2, rel=1e-12)
    along = Segments(np.array([[2.0, 0.0, 0.0]]), np.array([[3.0, 0.0, 0.0]]), np.array([0.5]))
    ahead = clearances(along, np.array([[0.0, 0.3, 0.0]]), (1.0, 0.0, 0.0), 10.0)
    assert ahead[0] == pytest.approx(0.3 / 0.5, rel=1e-12)


def test_clearances_agree_with_the_capsule_hits_at_every_radius_scale():
    """Random short capsules: a ray's clearance is <= f exactly when it hits the
    capsules with radii scaled by f (``first_hits``, the ray-capsule roots), for every
    f <= 1, ray for ray."""
    rng = np.random.default_rng(11)
    n, length, r = 3000, 0.08, 0.01
    centre = rng.uniform(0.0, 1.0, (n, 3))
    t = rng.normal(size=(n, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    segs = Segments(centre - 0.5 * length * t, centre + 0.5 * length * t, np.full(n, r))
    origins = rng.uniform(0.2, 0.8, (3000, 3))
    direction = (0.2, 0.9, -0.4)
    clear = clearances(segs, origins, direction, 0.15)
    for f in (0.25, 0.6, 1.0):
        scaled = Segments(segs.start, segs.end, segs.radius * f)
        hit = np.isfinite(first_hits(scaled, origins, direction, 0.15))
        assert 0.05 < hit.mean() < 0.95
        np.testing.assert_array_equal(clear <= f, hit)


def test_clearances_of_the_rays_filters_equal_every_pair():
    """Short capsules and a few 10x longer (wider than the filter's cells), rays in
    four directions from sparse origins: every clearance <= 1 (a hit) found through the
    filters (bounding spheres shared by the directions, then boxes and columns) equals
    the least over every ray-capsule pair, ray for ray, and no hit is missed."""
    rng = np.random.default_rng(12)
    n = 4000
    length = np.where(rng.random(n) < 0.02, 0.3, 0.03)
    centre = rng.uniform(0.0, 1.0, (n, 3))
    t = rng.normal(size=(n, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    half = 0.5 * length[:, None] * t
    segs = Segments(centre - half, centre + half, rng.uniform(0.002, 0.01, n))
    spheres = segment_spheres(segs)
    assert len(spheres.wide) > 0
    for direction in ((0.0, 0.0, -1.0), (0.6, 0.0, -0.8), (0.2, 0.9, -0.4), (1.0, 1.0, 1.0)):
        origins = rng.uniform(0.1, 0.9, (400, 3))
        clear = clearances(segs, origins, direction, 0.3, spheres=spheres)
        rot = _frame_along(np.asarray(direction) / np.linalg.norm(direction))
        o, a, b = origins @ rot.T, segs.start @ rot.T, segs.end @ rot.T
        ray, seg = (x.ravel() for x in np.meshgrid(np.arange(400), np.arange(n), indexing="ij"))
        every = _ray_segment_distance_x(o[ray], a[seg], b[seg], 0.3) / segs.radius[seg]
        least = every.reshape(400, n).min(axis=1)
        assert 0.05 < np.mean(least <= 1.0) < 0.95
        np.testing.assert_array_equal(clear <= 1.0, least <= 1.0)
        np.testing.assert_allclose(clear[least <= 1.0], least[least <= 1.0], rtol=1e-12)


def test_explicit_rays_through_random_fibers_follow_the_boolean_model():
    """Short capsules with uniform random positions and directions (a Boolean model):
    a ray starting in the void is unblocked to d with probability exactly
    exp(-lambda d E[A]), E[A] = 2 r l E|w x t| + pi r^2 = 2 r l pi/4 + pi r^2.
    Checked at 4 000 rays within 5 binomial standard errors."""
    rng = np.random.default_rng(5)
    box, n, length, r = 1.0, 40_000, 0.05, 0.004
    centre = rng.uniform(-0.2, box + 0.2, (n, 3))
    t = rng.normal(size=(n, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    segs = Segments(centre - 0.5 * length * t, centre + 0.5 * length * t, np.full(n, r))
    lam = n / (box + 0.4) ** 3
    origins = rng.uniform(0.3, 0.7, (6000, 3))
    direction = np.array([0.3, -0.5, 0.8])
    hits = first_hits(segs, origins, direction, 0.3)
    origins_void = hits > 0
    d = np.array([0.02, 0.05, 0.1, 0.2, 0.3])
    measured = explicit_transmittance(hits[origins_void][:4000], d)
    expected = np.exp(-lam * d * (2 * r * length * math.pi / 4 + math.pi * r * r))
    se = np.sqrt(expected * (1 - expected) / 4000)
    assert np.all(np.abs(measured - expected) <= 5 * se), (measured, expected)
