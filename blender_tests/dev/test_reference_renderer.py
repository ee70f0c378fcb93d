"""The reference renderer (fibercloth_dev.reference) checked before it is trusted:
its BCSDF is the psi-averaged table, its exit sampling is a normalised density that
its samples follow, a single fiber renders the table's own value, and a white furnace
of non-absorbing fibers stays white through many bounces. Renders run in one separate
process (``render_in_subprocess``) per test."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.optics.baking import BakeInputs, bake
from fibercloth_addon.core.optics.chiang import ChiangParams
from fibercloth_addon.core.optics.fit import psi_weights
from fibercloth_addon.core.optics.quality import Quality, sin_theta_centres
from fibercloth_addon.core.textile.swatch import default_path
from fibercloth_addon.core.textile.yarn import default_yarn, yarn_fibers
from fibercloth_dev.reference.render import direction_from_angles, fiber_angles
from fibercloth_dev.reference.scene import (
    ReferenceScene,
    catmull_rom_polylines,
    render_in_subprocess,
)
from fibercloth_dev.reference.table_bcsdf import UNIFORM_FRACTION, TableBCSDF

WOOL_LIKE = ChiangParams(0.25, 0.45, 0.06, 1.55, (0.2, 0.6, 1.5))  # tilted: not z-symmetric


def fiber_direction(theta: float, phi: float) -> np.ndarray:
    """World direction at fiber-frame angles; the test fiber lies along world x."""
    return np.array(
        [math.sin(theta), math.cos(theta) * math.cos(phi), math.cos(theta) * math.sin(phi)]
    )


def looking_from(view: np.ndarray, distance: float = 5.0) -> np.ndarray:
    """Camera-to-world matrix of a camera at ``view * distance`` looking at the origin."""
    z = view / np.linalg.norm(view)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, z * distance
    return m


def straight_fiber_scene(table, view, sun, irradiance, background, **settings) -> ReferenceScene:
    """One straight fiber (radius 0.1, along x from -3 to 3), orthographic camera."""
    n = 16
    points = np.stack([np.linspace(-3.0, 3.0, n), np.zeros(n), np.zeros(n)], 1)
    return ReferenceScene(
        points=points,
        radius=np.full(n, 0.1),
        curve_sizes=np.array([n]),
        curve_table=np.array([0]),
        tables=[table],
        camera_to_world=looking_from(view),
        camera_type="ORTHO",
        camera_size=0.8,
        width=40,
        height=40,
        sun_direction=sun,
        sun_irradiance=np.full(3, irradiance),
        sun_angle=1e-5,
        background=np.full(3, background),
        **settings,
    )


@pytest.fixture(scope="module")
def trilobal_table(tmp_path_factory):
    """A small real bake: polyester, trilobal (3-fold, mirror-symmetric), dyed."""
    q = Quality(8, 16, 3, 3000)
    folder = tmp_path_factory.mktemp("bake")
    return bake(
        BakeInputs(
            "polyester", "disperse_red_1", 0.01, "polyester_trilobal", quality=q, cache_dir=folder
        ),
        workers=1,
    )


def test_table_bcsdf_is_the_rotation_average_of_the_baked_table(trilobal_table):
    """At every incidence node and exit-bin centre the renderer's S is the average of
    ``Table.eval`` over the stored psi nodes (trapezoid weights) and their mirror
    images phi_o -> -phi_o, computed here from ``Table.eval`` itself, per unit of the
    psi-averaged projected width (``Table.width``); ``width`` is its mean."""
    table = trilobal_table
    bcsdf = TableBCSDF.from_table(table, reciprocal=False)
    theta_o, phi_o = table.exit_bin_centres()
    ti, to, po = np.meshgrid(table.theta_i, theta_o, phi_o, indexing="ij")
    weights, mirror = psi_weights(table)
    assert mirror
    expected = sum(
        w * 0.5 * (table.eval(ti, psi, to, po) + table.eval(ti, psi, to, -po))
        for w, psi in zip(weights, table.psi, strict=True)
    )
    width = table.width @ weights
    expected /= width[:, None, None, None]
    got = bcsdf.eval(np.sin(ti).ravel(), np.sin(to).ravel(), po.ravel()).reshape(expected.shape)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)
    assert width.min() <= bcsdf.width <= width.max() and bcsdf.width > 1.0


def test_table_bcsdf_scatters_the_traced_albedo_per_intercepted_width(tmp_path):
    """Per unit of the width it intercepts, a fiber scatters its albedo: for an undyed
    (non-absorbing) polyester trilobal bake the renderer's sum of S cos(theta_o) dw at
    every incidence equals the width-weighted psi mean of the tracer's own albedo
    (counted leaving rays) to 1e-5, and never exceeds 1 (the raw table, per unit
    nominal diameter, exceeds it by W / D)."""
    q = Quality(8, 16, 3, 3000)
    table = bake(
        BakeInputs("polyester", None, 0.0, "polyester_trilobal", quality=q, cache_dir=tmp_path)
    )
    bcsdf = TableBCSDF.from_table(table, reciprocal=False)
    n_t, n_p = bcsdf.exit_shape
    cos_o = np.sqrt(1.0 - sin_theta_centres(n_t) ** 2)
    energy = (bcsdf.values * cos_o[None, :, None, None]).sum(axis=(1, 2)) * table.bin_solid_angle()
    weights, _ = psi_weights(table)
    albedo = (
        np.einsum("j,ij,ijc->ic", weights, table.width, table.albedo)
        / (table.width @ weights)[:, None]
    )
    np.testing.assert_allclose(energy, albedo, rtol=1e-5)
    assert energy.max() <= 1.0 + 1e-6  # the table stores float32
    raw = TableBCSDF.from_table(table, reciprocal=False).values * bcsdf.width
    assert (raw * cos_o[None, :, None, None]).sum(axis=(1, 2)).max() * table.bin_solid_angle() > 1.0


def test_reciprocal_table_is_symmetric_and_the_mean_of_both_orderings(trilobal_table):
    """S(a -> b, phi) = S(b -> a, -phi) at every pair of bin centres, equal to the mean
    of the table's two orderings there; and the traced table itself is reciprocal to
    within a few of its standard errors on average (what the symmetrising removes is
    noise, not physics)."""
    plain = TableBCSDF.from_table(trilobal_table, reciprocal=False)
    sym = TableBCSDF.from_table(trilobal_table)
    n_t, n_p = sym.exit_shape
    c = sin_theta_centres(n_t)
    phi = -math.pi + (np.arange(n_p) + 0.5) * 2.0 * math.pi / n_p
    a, b, p = (x.ravel() for x in np.meshgrid(c, c, phi, indexing="ij"))
    np.testing.assert_allclose(sym.eval(a, b, p), sym.eval(b, a, -p), rtol=1e-12, atol=1e-15)
    mean = 0.5 * (plain.eval(a, b, p) + plain.eval(b, a, -p))
    np.testing.assert_allclose(sym.eval(a, b, p), mean, rtol=1e-12, atol=1e-15)
    asymmetry = np.abs(plain.eval(a, b, p) - plain.eval(b, a, -p)).mean()
    stderr = float(trilobal_table.stderr.mean())
    assert asymmetry < 4.0 * stderr, (asymmetry, stderr)


@pytest.mark.parametrize("make", ["closure", "table"])
def test_exit_sampling_is_a_normalised_density_its_samples_follow(make, trilobal_table):
    """The sampler's density integrates to 1 over the sphere (linear in sin(theta)
    between the bin centres and held beyond the outer ones, so the sum of its values at
    the centres times the bins' areas is exact), and 200 000 drawn directions fill the
    bins in proportion to it: every bin's count within 5 standard deviations of the
    binomial expectation (each bin's mass exact from its two halves' midpoints, on
    each of which the density is linear)."""
    bcsdf = (
        TableBCSDF.from_closure(WOOL_LIKE, 16, 32)
        if make == "closure"
        else TableBCSDF.from_table(trilobal_table)
    )
    n_t, n_p = bcsdf.exit_shape
    sin_c = sin_theta_centres(n_t)
    phi_c = -math.pi + (np.arange(n_p) + 0.5) * 2.0 * math.pi / n_p
    rng = np.random.default_rng(3)
    for sin_known in (0.1, -0.6, 0.93):
        s, p = (a.ravel() for a in np.meshgrid(sin_c, phi_c, indexing="ij"))
        density = bcsdf.pdf(np.full(s.size, sin_known), s, p)
        assert abs(density.sum() * (2.0 / n_t) * (2.0 * math.pi / n_p) - 1.0) < 1e-9
        n = 200_000
        sin_w, phi_w, pdf = bcsdf.sample(np.full(n, sin_known), rng)
        np.testing.assert_allclose(pdf, bcsdf.pdf(np.full(n, sin_known), sin_w, phi_w))
        to = np.clip(((sin_w + 1.0) * 0.5 * n_t).astype(int), 0, n_t - 1)
        po = np.clip(((phi_w + math.pi) / (2 * math.pi) * n_p).astype(int), 0, n_p - 1)
        counts = np.bincount(to * n_p + po, minlength=n_t * n_p)
        quarter = 0.5 / n_t  # half a half-bin, in sin(theta)
        halves = [bcsdf.pdf(np.full(s.size, sin_known), s + d, p) for d in (-quarter, quarter)]
        expected = n * 0.5 * (halves[0] + halves[1]) * (2.0 / n_t) * (2.0 * math.pi / n_p)
        sigma = np.sqrt(expected * (1.0 - expected / n)) + 1.0
        assert np.all(np.abs(counts - expected) <= 5.0 * sigma)


@pytest.mark.parametrize("make", ["table", "folded", "closure"])
def test_a_sampled_bounce_weighs_the_integral_of_what_it_evaluates(make, trilobal_table):
    """A bounce draws the direction light arrives from, w, in proportion to the S(w ->
    v) it then evaluates, so its weight S cos(theta_w) / pdf (RGB mean) is at most that
    integral over w times cos(theta_w) over the table's share of the draws: checked on
    100 000 draws at random known directions, each against its own bound, the integral
    by an exact quadrature (the density's two half-bin midpoints per exit bin), for the
    reciprocal table, the z-folded raw one and a closure. Drawing from the exit row of
    v's incidence instead weighed bounces up to 23 on the polyester bench table."""
    bcsdf = {
        "closure": TableBCSDF.from_closure(WOOL_LIKE, 16, 32),
        "table": TableBCSDF.from_table(trilobal_table),
        "folded": TableBCSDF.from_table(trilobal_table, reciprocal=False),
    }[make]
    n_t, n_p = bcsdf.exit_shape
    rng = np.random.default_rng(7)
    n = 100_000
    sin_v = rng.uniform(-1.0, 1.0, n)
    sin_w, phi_w, pdf = bcsdf.sample(sin_v, rng)
    weight = bcsdf.eval(sin_w, sin_v, phi_w).mean(axis=1) * np.sqrt(1.0 - sin_w**2) / pdf
    quarters = -1.0 + (np.arange(2 * n_t) + 0.5) / n_t
    phis = -math.pi + (np.arange(n_p) + 0.5) * 2.0 * math.pi / n_p
    q, ph = (a.ravel() for a in np.meshgrid(quarters, phis, indexing="ij"))
    centres = sin_theta_centres(n_t)
    integral = np.array(
        [
            bcsdf.eval(q, np.full(q.size, c), ph).mean(axis=1).sum()
            * (1.0 / n_t)
            * (2 * math.pi / n_p)
            for c in centres
        ]
    )
    exit_bin = np.clip(((sin_v + 1.0) * 0.5 * n_t).astype(int), 0, n_t - 1)
    np.testing.assert_allclose(bcsdf.column_integral(centres), integral, rtol=1e-9)
    bound = integral[exit_bin] * np.sqrt(1.0 - sin_w**2) / (1.0 - UNIFORM_FRACTION)
    assert np.all(weight <= bound * (1.0 + 1e-9)), float(np.max(weight / bound))
    assert weight.max() < 3.0, float(weight.max())


def test_fiber_frame_angles_round_trip():
    """A direction built from (sin theta, phi) about a fiber reads back the same."""
    rng = np.random.default_rng(0)
    t = rng.normal(size=(500, 3))
    t /= np.linalg.norm(t, axis=1)[:, None]
    ref = rng.normal(size=(500, 3))
    sin_w, phi_w = rng.uniform(-0.99, 0.99, 500), rng.uniform(-math.pi, math.pi, 500)
    w = direction_from_angles(t, ref, sin_w, phi_w)
    ref_unit = ref / np.linalg.norm(ref, axis=1)[:, None]
    _, sin_back, phi_back = fiber_angles(t, ref_unit, w)
    np.testing.assert_allclose(sin_back, sin_w, atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (phi_back - phi_w))), 0.0, atol=1e-7)


def test_catmull_rom_curves_pass_through_their_points():
    """Cycles' curve through the control points: the subdivided polyline keeps them
    and its midpoints follow the uniform Catmull-Rom formula."""
    p = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 1]], float)
    pts, rad, sizes = catmull_rom_polylines(p, np.arange(4.0) + 1, np.array([4]), 2)
    assert sizes.tolist() == [7]
    np.testing.assert_allclose(pts[::2], p)
    np.testing.assert_allclose(rad[::2], [1, 2, 3, 4])
    mid = 0.5 * (p[1] + p[2]) + (p[1] - p[0] + p[2] - p[3]) / 16.0  # Catmull-Rom at s = 1/2
    np.testing.assert_allclose(pts[3], mid)


def test_one_fiber_renders_its_table(tmp_path, trilobal_table):
    """A single fiber lit by a (near-point) sun, seen from (theta_o, phi_o), single
    scattering: the mean over the fiber's pixels is E cos(theta_i) S of the renderer's
    table, for a tilted closure (light from both sides of the fiber normal, grazing
    60 degrees) and the baked trilobal table. The sun's 1e-5 rad disc is the only
    randomness: agreement to 1e-3."""
    cases = [
        (TableBCSDF.from_closure(WOOL_LIKE, 24, 48), 0.3, -0.3, 0.4),
        (TableBCSDF.from_closure(WOOL_LIKE, 24, 48), -0.5, 0.2, 2.5),
        (TableBCSDF.from_closure(WOOL_LIKE, 24, 48), 1.05, -1.0, 2.5),
        (TableBCSDF.from_table(trilobal_table), 0.4, -0.2, math.pi - 0.1),
        (TableBCSDF.from_table(trilobal_table), -0.45, -0.3, 0.5),  # folded: z-symmetry
    ]
    scenes = [
        straight_fiber_scene(
            table,
            fiber_direction(to, po),
            fiber_direction(ti, 0.0),
            irradiance=1.0,
            background=0.0,
            samples=4,
            max_depth=1,
        )
        for table, ti, to, po in cases
    ]
    for (table, ti, to, po), result in zip(
        cases, render_in_subprocess(scenes, tmp_path), strict=True
    ):
        measured = result["mean"].reshape(-1, 3).sum(axis=0) / result["coverage"].sum()
        expected = (
            math.cos(ti)
            * table.eval(np.array([math.sin(ti)]), np.array([math.sin(to)]), np.array([po]))[0]
        )
        np.testing.assert_allclose(measured, expected, rtol=1e-3)


def test_white_furnace_on_a_yarn_stays_white(tmp_path):
    """120 fibers of a plied yarn with a non-absorbing, reciprocal, non-uniform BCSDF
    S = (1 + 0.5 cos phi + 0.4 sin theta_i sin theta_o) / pi^2 (it integrates to 1
    against cos theta_o over the sphere for every incidence) in a uniform white world:
    energy is conserved through every bounce, so each pixel the yarn covers is 1. The
    mean over fully covered pixels within 4 standard errors (from the sample spread)."""
    n = 24
    s = sin_theta_centres(n)
    phi = -math.pi + (np.arange(2 * n) + 0.5) * math.pi / n
    si, so, ph = np.meshgrid(s, s, phi, indexing="ij")
    values = ((1.0 + 0.5 * np.cos(ph) + 0.4 * si * so) / math.pi**2)[..., None] * np.ones(3)
    table = TableBCSDF(s, values, False)
    bundle = yarn_fibers(default_path(1e-3), default_yarn("polyester", fibers_per_ply=40), 6e-6, 1)
    points = bundle.points.reshape(-1, 3).astype(np.float64)
    low, high = points.min(axis=0), points.max(axis=0)
    camera = np.eye(4)
    camera[:3, 3] = 0.5 * (low + high) + np.array([0.0, 0.0, 5e-3])
    scene = ReferenceScene(
        points=points,
        radius=np.repeat(bundle.radius_m, bundle.points.shape[1]).astype(np.float64),
        curve_sizes=np.full(bundle.fiber_count, bundle.points.shape[1]),
        curve_table=np.zeros(bundle.fiber_count, int),
        tables=[table],
        camera_to_world=camera,
        camera_type="ORTHO",
        camera_size=float(high[0] - low[0]) * 0.3,
        width=40,
        height=40,
        sun_direction=np.array([0.0, 0.0, 1.0]),
        sun_irradiance=np.zeros(3),
        sun_angle=0.01,
        background=np.ones(3),
        samples=96,
        max_depth=512,
    )
    (result,) = render_in_subprocess([scene], tmp_path)
    full = result["coverage"] > 0.999
    assert full.sum() > 300
    mean = result["mean"][full].mean(axis=0)
    stderr = np.sqrt((result["stderr"][full] ** 2).sum(axis=0)) / full.sum()
    assert np.all(np.abs(mean - 1.0) <= 4.0 * stderr), (mean, stderr)
