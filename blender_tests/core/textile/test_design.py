"""Cloth design (no bpy): colour sequences lay out exactly their looks, yarn by yarn;
bad sequences are refused by name; a design's yarns carry their look's slot, fiber and
fiber count."""

import math
from statistics import NormalDist

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.presets.library import load_preset, preset_files
from fibercloth_addon.core.textile.design.looks import Blend, YarnLook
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
    "text, run",
    [
        ("8 A, 8 B", 8),
        ("4 A, 2 B, 4 A, 12 C", 2),
        ("4 A, 6 B, 4 A", 6),  # the repeat's ends are one run of 8 A
        ("2 A, 3 B, 1 A", 3),
        ("3 A, 5 A", math.inf),
        ("white", math.inf),
    ],
)
def test_a_sequences_narrowest_run_counts_the_repeat_round(text, run):
    """The fewest yarns of one look in a row, counted on the yarns a sequence lays."""
    sequence = parse_sequence(text, "weft_sequence")
    assert sequence.narrowest_run() == run
    if math.isfinite(run):  # the same count from the laid slots, two repeats round
        slots = sequence.slots(range(2 * sequence.repeat))
        edges = np.flatnonzero(np.diff(slots)) + 1
        assert np.diff(edges).min() == run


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


def blended(placement="random", fractions=(0.65, 0.35)):
    """The twill preset with a polyester/cotton blend (by mass) in both sets."""
    base = load_preset(preset_files()["cotton_twill_blue"])
    poly = YarnLook("polyester", "polyester_trilobal", None, 0.0, base.yarn)
    blend = Blend((("poly", fractions[0]), ("main", fractions[1])), placement)
    sequence = parse_sequence("1 pc", "x")
    return base.replace(
        looks=(("poly", poly), ("pc", blend)), warp_sequence=sequence, weft_sequence=sequence
    )


def test_a_blends_fibers_follow_its_mass_fractions_within_binomial_error():
    """65/35 polyester/cotton by mass: a fiber is polyester with probability
    p = (0.65 / (rho_p r_p^2)) / sum_k (f_k / (rho_k r_k^2)); over N fibers the count is
    within 4 binomial standard deviations of N p; each fiber has its fiber's radius;
    the yarn holds the fibers its tex gives each component by mass."""
    preset = blended()
    warp, _ = fabric_bundles(
        preset.fiber_type, preset.yarn, preset.fabric, 12, 1, designs=preset.designs()
    )
    fibers = [b for b in warp if not np.all(b.flyaway == 2)]
    looks = np.concatenate([b.look for b in fibers])
    radii = np.concatenate([b.radius_m for b in fibers])
    poly, cotton = get_fiber("polyester"), get_fiber("cotton")
    per_mass = [0.65 / (poly.density_g_cm3 * poly.radius_m**2)]
    per_mass.append(0.35 / (cotton.density_g_cm3 * cotton.radius_m**2))
    p = per_mass[0] / sum(per_mass)
    n, k = len(looks), int(np.sum(looks == preset.designs()[0].names.index("poly")))
    assert abs(k - n * p) < 4 * np.sqrt(n * p * (1 - p)), (k, n * p)
    slot = preset.designs()[0].names.index("poly")
    np.testing.assert_allclose(radii[looks == slot], poly.radius_m, rtol=1e-6)
    np.testing.assert_allclose(radii[looks != slot], cotton.radius_m, rtol=1e-6)
    tex = preset.fabric.warp_tex
    plies = preset.yarn.plies
    expected = 0.65 * round(fibers_in_yarn(tex, "polyester") / plies)
    expected += 0.35 * round(fibers_in_yarn(tex, "cotton") / plies)
    assert fibers[0].fiber_count == plies * round(expected)


def test_a_blends_look_widths_are_its_fibers_projected_width_by_component():
    """``yarn_look_widths`` (what a look grid's capsules carry): a blended yarn's
    widths per component, sum 2 r over its fibers, against the built fibers' own: the
    total within the rounding of the fiber count, the polyester share within 4
    binomial standard deviations of its fiber count over 12 yarns; a plain look's yarn
    one entry of its slot."""
    from fibercloth_addon.core.lod.sampling import yarn_look_widths

    preset = blended()
    designs = preset.designs()
    warp, _ = fabric_bundles(preset.fiber_type, preset.yarn, preset.fabric, 12, 1, designs=designs)
    widths = yarn_look_widths(
        preset.fabric, get_fiber(preset.fiber_type), preset.yarn, designs, 0, list(range(12))
    )
    slot = designs[0].names.index("poly")
    fibers = [b for b in warp if not np.all(b.flyaway == 2)]
    built = [{k: 2.0 * float(b.radius_m[b.look == k].sum()) for k in (0, 1)} for b in fibers]
    want = {k: w for k, w in widths[0]}
    assert set(want) == {0, 1} and all(dict(w) == want for w in widths)
    total = sum(want.values())
    assert np.mean([sum(b.values()) for b in built]) == pytest.approx(total, rel=0.02)
    looks = np.concatenate([b.look for b in fibers])
    n, p = len(looks), float(np.mean(looks == slot))
    poly = get_fiber("polyester").radius_m
    observed = sum(b[slot] for b in built) / len(built)
    sigma = 4 * np.sqrt(n * p * (1 - p)) * 2 * poly / len(built)
    assert abs(observed - want[slot]) < sigma
    plain = yarn_look_widths(
        preset.fabric, get_fiber(preset.fiber_type), preset.yarn, (None, None), 0, [0, 5]
    )
    assert [k for k, _ in plain[0]] == [0] and plain[0] == plain[1]


def test_a_core_sheath_blend_puts_its_first_component_inside():
    preset = blended("core_sheath", (0.4, 0.6))
    warp, _ = fabric_bundles(
        preset.fiber_type, preset.yarn, preset.fabric, 2, 1, designs=preset.designs()
    )
    core = preset.designs()[0].names.index("poly")
    for bundle in (b for b in warp if not np.all(b.flyaway == 2)):
        points = bundle.points.astype(np.float64)
        radial = np.linalg.norm(points - points.mean(axis=0), axis=2).mean(axis=1)
        inside, outside = radial[bundle.look == core], radial[bundle.look != core]
        assert len(inside) and len(outside) and inside.max() <= outside.min()


def test_a_streaky_warp_dyes_each_yarn_at_one_of_five_shades_equally_often():
    """A 15 % shade spread on denim's warp: five shade levels, the medians of equally
    likely bins of a log-normal (their log mean the depth of shade itself); each warp
    yarn keeps its level wherever it is built, levels fall equally often (binomial,
    4 deviations), and the weft draws its own."""
    denim = load_preset(preset_files()["cotton_denim_indigo"])
    streaky = denim.replace(depth_of_shade=0.03, shade_spread=0.15)
    warp, weft = streaky.designs()
    assert warp.names[:5] == tuple(f"main~{j}" for j in range(1, 6)) and "ecru" in warp.names
    shades = np.array([look.depth_of_shade for look in warp.looks[:5]])
    z = np.array([NormalDist().inv_cdf((j + 0.5) / 5) for j in range(5)])
    np.testing.assert_allclose(shades, 0.03 * np.exp(0.15 * z), rtol=1e-9)
    n = 5000
    names = warp.yarn_names(np.arange(n))
    counts = np.array([names.count(f"main~{j}") for j in range(1, 6)])
    assert np.all(np.abs(counts - n / 5) < 4 * np.sqrt(n * 0.2 * 0.8)), counts
    assert warp.yarn_names([17, 4000]) == [names[17], names[4000]]
    assert weft.yarn_names(np.arange(8)) == ["ecru"] * 8  # undyed: no spread
    other = streaky.replace(weft_sequence=None).designs()[1]  # a weft of main too
    assert other.yarn_names(np.arange(200)) != names[:200]
    assert streaky.replace(dye=None).shade_spread == 0.0


@pytest.mark.parametrize("spread", [0.05, 0.2])
def test_the_diameter_factor_keeps_the_mean_tex_and_has_the_asked_spread(spread):
    """diameter_factor over uniform draws (2^16 midpoints): its square (the tex) has
    mean 1 and its logarithm standard deviation ``spread``, to the midpoint rule's 1e-6."""
    from fibercloth_addon.core.textile.yarn_sets import diameter_factor

    g = diameter_factor((np.arange(1 << 16) + 0.5) / (1 << 16), spread)
    assert (g**2).mean() == pytest.approx(1.0, abs=1e-6)
    assert np.log(g).std() == pytest.approx(spread, abs=1e-6)


def test_yarns_of_a_diameter_spread_differ_and_keep_their_own_wherever_built():
    """A cloth whose yarn has a 15 % diameter spread: each yarn's fibers per ply are
    round(n g^2) for its own fixed draw (``yarn_uniform`` of its index and set), its
    fibers spread g times as wide, the set's mean count within 4 standard errors of
    the count without a spread, and a yarn built alone (by its index) is the same."""
    from dataclasses import replace

    from fibercloth_addon.core.base.spread import yarn_uniform
    from fibercloth_addon.core.textile.fabric import Fabric
    from fibercloth_addon.core.textile.swatch import DIAMETER_SALT, fabric_set_bundles, fabric_yarn
    from fibercloth_addon.core.textile.yarn import default_yarn
    from fibercloth_addon.core.textile.yarn_sets import diameter_factor

    fabric = Fabric("plain", 20.0, 20.0, 30.0, 30.0)
    spec = get_fiber("wool")
    yarn = replace(
        default_yarn("wool", hair_density_per_m=0.0, loop_density_per_m=0.0), diameter_spread=0.15
    )
    run = np.c_[np.linspace(0, 2e-3, 9), np.zeros(9), np.zeros(9)]
    runs = [run + [0, 5e-4 * i, 0] for i in range(60)]
    warp, _ = fabric_set_bundles(fabric, spec, yarn, runs, [])
    base = fabric_yarn(fabric, spec, yarn, fabric.warp_tex).fibers_per_ply
    g = diameter_factor(yarn_uniform(list(range(60)), 0, DIAMETER_SALT), 0.15)
    counts = np.array([b.fiber_count for b in warp]) / yarn.plies
    np.testing.assert_array_equal(counts, np.maximum(1, np.round(base * g * g)))
    assert counts.std() > 0.1 * counts.mean()
    assert abs(counts.mean() - base) <= 4 * counts.std() / np.sqrt(len(counts)) + 0.5
    width = np.array([np.ptp(b.points[:, :, 1]) for b in warp])
    slope = np.polyfit(g, width, 1)
    assert np.corrcoef(g, width)[0, 1] > 0.9 and slope[0] > 0
    alone, _ = fabric_set_bundles(fabric, spec, yarn, [runs[17]], [], indices=([17], None))
    assert alone[0].fiber_count == warp[17].fiber_count
