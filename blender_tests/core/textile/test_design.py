"""Cloth design (no bpy): colour sequences lay out exactly their looks, yarn by yarn;
bad sequences are refused by name; a design's yarns carry their look's slot, fiber and
fiber count."""

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.presets.library import load_preset, preset_files
from fibercloth_addon.core.textile.design.looks import YarnLook
from fibercloth_addon.core.textile.design.sequence import MAX_REPEAT, parse_sequence
from fibercloth_addon.core.textile.fabric import fibers_in_yarn
from fibercloth_addon.core.textile.swatch import fabric_bundles


def test_a_check_sequence_repeats_its_entries_in_order():
    sequence = parse_sequence("4 A, 2 B, 4 A, 12 C", "warp_sequence")
    assert sequence.repeat == 22 and sequence.names() == ("A", "B", "C")
    expected = (["A"] * 4 + ["B"] * 2 + ["A"] * 4 + ["C"] * 12) * 3
    names = np.array(sequence.names())[sequence.slots(range(66))]
    assert names.tolist() == expected
    assert sequence.slots([22 * 1000 + 5]).tolist() == [1]  # far yarns wrap the repeat
    assert parse_sequence(sequence.text(), "x") == sequence
    assert parse_sequence("white", "x").entries == ((1, "white"),)


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "warp_sequence is empty"),
        (" , ", "warp_sequence is empty"),
        ("0 A", r"entry 1 '0 A': the count must be in \[1, 1000\]"),
        ("8 A, 2.5 B", "entry 2 '2.5 B': the count must be a whole number"),
        ("8 A B", "entry 1 '8 A B': write a count and a look name"),
        ("8 A,, 8 B", "entry 2 '': write a count"),
        ("8 9lives", "look name '9lives' must start with a letter"),
        (", ".join(["1000 A"] * 11), f"over the limit of {MAX_REPEAT}"),
        (8, "must be a text like"),
    ],
)
def test_bad_sequences_are_refused_by_name(text, message):
    with pytest.raises(InputError, match=message):
        parse_sequence(text, "warp_sequence")


def test_a_gingham_swatch_lays_its_stripes_yarn_by_yarn():
    """Every fiber of warp yarn i (and weft yarn j) has the slot of its sequence entry:
    counted per yarn from the bundles, as the Curves' material index will be."""
    gingham = load_preset(preset_files()["cotton_gingham_blue"])
    warps, wefts = 20, 12
    sets = fabric_bundles(
        gingham.fiber_type, gingham.yarn, gingham.fabric, warps, wefts, designs=gingham.designs()
    )
    for bundles, count in zip(sets, (warps, wefts), strict=True):
        yarns = [b for b in bundles if not np.all(b.flyaway == 2)]  # one per yarn, in order
        assert len(yarns) == count
        slots = [np.unique(b.look).tolist() for b in yarns]
        assert slots == [[(i // 8) % 2] for i in range(count)]


def test_a_look_of_another_fiber_gets_that_fibers_count_from_the_sets_tex():
    denim = load_preset(preset_files()["cotton_denim_indigo"])
    silk = YarnLook("silk", "silk_triangular", None, 0.0, denim.yarn)
    silk_weft = denim.replace(looks=(("ecru", silk),))
    warp, weft = fabric_bundles(
        "cotton", denim.yarn, denim.fabric, 2, 2, designs=silk_weft.designs()
    )
    per_yarn = weft[0].fiber_count
    expected = fibers_in_yarn(denim.fabric.weft_tex, "silk")
    plies = denim.yarn.plies
    assert per_yarn == plies * max(1, round(expected / plies))
    assert np.all(weft[0].look == 1) and np.all(warp[0].look == 0)  # slots: main, ecru
    assert warp[0].fiber_count == plies * max(1, round(fibers_in_yarn(60.0, "cotton") / plies))
