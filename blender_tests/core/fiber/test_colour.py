"""Colour difference and the RGB absorption that holds over many chords (no bpy)."""

import numpy as np
import pytest

from fibercloth_addon.core.fiber import colour
from fibercloth_addon.core.fiber.dyes import absorption_coefficient

# Sharma, Wu and Dalal 2005, Table 1 (test data for CIEDE2000): pairs 1, 7, 13, 17-20.
SHARMA_PAIRS = [
    ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
    ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
    ((50.0, 2.49, -0.001), (50.0, -2.49, 0.0009), 7.1792),
    ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
    ((50.0, 2.5, 0.0), (61.0, -5.0, 29.0), 22.8977),
    ((50.0, 2.5, 0.0), (56.0, -27.0, -3.0), 31.9030),
    ((50.0, 2.5, 0.0), (58.0, 24.0, 15.0), 19.4535),
]


@pytest.mark.parametrize("lab1, lab2, expected", SHARMA_PAIRS)
def test_ciede2000_matches_the_published_test_data(lab1, lab2, expected):
    forward = float(colour.ciede2000(np.array(lab1), np.array(lab2)))
    backward = float(colour.ciede2000(np.array(lab2), np.array(lab1)))
    assert forward == pytest.approx(expected, abs=1e-4) and backward == pytest.approx(
        expected, abs=1e-4
    )


def test_white_and_grey_are_consistent_between_spectra_and_rgb():
    """A flat transmittance t is the RGB (t, t, t) and the same L*a*b* either way."""
    for t in (1.0, 0.5, 0.02):
        spectral = colour.xyz_to_lab(colour.transmittance_to_xyz(np.full(81, t)))
        rgb = colour.xyz_to_lab(colour.rgb_to_xyz(np.full(3, t)))
        np.testing.assert_allclose(spectral, rgb, atol=1e-9)
    np.testing.assert_allclose(
        colour.xyz_to_lab(colour.transmittance_to_xyz(np.ones(81))), [100.0, 0.0, 0.0], atol=1e-9
    )


def test_a_grey_absorber_is_recovered_exactly_over_every_path_length():
    """Flat mu_a: the exact RGB model is mu in every channel, so the fit must find it and
    match the spectral colour at every chord count (Delta E ~ 0)."""
    mu = np.full(81, 2.0e4)
    fitted = colour.spectral_absorption_to_rgb_over_paths(mu, 10e-6)
    np.testing.assert_allclose(fitted, 2.0e4, rtol=1e-6)
    counts = np.array([1.0, 3.0, 10.0, 30.0])
    error = colour.ciede2000(
        colour.rgb_model_lab(fitted, 10e-6, counts), colour.spectral_truth_lab(mu, 10e-6, counts)
    )
    assert np.all(error < 1e-3)


def test_many_chord_fit_keeps_a_saturated_dye_far_closer_through_a_yarn():
    """Silk with 1 % Disperse Orange 3: the one-chord RGB match drifts by 13 and 28
    Delta E at 10 and 30 chords; the many-chord fit stays within 8 everywhere (the
    per-channel exponential cannot follow the spectrum exactly; the table in the README
    gives every dye)."""
    a = absorption_coefficient("disperse_orange_3", 0.01, "silk")
    counts = np.array([1.0, 3.0, 10.0, 30.0])
    truth = colour.spectral_truth_lab(a.spectral, a.rgb_path_length_m, counts)
    one_chord = colour.spectral_absorption_to_rgb(a.spectral, a.rgb_path_length_m)
    before = colour.ciede2000(colour.rgb_model_lab(one_chord, a.rgb_path_length_m, counts), truth)
    after = colour.ciede2000(colour.rgb_model_lab(a.rgb, a.rgb_path_length_m, counts), truth)
    assert before[2] > 10 and before[3] > 20
    assert np.all(after < 8.0) and after[3] < before[3] / 5
