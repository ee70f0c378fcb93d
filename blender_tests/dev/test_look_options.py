"""The CLI's design options (no bpy): named looks and colour sequences reach the preset
in the panel's translation; bad ones are refused naming the option."""

import argparse

import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_dev.look_options import add_look_options, look_from_args


def parse(*argv):
    parser = argparse.ArgumentParser()
    add_look_options(parser)
    return look_from_args(parser.parse_args(list(argv)))


def test_looks_and_sequences_make_a_check_from_a_plain_preset():
    preset = parse(
        "--preset",
        "cotton_twill_blue",
        "--look",
        "white=cotton",
        "--look",
        "navy=cotton:reactive_blue_19:2.5",
        "--warp-sequence",
        "4 main, 2 white, 4 navy",
        "--weft-sequence",
        "1 white",
    )
    assert preset.warp_sequence.text() == "4 main, 2 white, 4 navy"
    assert preset.look_named("white").dye is None
    assert preset.look_named("navy").depth_of_shade == pytest.approx(0.025)
    assert preset.look_named("navy").cross_section == "cotton_bean"  # the fiber's own
    assert [d.names for d in preset.designs()] == [("main", "white", "navy")] * 2


def test_an_empty_sequence_option_makes_the_set_its_main_look():
    preset = parse("--preset", "cotton_gingham_blue", "--warp-sequence", "")
    assert preset.warp_sequence is None and preset.weft_sequence.text() == "8 main, 8 blue"


def test_spread_options_reach_the_look_and_bad_ones_are_refused():
    assert parse("--preset", "cotton_twill_blue", "--colour-spread", "12").colour_spread == (
        pytest.approx(0.12)
    )
    with pytest.raises(InputError, match="colour_spread_percent"):
        parse("--preset", "cotton_twill_blue", "--colour-spread", "80")
    assert parse(
        "--preset", "cotton_twill_blue", "--diameter-spread", "5"
    ).yarn.diameter_spread == (pytest.approx(0.05))
    with pytest.raises(InputError, match="diameter_spread"):
        parse("--preset", "cotton_twill_blue", "--diameter-spread", "40")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--look", "navy"], "write NAME=FIBER or NAME=FIBER:DYE:DOS"),
        (["--look", "navy=cotton:reactive_blue_19"], "write NAME=FIBER"),
        (["--look", "navy=cotton:reactive_blue_19:deep"], "'deep' is not a number"),
        (["--look", "navy=nylon"], r"preset\.looks\.navy\.fiber\.type"),
        (["--warp-sequence", "8 main, 8 navy"], r"names look\(s\) \['navy'\]"),
        (["--warp-sequence", "0 main"], "the count must be in"),
    ],
)
def test_bad_design_options_are_refused_by_name(argv, message):
    with pytest.raises(InputError, match=message):
        parse("--preset", "cotton_twill_blue", *argv)
