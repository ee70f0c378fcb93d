"""Cross-section library: validity, normalization, smoothness, symmetry (no bpy)."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.fiber.crosssection import (
    _bspline_segments,
    _ellipse_segments,
    build_section,
    cross_sections,
    get_cross_section,
)
from fibercloth_addon.core.fiber.fibers import FIBER_TYPES, FIBERS


def test_library_covers_every_fiber_and_required_variants():
    lib = cross_sections()
    assert {
        "polyester_round",
        "polyester_trilobal",
        "silk_triangular",
        "silk_flat",
        "cotton_bean",
        "cotton_mercerized",
        "wool",
    } <= set(lib)
    assert {t.cross_section for t in FIBER_TYPES.values()} <= set(lib)
    assert lib["cotton_bean"].hole.any() and lib["cotton_mercerized"].hole.any()
    assert lib["wool"].cuticle_tilt_deg > 0


@pytest.mark.parametrize("name", sorted(cross_sections()))
def test_profiles_validate_and_have_unit_equivalent_diameter(name):
    section = cross_sections()[name]
    section.validate()
    outer_area = (
        section.area()
        + sum(  # material area plus the lumen area
            -0.5 * float(np.sum(lp[:-1, 0] * lp[1:, 1] - lp[1:, 0] * lp[:-1, 1]))
            for lp in section.polyline(32)[1:]
        )
    )
    assert outer_area == pytest.approx(math.pi / 4, rel=2e-4)
    ellipse = section.bounding_ellipse()
    assert 0 < ellipse["minor"] <= ellipse["major"] and 0 < ellipse["aspect_ratio"] <= 1


def test_fiber_aspect_ratios_match_their_default_profiles():
    for fiber, row in FIBER_TYPES.items():
        measured = cross_sections()[row.cross_section].bounding_ellipse()["aspect_ratio"]
        assert FIBERS[fiber].aspect_ratio == pytest.approx(measured, abs=0.01), fiber


def test_exact_ellipse_and_its_bounding_ellipse():
    section = build_section("e", _ellipse_segments(2.0, 1.0), rotation_order=2)
    u = np.linspace(0, 1, 50)
    for s in range(section.segment_count):
        p = section.points(u, np.full(50, s))
        a, b = section.bounding_ellipse()["major"], section.bounding_ellipse()["minor"]
        np.testing.assert_allclose((p[:, 0] / a) ** 2 + (p[:, 1] / b) ** 2, 1.0, atol=1e-9)


@pytest.mark.parametrize("name", sorted(cross_sections()))
def test_boundaries_are_smooth_across_segment_joins(name):
    """Normals at the end of each segment equal those at the start of the next."""
    sec = cross_sections()[name]
    _, n_end = sec.points_and_normals(np.ones(sec.segment_count), np.arange(sec.segment_count))
    nxt = np.arange(sec.segment_count) + 1
    joined = np.linalg.norm(sec.p2 - sec.p0[np.minimum(nxt, sec.segment_count - 1)], axis=1) < 1e-12
    nxt = np.where(joined, nxt, 0)
    _, n_start = sec.points_and_normals(
        np.zeros(sec.segment_count), np.minimum(nxt, sec.segment_count - 1)
    )
    closes = ~joined  # last segment of a loop joins its loop's first segment
    starts = np.r_[0, np.flatnonzero(~joined)[:-1] + 1]
    n_start[closes] = sec.points_and_normals(np.zeros(len(starts)), starts)[1]
    assert np.max(np.linalg.norm(n_end - n_start, axis=1)) < 1e-9


def test_no_false_caustics_on_the_circle():
    """A parallel beam reflected by the circle spreads over a continuum of directions;
    a 64-gon reflects it into 32 (DESIGN: false caustics)."""
    sec = cross_sections()["polyester_round"]
    h = np.linspace(-0.49, 0.49, 2001)
    # Hit point of a ray travelling along -x at height y = h on the exact profile.
    theta = np.arcsin(h / 0.5)
    segments = np.minimum(
        (np.mod(theta, 2 * np.pi) / (2 * np.pi) * sec.segment_count).astype(int),
        sec.segment_count - 1,
    )
    u = np.mod(theta, 2 * np.pi) / (2 * np.pi) * sec.segment_count - segments
    _, n = sec.points_and_normals(u, segments)
    d = np.array([-1.0, 0.0])
    reflected = d - 2 * (n @ d)[:, None] * n
    angles = np.round(np.arctan2(reflected[:, 1], reflected[:, 0]), 6)
    assert len(np.unique(angles)) > 1900


def test_mirror_symmetric_profiles_are_mirror_symmetric():
    for name, sec in cross_sections().items():
        if not sec.mirror:
            continue
        outline = sec.polyline(16)[0][:-1]
        mirrored = outline * np.array([1.0, -1.0])
        dist = np.min(np.linalg.norm(outline[:, None] - mirrored[None], axis=2), axis=1)
        assert dist.max() < 5e-3, name


def test_invalid_profiles_rejected():
    t = 2 * np.pi * np.arange(40) / 40
    figure_eight = np.stack([np.sin(t), np.sin(t) * np.cos(t)], axis=1)
    with pytest.raises(ValueError, match="intersects itself|counter-clockwise"):
        build_section("eight", _bspline_segments(figure_eight))
    clockwise = np.stack([np.cos(-t), np.sin(-t)], axis=1)
    with pytest.raises(ValueError, match="not counter-clockwise"):
        build_section("cw", _bspline_segments(clockwise))
    with pytest.raises(ValueError, match="not inside"):
        build_section("hole", _ellipse_segments(1, 1), holes=[_ellipse_segments(0.2, 0.2, (3, 0))])
    with pytest.raises(ValueError, match="unknown cross_section"):
        get_cross_section("hexagon")
