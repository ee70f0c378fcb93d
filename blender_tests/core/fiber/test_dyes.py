"""Dye absorption: units, linearity, colour, bad input (no bpy)."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.fiber import dyes
from fibercloth_addon.core.fiber.colour import spectral_absorption_to_rgb, transmittance_to_rgb
from fibercloth_addon.core.fiber.dyes import DYES, absorption_coefficient


def test_hand_computation_disperse_red_1_on_polyester_at_peak():
    """mu_a at 502 nm for 1 % Disperse Red 1 in polyester, computed in SI step by step."""
    eps_l_per_mol_cm = 3.0e4
    eps_m2_per_mol = eps_l_per_mol_cm * 1e-3 / 1e-2  # L -> m^3, 1/cm -> 1/m: 3.0 m^2/mol
    rho_g_per_m3 = 1.39 * 1e6  # g/cm^3 -> g/m^3
    conc_mol_per_m3 = rho_g_per_m3 * 0.01 / 314.3  # zeta = 1 %, w = 314.3 g/mol
    mu_decadic = eps_m2_per_mol * conc_mol_per_m3  # 1/m, base 10
    expected = math.log(10.0) * mu_decadic  # natural: 1/m
    result = absorption_coefficient("disperse_red_1", 0.01, "polyester")
    peak = result.spectral[np.argmin(abs(result.wavelength_nm - 500.0))]
    eps_500 = DYES["disperse_red_1"].molar_extinction(np.array([500.0]))[0]
    assert peak == pytest.approx(expected * eps_500 / eps_l_per_mol_cm, rel=1e-12)
    assert expected == pytest.approx(305_497.0, rel=1e-5)  # ln10 * 3 * 13900 / 314.3 = 305 /mm


def test_spectral_mu_a_is_linear_in_depth_of_shade():
    base = absorption_coefficient("reactive_blue_19", 0.001, "cotton").spectral
    for zeta in (0.0, 0.005, 0.02, 0.04, 0.1):
        scaled = absorption_coefficient("reactive_blue_19", zeta, "cotton").spectral
        np.testing.assert_allclose(scaled, base * (zeta / 0.001), rtol=1e-12, atol=0)


def test_rgb_is_linear_to_first_order_for_pale_shades():
    a = absorption_coefficient("disperse_orange_3", 1e-6, "silk").rgb
    b = absorption_coefficient("disperse_orange_3", 2e-6, "silk").rgb
    np.testing.assert_allclose(b, 2 * a, rtol=2e-3)


def test_flat_spectrum_gives_equal_rgb():
    mu = np.full(81, 1234.5)
    np.testing.assert_allclose(spectral_absorption_to_rgb(mu, 1e-5), 1234.5, rtol=1e-9)
    np.testing.assert_allclose(transmittance_to_rgb(np.ones(81)), 1.0, rtol=1e-12)


def test_rgb_stays_within_spectral_range_and_finite_at_extremes():
    for name in DYES:
        for fiber in ("silk", "wool", "polyester"):
            a = absorption_coefficient(name, 0.1, fiber)
            assert np.all(np.isfinite(a.rgb))
            assert np.all(a.rgb >= a.spectral.min() - 1e-9)
            assert np.all(a.rgb <= a.spectral.max() * (1 + 1e-12))
    # Optical depths far beyond double-precision underflow of exp(-tau) stay finite.
    mu = np.linspace(1e9, 2e9, 81)
    rgb = spectral_absorption_to_rgb(mu, 1.0)
    assert np.all(np.isfinite(rgb)) and np.all(rgb >= 1e9)


def test_dye_colours_follow_their_absorption_band():
    """Orange dye (443 nm) absorbs blue most; the blue dyes (592-597 nm) absorb red most."""
    orange = absorption_coefficient("disperse_orange_3", 0.01, "silk").rgb
    assert orange[2] > orange[1] > orange[0]
    for blue in ("reactive_blue_19", "reactive_black_5"):
        rgb = absorption_coefficient(blue, 0.01, "cotton").rgb
        assert rgb[0] > rgb[1] > rgb[2]


def test_zero_shade_is_zero_absorption():
    a = absorption_coefficient("reactive_black_5", 0.0, "wool")
    assert not a.spectral.any() and not a.rgb.any()


@pytest.mark.parametrize("zeta", [-0.001, float("nan"), float("inf"), 0.11, 1.0, "1%", None])
def test_bad_depth_of_shade_rejected(zeta):
    with pytest.raises(ValueError, match="depth_of_shade"):
        absorption_coefficient("disperse_red_1", zeta, "polyester")


def test_unknown_names_rejected():
    with pytest.raises(ValueError, match="unknown dye 'indigo'"):
        absorption_coefficient("indigo", 0.01, "cotton")
    with pytest.raises(ValueError, match="unknown fiber 'kevlar'"):
        absorption_coefficient("disperse_red_1", 0.01, "kevlar")


def test_registry_has_two_reactive_and_two_disperse_dyes_with_cited_data():
    classes = [d.dye_class for d in DYES.values()]
    assert classes.count("reactive") >= 2 and classes.count("disperse") >= 2
    masses = {n: d.molar_mass_g_mol for n, d in DYES.items()}
    assert masses == {
        "reactive_black_5": 991.8,
        "reactive_blue_19": 626.5,
        "disperse_red_1": 314.3,
        "disperse_orange_3": 242.2,
    }
    for dye in DYES.values():
        assert dye.citation
        assert dye.molar_extinction(np.array([dye.bands[0].peak_nm]))[0] == pytest.approx(
            dye.bands[0].peak_extinction
        )


def test_dye_substrates():
    assert DYES["disperse_red_1"].suits("polyester")
    assert not DYES["disperse_red_1"].suits("cotton_mercerized")
    assert DYES["reactive_blue_19"].suits("cotton_mercerized")


def test_sigma_per_radius_uses_fiber_radius():
    a = absorption_coefficient("disperse_orange_3", 0.01, "silk")
    np.testing.assert_allclose(a.sigma_per_radius(3.75e-6), a.rgb * 3.75e-6)
    assert a.rgb_path_length_m == pytest.approx(math.pi * 7.5e-6 / 4)
    assert dyes.DEPTH_OF_SHADE_UI_RANGE == (0.001, 0.04)


@pytest.mark.parametrize("spread", [0.0, 0.1, 0.3, 0.5])
def test_the_fibers_colour_factor_keeps_the_mean_and_has_the_asked_spread(spread):
    """fiber_absorption_factor over fibers whose random u is uniform (2^16 midpoints:
    frac(617 u) is then uniform to the grid's resolution): mean 1 (the yarn keeps its
    dye) and log standard deviation ``spread``, both to the midpoint rule's 1e-6."""
    u = (np.arange(1 << 16) + 0.5) / (1 << 16)
    factor = dyes.fiber_absorption_factor(u, spread)
    assert np.all(np.isfinite(factor)) and np.all(factor > 0)
    assert factor.mean() == pytest.approx(1.0, abs=1e-6)
    assert np.log(factor).std() == pytest.approx(spread, abs=1e-6)
