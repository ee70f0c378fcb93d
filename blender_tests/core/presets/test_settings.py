"""Flat look settings <-> Preset: the translation the panel, the CLI and the demo share."""

import math

import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.dyes import depth_of_shade_from_percent, depth_of_shade_percent
from fibercloth_addon.core.fiber.fibers import own_cross_section
from fibercloth_addon.core.presets.library import load_preset, preset_files
from fibercloth_addon.core.presets.settings import look_settings, preset_from_settings, with_fiber
from fibercloth_addon.core.textile.yarn import default_yarn


@pytest.mark.parametrize("name", sorted(preset_files()))
def test_every_bundled_preset_survives_its_settings(name):
    preset = load_preset(preset_files()[name])
    assert preset_from_settings(look_settings(preset), preset.name) == preset


def test_depth_of_shade_is_percent_outside_and_a_fraction_inside():
    assert depth_of_shade_from_percent(1.0, "x") == 0.01
    assert depth_of_shade_percent(0.0125) == 1.25
    for bad in (0.05, 4.5, math.nan):
        with pytest.raises(InputError, match=r"--dos must be in \[0.1, 4\] %"):
            depth_of_shade_from_percent(bad, "--dos")


def test_settings_reach_the_preset_in_the_users_units():
    """A fabric switched on from defaults takes the set ends per cm; 2.5 % of dye is a
    fraction of 0.025; an undyed look keeps no depth of shade, and a dye chosen later
    starts at 1 %; a depth of shade out of range is refused by the caller's name even
    for an undyed look."""
    settings = look_settings(load_preset(preset_files()["silk_thread_orange"]))
    settings.update(use_fabric=True, ends_per_cm=55.0, depth_of_shade=2.5)
    preset = preset_from_settings(settings, "x")
    assert preset.fabric.ends_per_cm == 55.0 and preset.depth_of_shade == 0.025
    undyed = look_settings(preset.replace(dye=None))
    assert undyed["depth_of_shade"] is None
    assert preset_from_settings({**undyed, "dye": "disperse_red_1"}, "x").depth_of_shade == 0.01
    with pytest.raises(InputError, match="Depth of Shade"):
        preset_from_settings(
            {**undyed, "depth_of_shade": 9.0}, "x", {"depth_of_shade": "Depth of Shade"}
        )


def test_another_fiber_brings_its_own_section_and_yarn():
    settings = with_fiber(look_settings(load_preset(preset_files()["silk_thread_orange"])), "wool")
    preset = preset_from_settings(settings, "x")
    assert preset.cross_section == own_cross_section("wool")
    assert preset.yarn == default_yarn("wool")
