"""The volume-look fit (core.volume_look) against renderers whose answer is known:
closed-form slab reflectances (the diffusion similarity model and one it does not
assume) with a phase optimum placed on and off the grid. The Blender renders it
drives are checked in blender/test_look_fit.py."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.colour import rgb_delta_e
from fibercloth_addon.core.volume.volume_look import (
    ALBEDO_STEPS,
    PHASE_GRID,
    VolumeLook,
    _phase_search,
    _refined_minimum,
    fit_volume_look,
)

VIEW_SCALE = np.array([[0.9], [0.6]])  # two views' brightness (the "cameras")
VIEW_SIGN = np.array([[-1.0], [1.0]])  # a wrong phase darkens one view, lightens the other


def slab(power: float, best_g: float):
    """A renderer: K_v (1 - s)^power / (1 + s), s = sqrt(1 - albedo), times
    (1 + 2 (g - best_g)^2)^-1 in one view and ^+1 in the other away from the phase that
    suits the fibers (a phase moves light between directions; a uniform factor would
    trade g for albedo); the table's own phase (None) renders as g = 0.9."""

    def render(albedo: np.ndarray, g) -> np.ndarray:
        g = 0.9 if g is None else g
        s = np.sqrt(1.0 - np.asarray(albedo))
        shift = (1.0 + 2.0 * (g - best_g) ** 2) ** VIEW_SIGN
        return VIEW_SCALE * shift * (1.0 - s) ** power / (1.0 + s)

    return render


TRUE_ALBEDO = np.array([0.95, 0.7, 0.3])


def test_the_phase_is_found_on_and_between_grid_points():
    """With the right albedo only g is wrong: a grid optimum is found exactly (a
    parabola through symmetric neighbours), one between grid points within 0.05 (the
    parabola's error on this miss), and the colour error falls to what that leaves."""
    for best in (PHASE_GRID[2], 0.45):
        render = slab(1.0, best)
        reference = render(TRUE_ALBEDO, best)
        look = fit_volume_look(reference, render, TRUE_ALBEDO, 0.9)
        assert abs(look.g - best) <= (1e-9 if best in PHASE_GRID else 0.05), look.g
        assert max(look.delta_e) < 0.5 and min(look.table_delta_e) > 5.0
        # the grid's middle three points suffice when the least miss is between them;
        # on a grid point the table's albedo already matches: no albedo step renders
        assert look.renders <= 1 + 3 + 1 + ALBEDO_STEPS
        if best in PHASE_GRID:
            assert look.renders == 1 + 3 + 1


@pytest.mark.parametrize("best", [-0.5, -0.3, -0.2, 0.0, 0.1, 0.3, 0.45, 0.6, 0.7, 0.85, 0.95])
def test_the_phase_search_finds_what_the_whole_grid_finds(best):
    """On a miss with one minimum (a parabola, and a skewed one) the search that widens
    from the grid's middle three points returns the g that rendering every grid point
    and refining gives, calling the miss only on grid points, each at most once."""
    for miss in (lambda g: (g - best) ** 2, lambda g: abs(g - best) ** 1.5 + 0.2 * (g - best)):
        calls = []

        def counted(g, miss=miss, calls=calls):
            calls.append(g)
            return miss(g)

        whole = _refined_minimum(PHASE_GRID, [miss(g) for g in PHASE_GRID])
        assert _phase_search(counted) == pytest.approx(whole, abs=1e-12)
        assert set(calls) <= set(PHASE_GRID) and len(calls) == len(set(calls)) >= 3


def test_the_albedo_is_found_per_channel():
    """The table's albedo is off by channel (too dark in red and green, too bright in
    blue): where the similarity model holds one step finds it (to rounding); where
    the reflectance follows (1 - s)^1.3 instead, the secant steps still reach it
    within 2e-3 per channel."""
    table = np.array([0.8, 0.85, 0.1])
    for power, tolerance in ((1.0, 1e-9), (1.3, 2e-3)):
        render = slab(power, 0.3)
        look = fit_volume_look(render(TRUE_ALBEDO, 0.3), render, table, 0.9)
        assert np.allclose(look.albedo, TRUE_ALBEDO, atol=tolerance, rtol=0), look.albedo
        assert look.g == pytest.approx(0.3)
        assert max(look.delta_e) < 0.3
        # the model's one step lands within ALBEDO_TOLERANCE: the stage stops there
        assert look.renders == 1 + 3 + 1 + (1 if power == 1.0 else ALBEDO_STEPS)


def test_a_look_brighter_than_any_volume_keeps_the_albedo_physical():
    """Fibers brighter than a white volume can render: the albedo stops at 1, never
    above, and the colour error left is reported, not hidden."""
    render = slab(1.0, 0.0)
    reference = 1.3 * render(np.ones(3), 0.0)
    look = fit_volume_look(reference, render, np.full(3, 0.9), 0.9)
    assert max(look.albedo) <= 1.0 and min(look.albedo) > 0.99
    assert max(look.delta_e) > 1.0
    expected = rgb_delta_e(render(np.array(look.albedo), look.g), reference)
    assert np.allclose(look.delta_e, expected)


def test_a_white_look_at_its_bound_is_not_rendered_again():
    """A white table (albedo 1) whose fibers are brighter than any volume: the albedo
    stage cannot move a channel, so after its first render at the fitted phase it
    renders nothing more (the table's, the phase search's three, that one)."""
    render = slab(1.0, 0.3)
    reference = 1.3 * render(np.ones(3), 0.3)
    look = fit_volume_look(reference, render, np.ones(3), 0.9)
    assert look.albedo == (1.0, 1.0, 1.0) and look.g == pytest.approx(0.3)
    assert look.renders == 1 + 3 + 1


def test_bad_renders_are_refused_by_name():
    def broken(albedo, g):
        return np.full((2, 3), math.nan)

    with pytest.raises(InputError, match="a volume render"):
        fit_volume_look(np.full((2, 3), 0.5), broken, np.full(3, 0.5), 0.5)
    with pytest.raises(InputError, match="fiber_rgb"):
        fit_volume_look(np.full((2, 3), -1.0), slab(1.0, 0.0), np.full(3, 0.5), 0.5)


def test_records_round_trip_and_malformed_ones_are_refused():
    render = slab(1.0, 0.3)
    look = fit_volume_look(render(TRUE_ALBEDO, 0.3), render, TRUE_ALBEDO, 0.9)
    assert VolumeLook.from_dict(look.as_dict()) == look
    with pytest.raises(InputError, match="malformed"):
        VolumeLook.from_dict({"albedo": [1, 1, 1]})
    with pytest.raises(InputError, match="out of range"):
        VolumeLook.from_dict({**look.as_dict(), "albedo": [1.5, 1.0, 1.0]})
