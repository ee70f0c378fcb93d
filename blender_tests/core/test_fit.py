"""Fitting the Chiang closure: recovery of known parameters, cache, optimizer."""

import numpy as np
import pytest

from fibercloth_addon.core.bcsdf import Table
from fibercloth_addon.core.chiang import ChiangParams
from fibercloth_addon.core.fit import TableErrorModel, fit_table, nelder_mead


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
    result = fit_table(table, start, cache_dir=tmp_path, max_evaluations=220)
    assert result.default_error > 0.1
    assert result.error < 0.02 and result.error < 0.1 * result.default_error
    assert result.params.roughness == pytest.approx(0.3, abs=0.03)
    assert result.params.radial_roughness == pytest.approx(0.45, abs=0.05)
    again = fit_table(table, start, cache_dir=tmp_path, max_evaluations=220)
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
