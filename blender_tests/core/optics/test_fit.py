"""Fitting the Chiang closure: recovery of known parameters, cache, optimizer."""

import numpy as np
import pytest

from fibercloth_addon.core.base.optimize import nelder_mead
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.optics.baking import BakeInputs
from fibercloth_addon.core.optics.chiang import ChiangParams, longitudinal_variance
from fibercloth_addon.core.optics.fit import (
    FIBER_LOBES,
    TableErrorModel,
    fit_fiber,
    fit_table,
    ior_bounds,
    physical_default,
    psi_average,
    psi_weights,
    roughness_for_lobe_width,
)
from fibercloth_addon.core.optics.quality import Quality
from fibercloth_addon.core.optics.tables import Table


def closure_table(params, n_t=12, n_p=24):
    """A table whose values are the closure itself (bin-averaged as the fit sees it)."""
    theta_i = np.arcsin(-1.0 + (np.arange(n_t) + 0.5) * 2.0 / n_t)[n_t // 2 :]
    empty = Table(
        theta_i=theta_i,
        psi=np.zeros(1),
        values=np.zeros((len(theta_i), 1, n_t, n_p, 3)),
        orders=np.zeros((4, len(theta_i), 1, n_t, n_p, 3)),
        stderr=np.zeros((len(theta_i), 1, n_t, n_p, 3)),
        albedo=np.zeros((len(theta_i), 1, 3)),
        albedo_orders=np.zeros((4, len(theta_i), 1, 3)),
        width=np.ones((len(theta_i), 1)),
        meta={"key": f"synthetic-{params.roughness}"},
    )
    values = TableErrorModel(empty).closure(params)
    return Table(**{**empty.__dict__, "values": values})


def test_fit_recovers_the_parameters_of_a_closure_table(tmp_path):
    truth = ChiangParams(0.3, 0.45, 0.03, 1.6, (0.2, 0.5, 1.0))
    table = closure_table(truth)
    start = ChiangParams(0.2, 0.3, 0.0, 1.5, truth.absorption)
    result = fit_table(table, start, cache_dir=tmp_path, max_evaluations=220, ior_range=(1.4, 1.8))
    assert result.default_error > 0.1
    assert result.error < 0.02 and result.error < 0.1 * result.default_error
    assert result.params.roughness == pytest.approx(0.3, abs=0.03)
    assert result.params.radial_roughness == pytest.approx(0.45, abs=0.05)
    again = fit_table(table, start, cache_dir=tmp_path, max_evaluations=220, ior_range=(1.4, 1.8))
    assert again.cache == "hit" and again.params == result.params


def test_nelder_mead_finds_a_quadratic_minimum():
    x, f, n = nelder_mead(
        lambda x: float(np.sum((x - np.array([1.0, -2.0, 0.5])) ** 2)),
        np.zeros(3),
        max_evaluations=400,
        tolerance=1e-12,
    )
    np.testing.assert_allclose(x, [1.0, -2.0, 0.5], atol=1e-4)
    assert n <= 400


def psi_table(mirror: bool, n_psi: int = 5, n_t: int = 4, n_p: int = 8):
    """A table linear in psi and odd in phi_o: S = a + b psi + c phi_o (per bin centre)."""
    period = 2 * np.pi / 3
    psi = np.linspace(0, period / 2, n_psi) if mirror else np.arange(n_psi) * period / n_psi
    phi = -np.pi + (np.arange(n_p) + 0.5) * 2 * np.pi / n_p
    values = 2.0 + 0.5 * psi[None, :, None, None, None] + 0.1 * phi[None, None, None, :, None]
    values = np.broadcast_to(values, (2, n_psi, n_t, n_p, 3)).copy()
    zeros = np.zeros_like(values)
    return (
        Table(
            theta_i=np.array([0.2, 0.6]),
            psi=psi,
            values=values,
            orders=np.stack([zeros] * 4),
            stderr=zeros,
            albedo=np.zeros((2, n_psi, 3)),
            albedo_orders=np.zeros((4, 2, n_psi, 3)),
            width=np.ones((2, n_psi)),
            meta={"mirror": mirror, "rotation_order": 3},
        ),
        period,
        phi,
    )


def test_psi_average_is_the_mean_over_a_random_rotation():
    """Mirror-symmetric: psi in [0, P/2] stands for [-P/2, P/2] with S(-psi, phi) =
    S(psi, -phi), so the rotation average of a + b psi + c phi is a + b P/4 exactly
    (trapezoid rule on a linear function); without mirror symmetry, one period sampled
    uniformly averages to a + b (mean of the nodes) + c phi."""
    table, period, phi = psi_table(mirror=True)
    np.testing.assert_allclose(psi_average(table), 2.0 + 0.5 * period / 4, rtol=1e-12)
    table, period, phi = psi_table(mirror=False)
    expected = 2.0 + 0.5 * np.mean(table.psi) + 0.1 * phi
    np.testing.assert_allclose(psi_average(table)[0, 0, 0, :, 0], expected, rtol=1e-12)


def test_floor_is_zero_for_a_rotation_independent_table_and_positive_otherwise():
    flat = closure_table(ChiangParams(0.3, 0.45, 0.0, 1.6, (0.2, 0.5, 1.0)))
    assert TableErrorModel(flat).floor() == 0.0
    table, _, _ = psi_table(mirror=True)
    assert TableErrorModel(table).floor() > 0.01


def test_physical_default_maps_facet_slope_to_lobe_width():
    """sqrt(v(b)) = sqrt(2) tan(beta) for the longitudinal roughness; radial stays tan(beta)."""
    for slope in (0.05, 0.12, 0.3):
        b = roughness_for_lobe_width(np.sqrt(2) * slope)
        assert np.sqrt(longitudinal_variance(b)) == pytest.approx(np.sqrt(2) * slope, rel=1e-9)
    silk = FIBERS["silk"]
    default = physical_default("silk", None, 0.0)
    assert np.sqrt(longitudinal_variance(default.roughness)) == pytest.approx(
        np.sqrt(2) * silk.beckmann_roughness, rel=1e-9
    )
    assert default.radial_roughness == pytest.approx(silk.beckmann_roughness)
    assert roughness_for_lobe_width(100.0) == 1.0


def test_fitted_ior_stays_near_the_measured_indices(tmp_path):
    """A closure table made with IOR 1.9 cannot pull silk's fit beyond 1.591 + 0.02."""
    silk = FIBERS["silk"]
    table = closure_table(ChiangParams(0.3, 0.45, 0.0, 1.9, (0.2, 0.5, 1.0)))
    start = ChiangParams(0.3, 0.45, 0.0, silk.ior_mean, (0.2, 0.5, 1.0))
    low, high = ior_bounds(silk)
    assert (low, high) == pytest.approx((1.518, 1.611))
    result = fit_table(table, start, tmp_path, max_evaluations=60, ior_range=(low, high))
    assert low <= result.params.ior <= high


def test_fitted_closure_scatters_the_tables_energy(tmp_path):
    """The fit sets each channel's absorption so the closure scatters what the traced
    table scatters per unit of the width it intercepts. Checked by an independent
    quadrature: the closure on a 64 x 128 midpoint grid (in sin theta_o, phi_o) against
    the table's bins, S cos(theta_o) dw summed and averaged over theta_i with
    cos(theta_i) weights; within 1 % (the grids' quadrature difference), where the
    physical absorption (a round fiber's path lengths) misses by more."""
    import math

    from fibercloth_addon.core.optics.baking import BakeInputs, bake
    from fibercloth_addon.core.optics.lobes import closure_far_field
    from fibercloth_addon.core.optics.quality import Quality

    q = Quality(8, 16, 3, 4000)
    table = bake(
        BakeInputs("silk", "disperse_orange_3", 0.01, quality=q, cache_dir=tmp_path), workers=1
    )
    default = physical_default("silk", "disperse_orange_3", 0.01)
    result = fit_table(table, default, tmp_path, max_evaluations=40)
    cos_i = np.cos(table.theta_i)
    cos_o = np.sqrt(1.0 - (-1.0 + (np.arange(table.n_theta_o) + 0.5) * 2.0 / table.n_theta_o) ** 2)
    width = table.width @ psi_weights(table)[0]  # per unit of the intercepted width
    per_intercepted = psi_average(table)[:, 0] / width[:, None, None, None]
    per_node = (per_intercepted * cos_o[None, :, None, None]).sum(axis=(1, 2))
    target = (cos_i[:, None] * per_node).sum(axis=0) * table.bin_solid_angle() / cos_i.sum()

    def energy(params):
        s = -1.0 + (np.arange(64) + 0.5) * 2.0 / 64
        phi = -math.pi + (np.arange(128) + 0.5) * 2.0 * math.pi / 128
        to, po = np.meshgrid(np.arcsin(s), phi, indexing="ij")
        nodes = [
            (closure_far_field(params, ti, to, po) * np.cos(to)[..., None]).sum(axis=(0, 1))
            * (2.0 / 64)
            * (2.0 * math.pi / 128)
            for ti in table.theta_i
        ]
        return (cos_i[:, None] * np.array(nodes)).sum(axis=0) / cos_i.sum()

    fitted, physical = energy(result.closure), energy(default)  # the closure: all its lobes
    print(f"table {target} fitted {fitted} physical {physical}")
    np.testing.assert_allclose(fitted, target, rtol=0.01)
    assert np.max(np.abs(physical / target - 1.0)) > 0.01


def test_a_fiber_is_fitted_with_its_own_number_of_chiang_lobes(tmp_path):
    """``fit_fiber`` fits wool with the one Chiang lobe ``FIBER_LOBES`` gives it (its
    fit is the cached one-lobe fit of its table) and keeps a reflection lobe out when
    asked (``reflection=False``: the bench's old closure)."""
    inputs = BakeInputs(
        "wool", "reactive_blue_19", 0.01, quality=Quality(8, 16, 3, 3000), cache_dir=tmp_path
    )
    assert FIBER_LOBES["wool"] == 1
    table, result = fit_fiber(inputs)
    assert len(result.closure.lobes) == 1
    default = physical_default("wool", "reactive_blue_19", 0.01)
    again = fit_table(table, default, tmp_path, ior_range=ior_bounds(FIBERS["wool"]), max_lobes=1)
    assert again.cache == "hit" and again.closure == result.closure
    plain = fit_fiber(inputs, reflection=False)[1]
    assert plain.closure.reflection is None and plain.closure.lobes == result.closure.lobes[:1]
