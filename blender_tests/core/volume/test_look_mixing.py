"""The intimacy of a designed cloth's looks fitted to its fibers (no bpy), on a
stand-in for the two-look patch's renders: a 50/50 voxel's albedo mixed at the
intimacy (``shares.voxel_looks``), its radiance a power of its two-stream reflectance
per channel in each of two views, so luminance is not linear in the intimacy."""

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.volume.look_mixing import (
    MIXING_STEPS,
    MIXING_TOLERANCE,
    LookMixing,
    fit_intimacy,
)
from fibercloth_addon.core.volume.shares import reflectance, voxel_looks
from fibercloth_addon.core.volume.volume_look import LUMINANCE

ALBEDOS = np.array([[1.0, 1.0, 1.0], [0.19, 0.27, 0.93]])
VIEWS = np.array([[0.9], [0.6]])  # each view's scale


def patch_render(power: float):
    def render(t: float) -> np.ndarray:
        mixed, _ = voxel_looks(np.array([[0.5, 0.5]]), ALBEDOS, np.array([0.0, 0.4]), t)
        return VIEWS * reflectance(mixed) ** power

    return render


def luminance(rgb) -> float:
    return float(np.sum(np.asarray(rgb) @ LUMINANCE))


@pytest.mark.parametrize("power", [1.0, 1.4])
@pytest.mark.parametrize("truth", [0.2, 0.58, 0.9])
def test_the_intimacy_of_the_fibers_luminance_is_found(power, truth):
    """Where luminance is linear in the intimacy (power 1) the first step lands on it;
    otherwise the steps bring the luminance within MIXING_TOLERANCE (or use every
    step); the delta E reported is the render's at the intimacy returned."""
    render = patch_render(power)
    mixing = fit_intimacy(render(truth), render)
    miss = abs(luminance(render(mixing.intimacy)) / luminance(render(truth)) - 1.0)
    if power == 1.0:
        assert mixing.intimacy == pytest.approx(truth, abs=1e-9) and mixing.renders == 3
    else:
        assert miss <= MIXING_TOLERANCE or mixing.renders == 2 + MIXING_STEPS
        assert abs(mixing.intimacy - truth) < 0.1
    assert max(mixing.delta_e) < 0.5 and max(mixing.side_by_side_delta_e) > max(mixing.delta_e)


def test_fibers_beyond_either_limit_keep_the_nearer_one():
    """Fibers brighter than side by side keep intimacy 0, darker than intimate keep 1,
    each after the two bracket renders only."""
    render = patch_render(1.0)
    bright = fit_intimacy(1.2 * render(0.0), render)
    dark = fit_intimacy(0.8 * render(1.0), render)
    assert (bright.intimacy, bright.renders) == (0.0, 2)
    assert (dark.intimacy, dark.renders) == (1.0, 2)


def test_bad_renders_and_records_are_refused_by_name():
    render = patch_render(1.0)
    with pytest.raises(InputError, match="a render"):
        fit_intimacy(render(0.5), lambda t: np.full((2, 3), np.nan))
    mixing = fit_intimacy(render(0.5), render)
    assert LookMixing.from_dict(mixing.as_dict()) == mixing
    with pytest.raises(InputError, match="malformed"):
        LookMixing.from_dict({"intimacy": 0.5})
    with pytest.raises(InputError, match="out of range"):
        LookMixing.from_dict({**mixing.as_dict(), "intimacy": 1.5})
