"""A fiber closure of two Chiang lobes and a reflection lobe: refused when malformed,
fitted where a table holds what one lobe cannot, its energy the table's."""

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.optics.chiang import ChiangParams
from fibercloth_addon.core.optics.fit import LOBE_GAIN, TableErrorModel, fit_table
from fibercloth_addon.core.optics.hair_reflection import ReflectionLobe
from fibercloth_addon.core.optics.lobes import LobeMix
from fibercloth_addon.core.optics.tables import Table

ROUGH = ChiangParams(0.35, 0.6, 0.0, 1.55, (0.2, 0.5, 1.2))
SHARP = ChiangParams(0.12, 0.2, 0.08, 2.4, (0.4, 1.0, 2.4))  # a glossy high-index lobe


def mix_table(closure, n_t=12, n_p=24) -> Table:
    """A table whose values are ``closure`` bin-averaged as the fit sees it."""
    theta_i = np.arcsin(-1.0 + (np.arange(n_t) + 0.5) * 2.0 / n_t)[n_t // 2 :]
    shape = (len(theta_i), 1, n_t, n_p, 3)
    empty = Table(
        theta_i=theta_i,
        psi=np.zeros(1),
        values=np.zeros(shape),
        orders=np.zeros((4, *shape)),
        stderr=np.zeros(shape),
        albedo=np.zeros((len(theta_i), 1, 3)),
        albedo_orders=np.zeros((4, len(theta_i), 1, 3)),
        width=np.ones((len(theta_i), 1)),
        meta={"key": "synthetic-two-lobes"},
    )
    return Table(**{**empty.__dict__, "values": TableErrorModel(empty).closure(closure)})


@pytest.mark.parametrize(
    "lobes, weights, field",
    [
        ((), (), "lobes"),
        ((ROUGH, SHARP, ROUGH), (0.2, 0.3, 0.5), "lobes"),
        ((ROUGH, SHARP), (0.5, 0.6), "sum to 1"),
        ((ROUGH, SHARP), (1.2, -0.2), "weights[0]"),
        ((ROUGH, {"roughness": 0.2}), (0.5, 0.5), "lobes[1]"),
    ],
)
def test_a_malformed_mix_is_refused_by_name(lobes, weights, field):
    with pytest.raises(InputError, match=field.replace("[", r"\[").replace("]", r"\]")):
        LobeMix(lobes, weights)


def test_a_mix_round_trips_through_its_record():
    mix = LobeMix((ROUGH, SHARP), (0.7, 0.3))
    assert LobeMix.from_dict(mix.as_dict()) == mix


def test_a_two_lobe_table_is_fitted_with_two_lobes_at_the_tables_energy(tmp_path):
    """A table made of a rough lobe and a glossy high-index one (weights 0.6 / 0.4):
    one lobe cannot hold it; the fit keeps a second lobe, which lowers the error by at
    least LOBE_GAIN and to under half the one lobe's, and the mix scatters the table's
    energy (per channel, to the bisection's precision)."""
    truth = LobeMix((ROUGH, SHARP), (0.6, 0.4))
    table = mix_table(truth)
    start = ChiangParams(0.25, 0.4, 0.0, 1.55, ROUGH.absorption)
    result = fit_table(table, start, cache_dir=tmp_path, ior_range=(1.45, 1.65))
    assert len(result.closure.lobes) == 2
    assert result.error <= (1.0 - LOBE_GAIN) * result.one_lobe_error
    assert result.error < 0.5 * result.one_lobe_error, (result.error, result.one_lobe_error)
    model = TableErrorModel(table)
    assert model.error(result.closure) == pytest.approx(result.error)
    assert model.error(result.one_lobe) == pytest.approx(result.one_lobe_error)
    np.testing.assert_allclose(
        model.closure_energy(result.closure), model.table_energy(), rtol=1e-4
    )
    again = fit_table(table, start, cache_dir=tmp_path, ior_range=(1.45, 1.65))
    assert again.cache == "hit" and again.closure == result.closure
    assert again.one_lobe == result.one_lobe


def test_one_lobe_where_one_holds_the_table(tmp_path):
    """A table of one Chiang lobe: the fit keeps one (a second gains less than
    LOBE_GAIN) and reports it as the closure and as the best single lobe."""
    table = mix_table(LobeMix.single(ROUGH))
    start = ChiangParams(0.25, 0.4, 0.0, 1.55, ROUGH.absorption)
    result = fit_table(table, start, cache_dir=tmp_path, ior_range=(1.45, 1.65))
    assert result.closure == LobeMix.single(result.params) and result.one_lobe == result.params
    assert result.error == result.one_lobe_error


SHEEN = ReflectionLobe(0.25, (0.85, 0.45, 0.1), 0.08, 0.18, -0.02)  # silk-like sheen


def test_a_reflection_lobe_round_trips_and_is_refused_by_name():
    mix = LobeMix((ROUGH,), (1.0,), SHEEN)
    assert LobeMix.from_dict(mix.as_dict()) == mix
    with pytest.raises(InputError, match="radial_roughness"):
        ReflectionLobe(0.2, (1.0, 1.0, 1.0), 0.1, 0.7)
    with pytest.raises(InputError, match=r"colour\[2\]"):
        ReflectionLobe(0.2, (1.0, 1.0, 1.5), 0.1, 0.2)
    with pytest.raises(InputError, match="reflection must be"):
        LobeMix((ROUGH,), (1.0,), {"weight": 0.2})


def test_a_chiang_lobe_and_a_sheen_are_fitted_with_the_reflection_lobe(tmp_path):
    """A table of a rough Chiang lobe with a narrow coloured reflection lobe (25 %):
    the fit keeps a reflection lobe, which lowers the error to under half of what the
    Chiang lobes alone reach, and the closure scatters the table's energy."""
    table = mix_table(LobeMix((ROUGH,), (1.0,), SHEEN))
    start = ChiangParams(0.25, 0.4, 0.0, 1.55, ROUGH.absorption)
    with_sheen = fit_table(table, start, cache_dir=tmp_path, ior_range=(1.45, 1.65))
    without = fit_table(table, start, cache_dir=tmp_path, ior_range=(1.45, 1.65), reflection=False)
    assert with_sheen.closure.reflection is not None and without.closure.reflection is None
    assert with_sheen.error < 0.5 * without.error, (with_sheen.error, without.error)
    model = TableErrorModel(table)
    np.testing.assert_allclose(
        model.closure_energy(with_sheen.closure), model.table_energy(), rtol=1e-4
    )
    again = fit_table(table, start, cache_dir=tmp_path, ior_range=(1.45, 1.65))
    assert again.cache == "hit" and again.closure == with_sheen.closure
