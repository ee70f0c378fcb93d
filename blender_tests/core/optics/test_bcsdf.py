"""Baked tables: reciprocity, convergence, symmetry folding, energy, cache (no bpy)."""

import math
from pathlib import Path

import numpy as np
import pytest

from fibercloth_addon.core.fiber.crosssection import cross_sections
from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.optics.baking import (
    BakeInputs,
    bake,
    bake_steps,
    cached_table,
    optics_for,
)
from fibercloth_addon.core.optics.quality import Quality
from fibercloth_addon.core.optics.table_trace import trace_table
from fibercloth_addon.core.optics.tables import Table
from fibercloth_addon.core.optics.tracer import Optics
from fibercloth_addon.core.optics.volume_scattering import volume_scattering

ROUGH = Optics(1.55, 1.55, math.tan(math.radians(25.0)), (0.5, 1.0, 2.0))


@pytest.fixture(scope="module")
def round_table():
    return trace_table(
        cross_sections()["polyester_round"], ROUGH, Quality(16, 32, 1, 100_000), seed=3, workers=1
    )


def test_reciprocity_within_noise(round_table):
    """S(a -> -b) = S(b -> -a): theta_i nodes sit at exit-bin centres, so node a's
    exit bin at -theta_b (index n/2 - 1 - b) pairs with node b's bin at -theta_a."""
    t = round_table
    half = t.n_theta_o // 2
    z = []
    for a in range(len(t.theta_i)):
        for b in range(a + 1, len(t.theta_i)):
            s_ab = t.values[a, 0, half - 1 - b, :, 0]
            s_ba = t.values[b, 0, half - 1 - a, ::-1, 0]
            sigma = np.hypot(
                t.stderr[a, 0, half - 1 - b, :, 0], t.stderr[b, 0, half - 1 - a, ::-1, 0]
            )
            ok = sigma > 0
            z.append((s_ab - s_ba)[ok] / sigma[ok])
    z = np.concatenate(z)
    assert np.max(np.abs(z)) < 5.0
    assert 0.5 < np.mean(z**2) < 1.5  # chi^2 per bin ~ 1: differences are noise


def test_energy_equals_albedo_times_projected_width(round_table):
    t = round_table
    theta_o, _ = t.exit_bin_centres()
    energy = (
        np.sum(t.values * np.cos(theta_o)[None, None, :, None, None], axis=(2, 3))
        * t.bin_solid_angle()
    )
    np.testing.assert_allclose(energy, t.albedo * t.width[..., None], rtol=1e-5)
    np.testing.assert_allclose(t.width, 1.0, atol=2e-3)  # a disc of unit diameter
    np.testing.assert_allclose(t.orders.sum(axis=0), t.values, rtol=1e-5, atol=1e-7)


def test_error_falls_as_one_over_sqrt_n():
    section = cross_sections()["polyester_round"]
    reference = trace_table(section, ROUGH, Quality(4, 16, 1, 512_000), seed=100, workers=1)
    budgets = np.array([2_000, 8_000, 32_000])
    errors = []
    for n in budgets:
        t = trace_table(section, ROUGH, Quality(4, 16, 1, int(n)), seed=int(n), workers=1)
        errors.append(np.abs(t.values - reference.values).sum() / reference.values.sum())
    slope = np.polyfit(np.log(budgets), np.log(errors), 1)[0]
    assert -0.65 < slope < -0.35, (slope, errors)


def test_eval_folds_symmetry_and_hits_stored_nodes():
    t = trace_table(
        cross_sections()["polyester_trilobal"],
        Optics(1.73, 1.54, 0.1),
        Quality(8, 16, 7, 3000),
        seed=1,
        workers=1,
    )
    assert t.psi.max() == pytest.approx(math.pi / 3)  # 3-fold + mirror: [0, 60 deg]
    theta_o, phi_o = t.exit_bin_centres()
    to, po = np.meshgrid(theta_o, phi_o, indexing="ij")
    np.testing.assert_allclose(t.eval(t.theta_i[1], t.psi[2], to, po), t.values[1, 2], rtol=1e-6)
    psi = 0.3
    base = t.eval(0.5, psi, to, po)
    np.testing.assert_allclose(t.eval(0.5, psi + 2 * math.pi / 3, to, po), base, rtol=1e-6)
    np.testing.assert_allclose(t.eval(0.5, -psi, to, -po), base, rtol=1e-6)  # mirror
    np.testing.assert_allclose(t.eval(-0.5, psi, -to, po), base, rtol=1e-6)  # z flip
    assert np.all(np.isfinite(t.eval(math.radians(89.99), 7.0, 1.5, -3.1)))


def test_bake_caches_by_content_hash(tmp_path):
    q = Quality(8, 16, 3, 2000)
    first = bake(
        BakeInputs("silk", "disperse_orange_3", 0.01, quality=q, cache_dir=tmp_path), workers=1
    )
    second = bake(
        BakeInputs("silk", "disperse_orange_3", 0.01, quality=q, cache_dir=tmp_path), workers=1
    )
    assert (first.meta["cache"], second.meta["cache"]) == ("miss", "hit")
    np.testing.assert_array_equal(first.values, second.values)
    other = bake(
        BakeInputs("silk", "disperse_orange_3", 0.02, quality=q, cache_dir=tmp_path), workers=1
    )
    assert other.meta["cache"] == "miss" and other.meta["key"] != first.meta["key"]
    assert len(list(tmp_path.glob("bcsdf-*.npz"))) == 2
    # Two processes give the very same table (per-incidence seeds).
    two = trace_table(
        cross_sections()["silk_triangular"],
        optics_for(
            get_fiber("silk"), "disperse_orange_3", 0.01, cross_sections()["silk_triangular"]
        ),
        q,
        seed=0,
        workers=2,
    )
    np.testing.assert_array_equal(two.values, first.values)


def test_interrupted_bake_leaves_no_cache_entry(tmp_path):
    def interrupt(fraction):
        if fraction > 0.3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bake(
            BakeInputs("cotton", quality=Quality(8, 16, 3, 1000), cache_dir=tmp_path),
            workers=1,
            progress=interrupt,
        )
    assert list(tmp_path.iterdir()) == []


def test_table_save_load_round_trip(tmp_path, round_table):
    path = round_table.save(tmp_path / "t.npz")
    loaded = Table.load(path)
    np.testing.assert_array_equal(loaded.values, round_table.values)
    assert loaded.meta["quality"] == round_table.meta["quality"]
    assert not any(p.name.startswith(".tmp-") for p in Path(tmp_path).iterdir())


def test_bake_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="unknown quality"):
        bake(BakeInputs("silk", quality="ultra", cache_dir=tmp_path))
    with pytest.raises(ValueError, match="seed"):
        bake(BakeInputs("silk", quality="draft", seed=-1, cache_dir=tmp_path))
    with pytest.raises(ValueError, match="depth_of_shade"):
        bake(
            BakeInputs("silk", "disperse_red_1", float("nan"), quality="draft", cache_dir=tmp_path)
        )
    with pytest.raises(ValueError, match="unknown cross_section"):
        bake(BakeInputs("silk", cross_section="square", quality="draft", cache_dir=tmp_path))


def synthetic_table(exit_phi_bin: int) -> Table:
    """One incidence (theta_i = 0, psi = 0), all energy in one exit bin at theta_o ~ 0."""
    n_t, n_p = 16, 32
    values = np.zeros((1, 1, n_t, n_p, 3))
    values[0, 0, n_t // 2, exit_phi_bin] = 1.0
    return Table(
        theta_i=np.array([0.0]),
        psi=np.array([0.0]),
        values=values,
        orders=np.zeros((4,) + values.shape),
        stderr=np.zeros_like(values),
        albedo=np.full((1, 1, 3), 0.7),
        albedo_orders=np.zeros((4, 1, 1, 3)),
        width=np.ones((1, 1)),
        meta={},
    )


def clear_table(section: str, eta_parallel: float, eta_perp: float, roughness: float) -> Table:
    """A small table of a non-absorbing fiber (8 x 16 exit bins, 20 000 rays a node)."""
    optics = Optics(eta_parallel, eta_perp, roughness, (0.0, 0.0, 0.0))
    return trace_table(cross_sections()[section], optics, Quality(8, 16, 1, 20_000), 1, 1)


def test_volume_scattering_mean_cosine_and_albedo():
    """Light from +x (phi_i = 0): exit straight through (phi_o ~ pi) is forward
    scattering, g = cos of the bin centre's offset; exit back toward the light gives the
    opposite. A smooth clear fiber's albedo is 1 (energy conservation)."""
    n_t, n_p = 16, 32
    forward = synthetic_table(n_p - 1)  # bin centre at phi = pi - pi/32
    albedo, g = volume_scattering(forward)
    theta_c = math.asin(1.0 / n_t)  # centre of the first bin above 0
    assert g == pytest.approx(math.cos(theta_c) * math.cos(math.pi / n_p), rel=1e-9)
    assert albedo == pytest.approx((0.7, 0.7, 0.7))
    assert volume_scattering(synthetic_table(n_p // 2))[1] == pytest.approx(-g, rel=1e-9)
    clear = clear_table("polyester_round", 1.55, 1.55, 0.1)
    albedo, g = volume_scattering(clear)
    np.testing.assert_allclose(albedo, 1.0, atol=1e-6)
    assert 0.0 < g < 1.0  # fibers scatter mostly forward (TT)


def test_a_clear_scaled_fiber_keeps_every_hit_s_energy_far_field_or_guided():
    """Conservation: a non-absorbing wool fiber (cuticle tilt) loses no energy, so per
    incidence the far field's albedo plus the energy guided along the fiber is 1 but
    for the paths the tracer reports lost to round-off (``stats.lost``, each 1 / hits
    of an incidence; none capped here); the guided share is real (grazing light is
    ratcheted along the axis), and the volume's albedo, which counts it, is 1."""
    clear = clear_table("wool", 1.553, 1.542, 0.09)
    stats = clear.meta["stats"]
    assert stats["capped"] == 0
    per_incidence = stats["hits"] / clear.guided.size
    deficit = (1.0 - (clear.albedo + clear.guided[..., None])) * per_incidence
    assert np.all(deficit >= -1e-3) and deficit[..., 0].sum() <= stats["lost"] + 1e-2
    assert clear.guided.max() > 0.05 and clear.albedo.min() < 0.95
    albedo, _ = volume_scattering(clear)
    np.testing.assert_allclose(albedo, 1.0, atol=(stats["lost"] + 1) / stats["hits"])


def test_cached_table_never_traces(tmp_path):
    assert cached_table(BakeInputs("polyester", cache_dir=tmp_path, quality="draft")) is None
    assert list(tmp_path.iterdir()) == []


def test_interrupted_bakes_leave_no_cache_entry(tmp_path):
    """A bake stopped by its progress callback (Ctrl-C) or a step-wise bake closed
    early (ESC in the UI) writes nothing; the step-wise bake run to the end equals the
    one-shot bake exactly and caches it."""
    draft = Quality(8, 16, 1, 3000)

    def interrupt(fraction):
        if fraction > 0.3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bake(
            BakeInputs("polyester", quality=draft, cache_dir=tmp_path),
            workers=1,
            progress=interrupt,
        )
    steps = bake_steps(BakeInputs("polyester", quality=draft, cache_dir=tmp_path))
    next(steps)
    steps.close()
    assert list(tmp_path.iterdir()) == []
    steps = bake_steps(BakeInputs("polyester", quality=draft, cache_dir=tmp_path))
    fractions = []
    try:
        while True:
            fractions.append(next(steps))
    except StopIteration as done:
        stepped = done.value
    assert fractions[-1] == 1.0 and stepped.meta["cache"] == "miss"
    assert bake(BakeInputs("polyester", quality=draft, cache_dir=tmp_path)).meta["cache"] == "hit"
    one_shot = bake(BakeInputs("polyester", quality=draft, cache_dir=tmp_path / "fresh"), workers=2)
    assert one_shot.meta["cache"] == "miss"
    np.testing.assert_array_equal(one_shot.values, stepped.values)
