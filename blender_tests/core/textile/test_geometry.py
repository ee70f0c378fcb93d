"""First-slice yarn and weave geometry, measured on the generated points (no bpy)."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.optics.closure import physical_hair_params
from fibercloth_addon.core.textile.paths import as_polyline, rotation_minimizing_frames
from fibercloth_addon.core.textile.weave import WEAVE_LABELS, WEAVE_PATTERNS, Weave
from fibercloth_addon.core.textile.yarn import (
    YarnSpec,
    _Loops,
    default_yarn,
    yarn_bundles,
    yarn_fibers,
    yarn_hairs,
)

R_FIBER = 5e-6


def straight(length=4e-3):
    return np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]])


def test_counts_radii_and_plies():
    spec = YarnSpec(plies=3, fibers_per_ply=20)
    bundle = yarn_fibers(straight(), spec, R_FIBER)
    assert bundle.fiber_count == 60
    assert bundle.points.dtype == np.float32
    assert np.all(bundle.radius_m == np.float32(R_FIBER))
    assert np.bincount(bundle.ply).tolist() == [20, 20, 20]
    assert np.all((bundle.random >= 0) & (bundle.random < 1))


def test_fibers_stay_inside_yarn_envelope_and_plies_do_not_overlap():
    spec = YarnSpec(plies=3, fibers_per_ply=40)
    b = yarn_fibers(straight(), spec, R_FIBER)
    radial = np.hypot(b.points[..., 1], b.points[..., 2])
    regular = b.flyaway == 0
    assert regular.sum() < b.fiber_count  # the default yarn has loop flyaways
    assert radial[regular].max() <= spec.yarn_radius_m(R_FIBER) - R_FIBER + 1e-9
    # Ply axes are spaced so neighbouring plies' bundles touch but do not overlap:
    # chord between adjacent axes = 2 d sin(pi / N) = 2 R_ply.
    d = spec.ply_offset_m(R_FIBER)
    assert 2 * d * math.sin(math.pi / 3) == pytest.approx(2 * spec.ply_radius_m(R_FIBER))


def test_measured_ply_twist_pitch_and_handedness():
    """Track the ply centroid's angle about the axis: one turn per ply pitch, sign by S/Z."""
    for hand, sign in (("S", 1.0), ("Z", -1.0)):
        spec = YarnSpec(
            plies=2, fibers_per_ply=30, ply_pitch_m=1e-3, fiber_pitch_m=0.5e-3, handedness=hand
        )
        b = yarn_fibers(straight(), spec, R_FIBER)
        centroid = b.points[b.ply == 0].mean(axis=0)  # (n_s, 3)
        angle = np.unwrap(np.arctan2(centroid[:, 2], centroid[:, 1]))
        x = centroid[:, 0]
        slope = np.polyfit(x, angle, 1)[0]  # rad per m
        assert 2 * math.pi / abs(slope) == pytest.approx(1e-3, rel=2e-3)
        assert np.sign(slope) == sign


def test_frames_orthonormal_and_circle_closes():
    t = np.linspace(0, 2 * np.pi, 200)
    circle = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1) * 2e-3
    tan, nor, bin_ = rotation_minimizing_frames(circle)
    for a, b_ in ((tan, nor), (tan, bin_), (nor, bin_)):
        assert np.abs(np.einsum("ij,ij->i", a, b_)).max() < 1e-9
    for v in (tan, nor, bin_):
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    # A planar circle has no torsion: the RMF normal returns to its start.
    assert np.linalg.norm(nor[0] - nor[-1]) < 1e-3


def test_bad_paths_and_specs_rejected():
    with pytest.raises(ValueError, match="at least 2 points"):
        as_polyline([[0, 0, 0]])
    with pytest.raises(ValueError, match="zero length"):
        as_polyline([[1, 1, 1], [1, 1, 1]])
    with pytest.raises(ValueError, match="NaN"):
        as_polyline([[0, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        as_polyline([[0, 0], [1, 0]])
    for field, value in (
        ("plies", 0),
        ("fibers_per_ply", -3),
        ("ply_pitch_m", 0.0),
        ("fiber_pitch_m", float("nan")),
        ("handedness", "X"),
        ("plies", 2.5),
    ):
        with pytest.raises(ValueError, match=field):
            YarnSpec(**{field: value})
    with pytest.raises(ValueError, match="fiber_radius_m"):
        yarn_fibers(straight(), YarnSpec(), -1e-6)


@pytest.mark.parametrize("pattern", sorted(WEAVE_PATTERNS))
def test_weave_over_under_follows_matrix_and_yarns_clear(pattern):
    """Measured on the generated centerlines: at every crossing the warp is above the
    weft exactly where the matrix says so, and no warp comes closer to a weft than
    twice the yarn radius (tolerance: 2 % of r, the polyline sampling)."""
    r = 1e-4
    weave = Weave(pattern=pattern, warps=7, wefts=6, spacing_m=3.5 * r, crimp_m=1.05 * r)
    warps, wefts = weave.warp_paths(), weave.weft_paths()
    rows, cols = WEAVE_PATTERNS[pattern].shape
    for j, warp in enumerate(warps):
        for i, weft in enumerate(wefts):
            zw = np.interp(i * weave.spacing_m, warp[:, 0], warp[:, 2])
            zf = np.interp(j * weave.spacing_m, weft[:, 1], weft[:, 2])
            assert (zw > zf) == bool(WEAVE_PATTERNS[pattern][i % rows, j % cols])
            assert zw == pytest.approx(-zf) and abs(zw) == pytest.approx(1.05 * r)
            dist = np.min(np.linalg.norm(warp[:, None] - weft[None], axis=2))
            assert dist >= 2 * r - 0.02 * r


def test_weave_matrices_have_their_textbook_floats():
    def longest_float(column):
        doubled = np.concatenate([column, column])
        best = run = 0
        for v in doubled:
            run = run + 1 if v else 0
            best = max(best, run)
        return min(best, len(column))

    assert longest_float(WEAVE_PATTERNS["plain"][:, 0]) == 1
    assert longest_float(WEAVE_PATTERNS["twill_2_1"][:, 0]) == 2
    assert longest_float(WEAVE_PATTERNS["twill_2_2"][:, 0]) == 2
    assert longest_float(WEAVE_PATTERNS["twill_3_1"][:, 0]) == 3
    assert longest_float(WEAVE_PATTERNS["satin_5"][:, 0]) == 4
    satin = WEAVE_PATTERNS["satin_5"]
    assert np.all(satin.sum(axis=0) == 4) and np.all(satin.sum(axis=1) == 4)
    assert set(WEAVE_LABELS) == set(WEAVE_PATTERNS)
    with pytest.raises(ValueError, match="unknown weave pattern 'jacquard'"):
        Weave(pattern="jacquard")
    with pytest.raises(ValueError, match="spacing_m"):
        Weave(spacing_m=0.0)


def test_physical_hair_params():
    undyed = physical_hair_params("polyester")
    assert undyed.absorption == (0.0, 0.0, 0.0)
    assert undyed.ior == pytest.approx((1.73 + 1.54) / 2)
    assert undyed.roughness == pytest.approx(math.tan(math.radians(3.1)))
    dyed = physical_hair_params("silk", "disperse_orange_3", 0.01)
    assert dyed.absorption[2] > dyed.absorption[0] >= 0.0


def _single_ply_radii(spec, n_samples_axis=0):
    """Fiber-centre radius / R_max of a one-ply yarn along +x, per fiber and sample."""
    b = yarn_fibers(straight(), spec, R_FIBER, seed=7)
    r_max = spec.ply_radius_m(R_FIBER) - R_FIBER
    return np.hypot(b.points[..., 1], b.points[..., 2]) / r_max, b


def test_radial_distribution_of_fiber_centres_fits_p_of_r():
    """Chi-square goodness of fit of the measured fiber-centre radii (no migration) to
    the areal density p(R) of Zhao et al. 2016, i.e. a radial density p(R) * R."""
    spec = YarnSpec(
        plies=1,
        fibers_per_ply=2000,
        density_epsilon=0.03,
        density_beta=0.4,
        migration_rho_min=1.0,
        migration_rho_max=1.0,
        loop_density_per_m=0.0,
    )
    radii, _ = _single_ply_radii(spec)
    r = radii[:, 0]
    edges = np.linspace(0.0, 1.0, 11)
    observed = np.histogram(r, edges)[0]
    fine = np.linspace(0.0, 1.0, 100_001)
    weight = spec.radial_density(fine) * fine
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (weight[1:] + weight[:-1]) * np.diff(fine))])
    expected = np.diff(np.interp(edges, fine, cdf / cdf[-1])) * len(r)
    chi2 = np.sum((observed - expected) ** 2 / expected)
    assert chi2 < 27.88  # chi-square 99.9 % quantile, 9 degrees of freedom
    # The fit is not vacuous: uniform-in-area radii would fail it.
    uniform = np.histogram(np.sqrt(np.random.default_rng(1).random(2000)), edges)[0]
    assert np.sum((uniform - expected) ** 2 / expected) > 27.88


def test_migration_spans_rho_min_to_rho_max():
    spec = YarnSpec(
        plies=1,
        fibers_per_ply=50,
        migration_rho_min=0.6,
        migration_rho_max=1.0,
        fiber_pitch_m=0.4e-3,
        samples_per_pitch=48,
        loop_density_per_m=0.0,
    )
    radii, _ = _single_ply_radii(spec)
    ratio = radii.min(axis=1) / radii.max(axis=1)
    # 4 mm / 0.4 mm pitch = 10 turns, s_i >= 1.1: every fiber passes through both
    # extremes; the sampled extremes are within 1 % of them.
    np.testing.assert_allclose(ratio, 0.6, atol=0.01)


def test_measured_fiber_twist_pitch():
    spec = YarnSpec(
        plies=1,
        fibers_per_ply=20,
        fiber_pitch_m=0.5e-3,
        handedness="Z",
        migration_rho_min=1.0,
        loop_density_per_m=0.0,
    )
    _, b = _single_ply_radii(spec)
    angle = np.unwrap(np.arctan2(b.points[..., 2], b.points[..., 1]), axis=1)
    x = b.points[0, :, 0].astype(np.float64)
    slopes = np.array([np.polyfit(x, a, 1)[0] for a in angle])
    # The fiber angle is measured in the ply's frame, which itself turns with the ply
    # twist: seen from the yarn axis a fiber turns at 1/0.5 + 1/2.5 turns per mm.
    expected_pitch = 1.0 / (1.0 / 0.5e-3 + 1.0 / spec.ply_pitch_m)
    np.testing.assert_allclose(2 * np.pi / -slopes, expected_pitch, rtol=1e-3)  # Z: negative


def test_yarn_is_deterministic_by_seed():
    a = yarn_fibers(straight(), YarnSpec(fibers_per_ply=10), R_FIBER, seed=3)
    b = yarn_fibers(straight(), YarnSpec(fibers_per_ply=10), R_FIBER, seed=3)
    c = yarn_fibers(straight(), YarnSpec(fibers_per_ply=10), R_FIBER, seed=4)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)


@pytest.mark.parametrize(
    "field,value",
    [
        ("density_epsilon", 0.6),
        ("migration_rho_min", 1.2),
        ("migration_s_max", 0.5),
        ("compression_radial", 1.5),
        ("density_beta", float("nan")),
    ],
)
def test_zhao_parameters_validated(field, value):
    with pytest.raises(ValueError, match=field):
        YarnSpec(**{field: value})


def test_loop_flyaway_count_per_length_within_poisson_error():
    """Count loops on the geometry (runs of samples beyond the ply radius) on a 50 mm
    yarn: the count is Poisson with mean density x length x plies; accept 4 sigma."""
    spec = YarnSpec(
        plies=1,
        fibers_per_ply=60,
        loop_density_per_m=400.0,
        loop_reach=1.5,
        ply_pitch_m=1.0,
        samples_per_pitch=256,
    )
    length = 50e-3
    b = yarn_fibers(straight(length), spec, R_FIBER, seed=11)
    ply_radius = spec.ply_radius_m(R_FIBER)
    beyond = np.hypot(b.points[..., 1], b.points[..., 2]) > 1.05 * ply_radius
    runs = int(np.sum(beyond[:, 1:] & ~beyond[:, :-1]) + np.sum(beyond[:, 0]))
    mean = spec.loop_density_per_m * length * spec.plies
    assert abs(runs - mean) <= 4 * np.sqrt(mean), (runs, mean)
    peak = np.hypot(b.points[..., 1], b.points[..., 2]).max()
    assert peak == pytest.approx(1.5 * ply_radius, rel=0.02)
    assert set(np.flatnonzero(beyond.any(axis=1))) <= set(np.flatnonzero(b.flyaway))


def test_overlapping_loops_lift_a_fiber_as_applied_one_by_one():
    """Three loops on one fiber, two of them overlapping, and one on a fiber not
    chosen: the radii equal each loop's r + (reach - r) cos^2(pi x) applied in turn
    (x the offset from its centre over the loop length, |x| < 1/2), within float
    rounding; only fibers with a chosen loop are flagged."""
    s = np.linspace(0.0, 10e-3, 401)
    loops = _Loops(np.array([2, 2, 2, 0]), np.array([3e-3, 4e-3, 8e-3, 5e-3]), 2e-3, 1e-4, 4, s)
    chosen = np.array([1, 2, 3])
    r = np.full((3, len(s)), 3e-5)
    expected = r.copy()
    for centre in (3e-3, 4e-3, 8e-3):
        x = (s - centre) / 2e-3
        window = np.where(np.abs(x) < 0.5, np.cos(np.pi * x) ** 2, 0.0)
        expected[1] += (1e-4 - expected[1]) * window
    flags = loops.lift(r, chosen)
    np.testing.assert_allclose(r, expected, rtol=1e-13, atol=0.0)
    assert list(flags) == [0, 1, 0] and np.all(r[[0, 2]] == 3e-5)


def test_yarn_along_a_closed_loop_meets_itself():
    """A yarn along a closed, non-planar loop: every fiber's last point equals its first
    (pitches rounded to whole turns, frame holonomy spread along the loop)."""
    t = np.linspace(0.0, 2.0 * np.pi, 400)
    loop = np.stack([np.cos(t), np.sin(t), 0.3 * np.sin(2 * t)], axis=1) * 3e-3
    loop[-1] = loop[0]
    spec = YarnSpec(plies=3, fibers_per_ply=20, loop_density_per_m=0.0)
    b = yarn_fibers(loop, spec, R_FIBER, seed=2)
    gap = np.linalg.norm(b.points[:, -1] - b.points[:, 0], axis=1)
    assert gap.max() < 1e-3 * R_FIBER
    # An open path of the same shape does not close (the check is not vacuous).
    open_path = loop[:-5]
    b_open = yarn_fibers(open_path, spec, R_FIBER, seed=2)
    assert np.linalg.norm(b_open.points[:, -1] - b_open.points[:, 0], axis=1).min() > R_FIBER


def hair_bundle(seed, length=50e-3, density=400.0):
    spec = YarnSpec(
        plies=1,
        fibers_per_ply=10,
        hair_density_per_m=density,
        hair_reach=2.5,
        hair_start=0.9,
        loop_density_per_m=0.0,
    )
    return spec, yarn_hairs(straight(length), spec, R_FIBER, seed=seed)


def test_hair_flyaway_count_per_length_within_poisson_error():
    """Count, on the geometry, short curves rooted inside the ply whose tips stand out
    beyond 2 ply radii; over 10 seeds the total is Poisson with mean 10 x 400/m x 50 mm."""
    total = 0
    for seed in range(10):
        spec, hairs = hair_bundle(seed)
        ply_r = spec.ply_radius_m(R_FIBER)
        radial = np.hypot(hairs.points[..., 1], hairs.points[..., 2])
        rooted = radial[:, 0] <= ply_r * (1 + 1e-5)
        standing = radial[:, -1] >= 2.0 * ply_r
        total += int(np.sum(rooted & standing))
        assert np.all(np.diff(radial, axis=1) > 0)  # hairs leave the ply monotonically
        assert np.all(hairs.flyaway == 2)
    mean = 10 * 400.0 * 50e-3
    assert abs(total - mean) <= 5 * math.sqrt(mean)


def test_hairs_are_deterministic_and_follow_a_closed_loop():
    _, a = hair_bundle(3)
    _, b = hair_bundle(3)
    assert np.array_equal(a.points, b.points)
    t = np.linspace(0, 2 * np.pi, 300)
    loop = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1) * 3e-3
    loop[-1] = loop[0]
    spec = YarnSpec(plies=2, fibers_per_ply=10, hair_density_per_m=300.0)
    hairs = yarn_hairs(loop, spec, R_FIBER, seed=1)
    assert hairs.fiber_count > 0 and np.all(np.isfinite(hairs.points))
    # Every hair point stays within reach of the circle it grows from.
    ring = np.abs(np.hypot(hairs.points[..., 0], hairs.points[..., 1]) - 3e-3)
    dist = np.hypot(ring, hairs.points[..., 2])
    reach = spec.ply_offset_m(R_FIBER) + 1.2 * spec.hair_reach * spec.ply_radius_m(R_FIBER)
    assert dist.max() <= reach * 1.01


def test_default_yarn_per_fiber_and_bundles():
    from fibercloth_addon.core.fiber.fibers import FIBERS

    for name in FIBERS:
        spec = default_yarn(name)
        assert spec.plies >= 1
    assert (default_yarn("silk").plies, default_yarn("silk").fibers_per_ply) == (3, 90)  # [AL16]
    assert default_yarn("wool").hair_density_per_m > default_yarn("silk").hair_density_per_m
    with pytest.raises(ValueError, match="fiber_type"):
        default_yarn("nylon")
    with pytest.raises(ValueError, match="hair_reach"):
        YarnSpec(hair_start=0.9, hair_reach=0.5)
    bundles = yarn_bundles(straight(20e-3), default_yarn("cotton", fibers_per_ply=10), R_FIBER)
    assert [int(b.flyaway.max()) for b in bundles] == [1, 2]
    no_hair = yarn_bundles(straight(), YarnSpec(hair_density_per_m=0.0, fibers_per_ply=5), R_FIBER)
    assert len(no_hair) == 1


def test_weave_centre_is_the_middle_of_the_yarn_grid():
    """Warps sit at y = i s (i < warps), wefts at x = j s (j < wefts), each running half
    a spacing past the last crossing, crimped symmetrically about z = 0."""
    w = Weave(pattern="twill_2_1", warps=5, wefts=3, spacing_m=1e-3, crimp_m=1e-4)
    np.testing.assert_allclose(w.centre_m(), (1e-3, 2e-3, 0.0), atol=1e-12)
