"""Weft knits: the loops' clearance against the yarn's diameter, and the interlock at
every stitch in the order its kind (knit or purl) demands."""

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.textile.knit import (
    CONTACT_SQUEEZE,
    KNIT_CHARTS,
    KNIT_PATTERNS,
    MAX_CHART,
    Knit,
    course_paths,
    knit_densities,
    knit_paths,
    min_clearance,
    stitch_types,
)

WALES, COURSES = 6, 6
SEED, RIB_2X2, BASKET = "KP/PK", "KKPP", "KKPP/KKPP/PPKK/PPKK"
CHARTS = (SEED, RIB_2X2, BASKET)  # stitch charts beside the named patterns
KNITS = [Knit(p, 5.0, 7.0, 60.0) for p in KNIT_PATTERNS + CHARTS] + [Knit("stockinette", 8, 11, 25)]


def crossings(lower: np.ndarray, upper: np.ndarray):
    """Where two polylines cross in the xy projection: (x, y, z_lower, z_upper) each."""
    a0, a1 = lower[:-1, None, :], lower[1:, None, :]
    b0, b1 = upper[None, :-1, :], upper[None, 1:, :]
    da, db = a1 - a0, b1 - b0
    denom = da[..., 0] * db[..., 1] - da[..., 1] * db[..., 0]
    rel = b0 - a0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (rel[..., 0] * db[..., 1] - rel[..., 1] * db[..., 0]) / denom
        u = (rel[..., 0] * da[..., 1] - rel[..., 1] * da[..., 0]) / denom
    hit = (denom != 0) & (s >= 0) & (s < 1) & (u >= 0) & (u < 1)
    i, k = np.nonzero(hit)
    point = a0[i, 0] + s[i, k, None] * da[i, 0]
    z_upper = b0[0, k, 2] + u[i, k] * db[0, k, 2]
    return point[:, 0], point[:, 1], point[:, 2], z_upper


@pytest.mark.parametrize("knit", KNITS, ids=lambda k: f"{k.pattern}-{k.wales_per_cm:g}")
def test_loops_touch_but_do_not_pass_through(knit):
    """Over a 6 x 6 patch sampled 4x finer than the relaxation (and larger than its
    4 x 4), no two yarn points more than half a turn apart come closer than the yarn
    diameter squeezed by CONTACT_SQUEEZE, less half the sample spacing (the most two
    sampled polylines can hide); and the closest approach is a contact (within 5 % of
    a diameter): the loops are relaxed, not left loose."""
    paths, shape = knit_paths(knit, "wool", WALES, COURSES, samples_per_loop=128)
    step = max(float(np.linalg.norm(np.diff(p, axis=0), axis=1).max()) for p in paths)
    gap = min_clearance(paths, shape.diameter_m)
    assert gap >= (1.0 - CONTACT_SQUEEZE) * shape.diameter_m - 0.5 * step, gap
    assert gap <= 1.05 * shape.diameter_m, gap


@pytest.mark.parametrize("pattern", KNIT_PATTERNS + CHARTS)
def test_every_stitch_interlocks_in_the_order_of_its_kind(pattern):
    """Between courses j and j + 1, in loop i's span: two crossings where the old head
    meets the new loop's feet - the new yarn in front for a knit stitch (i, j + 1), behind
    for a purl - and where the new sinker meets the old legs the other way round."""
    knit = Knit(pattern, 5.0, 7.0, 60.0)
    paths, shape = knit_paths(knit, "wool", WALES, COURSES)
    types = stitch_types(pattern, WALES, COURSES + 1)
    w, c = knit.wale_spacing_m, knit.course_spacing_m
    for j in range(COURSES - 1):
        x, y, z_old, z_new = crossings(paths[j], paths[j + 1])
        wale = np.floor(x / w).astype(int)
        head = y > c * (j + 0.5)  # head and feet meet above the courses' midline
        for i in range(WALES):
            kind = types[j + 1, i]
            mine = wale == i
            assert np.count_nonzero(mine & head) == 2, (pattern, i, j)
            front = np.sign(z_new - z_old)
            assert np.all(front[mine & head] == kind), (pattern, i, j)
            assert np.all(front[mine & ~head] == -kind), (pattern, i, j)


def test_knit_courses_run_the_requested_densities():
    knit = Knit("stockinette", 5.0, 7.0, 60.0)
    paths, _ = knit_paths(knit, "wool", WALES, COURSES)
    assert len(paths) == COURSES
    for j, path in enumerate(paths):
        assert path[0, 0] == pytest.approx(0.0, abs=1e-12)
        assert path[-1, 0] == pytest.approx(WALES * knit.wale_spacing_m)
        assert np.mean(path[:, 1]) == pytest.approx(j * knit.course_spacing_m, abs=2e-4)


def test_a_chart_lays_out_exactly_its_stitches():
    """A chart's rows go up the courses and its stitches along the wales, repeated:
    the 2x2 rib's columns, the seed stitch's checkerboard and the basketweave's 2 x 2
    blocks counted stitch by stitch; each named pattern is its own chart."""
    courses, wales = np.mgrid[0:9, 0:10]
    rib = stitch_types(RIB_2X2, 10, 9)
    np.testing.assert_array_equal(rib, np.where(wales % 4 < 2, 1, -1))
    seed = stitch_types(SEED, 10, 9)
    np.testing.assert_array_equal(seed, np.where((courses + wales) % 2 == 0, 1, -1))
    basket = stitch_types(BASKET, 10, 9)
    np.testing.assert_array_equal(basket, np.where((courses // 2 + wales // 2) % 2 == 0, 1, -1))
    assert np.count_nonzero(basket == -1) == 44  # of 90: the blocks cut at the edges
    for name, chart in KNIT_CHARTS.items():
        np.testing.assert_array_equal(stitch_types(name, 7, 5), stitch_types(chart, 7, 5))


@pytest.mark.parametrize(
    "chart, message",
    [
        ("", "pattern must be one of"),
        ("seed", "pattern must be one of"),
        ("KP/", "row 2 is empty"),
        ("KP/PKP", "row 2 has 3 stitches, row 1 2"),
        ("KXP", "row 1 has 'X'"),
        ("/".join(["K"] * (MAX_CHART + 1)), f"at most {MAX_CHART} rows"),
    ],
)
def test_bad_charts_are_refused_by_name(chart, message):
    with pytest.raises(InputError, match=message):
        Knit(chart)


@pytest.mark.parametrize("pattern", ["stockinette", SEED])
def test_a_knits_loop_length_and_munden_constants_are_what_its_yarn_measures(pattern):
    """The reported loop length is the yarn per stitch of the pattern's courses, within
    1e-4 of the same courses sampled 4096 times per loop (chords converge as 1/n^2);
    kc, kw and the tightness factor are the knit's densities and tex against it."""
    knit = Knit(pattern, 5.0, 7.0, 60.0)
    shape = knit.geometry("wool")
    found = knit_densities(knit, shape)
    types = stitch_types(pattern, 4, 3)
    fine = course_paths(knit, shape, types, 4096)
    length_m = np.mean([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in fine]) / 4
    assert found["loop_length_mm"] == pytest.approx(1e3 * length_m, rel=1e-4)
    loop_cm = found["loop_length_mm"] / 10.0
    assert found["kc"] == pytest.approx(7.0 * loop_cm) and found["kw"] == pytest.approx(
        5.0 * loop_cm
    )
    assert found["tightness_factor"] == pytest.approx(np.sqrt(60.0) / found["loop_length_mm"])


@pytest.mark.parametrize("tex, tightness", [(20.0, 1.2), (120.0, 1.6)])
def test_plain_jersey_at_munden_densities_packs_to_his_loop_length(tex, tightness):
    """Plain jersey knitted at tightness factor K and relaxed dry has, by Munden (1959),
    courses/cm = 5.0 / l and wales/cm = 3.8 / l (l the loop length in cm, l = sqrt(tex)
    / K mm): knitted at those densities, the loop that packs has that length - kc and kw
    within 10 % of 5.0 and 3.8 - at both ends of the tex range and of K 1.2-1.6."""
    loop_cm = np.sqrt(tex) / tightness / 10.0
    knit = Knit("stockinette", 3.8 / loop_cm, 5.0 / loop_cm, tex)
    found = knit_densities(knit, knit.geometry("wool"))
    assert found["kc"] == pytest.approx(5.0, rel=0.1) and found["kw"] == pytest.approx(3.8, rel=0.1)


def test_bad_knits_are_refused_by_name():
    with pytest.raises(InputError, match="pattern"):
        Knit("seed")
    with pytest.raises(InputError, match="wales_per_cm"):
        Knit("stockinette", 0.0)
    with pytest.raises(InputError, match="free_packing"):
        Knit(free_packing=0.0)
    with pytest.raises(InputError, match="jammed"):
        Knit("stockinette", 30.0, 40.0, 200.0).geometry("wool")
