"""A knitted yarn's section in the fabric plane: its reaches' closed form beside
straight neighbours, the periodic lookup against the reaches computed on the knit
itself, and no fiber of a widened yarn deeper inside another yarn than a contact puts
it."""

import math
from dataclasses import replace

import numpy as np
import pytest

from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.textile.knit import (
    CONTACT_SQUEEZE,
    WIDTH_SNAP,
    Knit,
    course_paths,
    stitch_types,
    yarn_reaches,
)
from fibercloth_addon.core.textile.knit_widths import free_half_width_m, room_reaches
from fibercloth_addon.core.textile.paths import fabric_frames
from fibercloth_addon.core.textile.yarn import YarnSpec, yarn_fibers
from fibercloth_addon.core.textile.yarn_sets import yarn_set_bundles

D, FREE = 0.3e-3, 0.36e-3  # hard thickness and free half-width (m)


def straight(y: float, z: float = 0.0, n: int = 201) -> np.ndarray:
    """A straight yarn along x, 6 mm long, at (y, z) (m)."""
    return np.stack([np.linspace(0.0, 6e-3, n), np.full(n, y), np.full(n, z)], axis=1)


@pytest.mark.parametrize(
    "gap, lift",
    [
        (0.5e-3, 0.0),  # side by side: each takes half the gap
        (0.25e-3, 0.0),  # closer than two hard yarns: never under d / 2
        (1.0e-3, 0.0),  # far apart: free
        (0.5e-3, 0.15e-3),  # partly stacked
        (0.1e-3, 0.28e-3),  # nearly a layer apart
    ],
)
def test_two_straight_yarns_share_the_room_between_them(gap, lift):
    """Two parallel yarns at ``gap`` across and ``lift`` along the normal, away from
    their ends: the reach towards the other is the separating-axis bound
    sqrt(|v|^2 / 4 - (d_s / 2)^2 (U . v^)^2) / |X . v^| (at least d / 2, at most
    a_free), the reach away from it a_free and what the near side has no room for."""
    reaches = room_reaches([straight(0.0), straight(gap, lift)], D, FREE, 1e-3, 0.1)
    distance = math.hypot(gap, lift)
    bound = math.sqrt(distance**2 / 4 - (0.45 * D * lift / distance) ** 2) * distance / gap
    room = max(bound, D / 2)
    toward, away = min(room, FREE), FREE + max(FREE - room, 0.0)
    # X = tangent x up = -y along the first yarn: the second lies on its -X side.
    assert np.allclose(reaches[0][50:150], [toward, away], rtol=1e-9)
    assert np.allclose(reaches[1][50:150], [away, toward], rtol=1e-9)


def test_a_lone_yarn_is_free_and_its_own_turns_bound_it():
    """A lone straight yarn reaches a_free to both sides; a hairpin's two legs 0.4 mm
    apart, more than ``skip`` apart along it, reach half the gap towards each other and
    a_free plus the rest away."""
    (alone,) = room_reaches([straight(0.0)], D, FREE, 1e-3, 0.1)
    assert np.all(alone == FREE)
    legs = np.concatenate([straight(0.0), straight(0.4e-3)[::-1]])
    (reach,) = room_reaches([legs], D, FREE, 1e-3, 0.1)
    outer = 2 * FREE - 0.2e-3
    assert np.allclose(reach[50:150], [0.2e-3, outer])  # the other leg on -X
    assert np.allclose(reach[252:352], [0.2e-3, outer])  # reversed: -X points back at it


def test_the_free_half_width_holds_the_fibers_at_the_free_packing():
    """pi a_free (d / 2) p_free = pi (d / 2)^2 p: the hard yarn's fibers at p_free."""
    a = free_half_width_m(D, 0.6, 0.25)
    assert math.isclose(a * (D / 2) * 0.25, (D / 2) ** 2 * 0.6)
    assert free_half_width_m(D, 0.2, 0.25) == D / 2  # never under a round section


KNITS = [Knit("stockinette", 5.0, 7.0, 60.0), Knit("KP/PK", 5.0, 7.0, 60.0)]


def test_a_bulkier_yarn_spreads_wider_on_the_same_loops():
    """Free packing 0.25 -> 0.15: the same loop (the hard yarn's), every reach at least
    as wide, and wider where the yarn is free."""
    knit = KNITS[0]
    bulky = replace(knit, free_packing=0.15)
    shape = knit.geometry("wool")
    assert bulky.geometry("wool") == shape
    paths = course_paths(knit, shape, stitch_types(knit.pattern, 3, 4), 32)
    usual = np.concatenate([yarn_reaches(knit, shape)(p) for p in paths])
    wider = np.concatenate([yarn_reaches(bulky, shape)(p) for p in paths])
    assert np.all(wider >= usual - 1e-12) and wider.max() > usual.max()


@pytest.mark.parametrize("knit", KNITS, ids=lambda k: k.pattern)
def test_the_periodic_reaches_are_those_of_the_knit_itself(knit):
    """On the inner courses of an 8 x 8 patch, ``yarn_reaches`` (one repeat, the least
    of its samples within WIDTH_SNAP d) against ``room_reaches`` computed on the patch
    itself at other samples: the reaches agree within what a reach may change over a
    sample spacing and the snap distance (its slope, ``room_reaches``'s 0.5) for 99 %
    of points; pressed somewhere, wide elsewhere."""
    shape = knit.geometry("wool")
    d = shape.diameter_m
    paths = course_paths(knit, shape, stitch_types(knit.pattern, 8, 9), 64)
    free = free_half_width_m(d, knit.packing, knit.free_packing)
    direct = room_reaches(paths, d, free, math.pi * d, CONTACT_SQUEEZE)
    lookup = yarn_reaches(knit, shape)
    inner = slice(3, 6)
    x = np.concatenate([p[:, 0] for p in paths[inner]])
    keep = (x > 3 * knit.wale_spacing_m) & (x < 5 * knit.wale_spacing_m)
    ours = np.concatenate([lookup(p) for p in paths[inner]])[keep]
    truth = np.concatenate(direct[inner])[keep]
    spacing = max(float(np.linalg.norm(np.diff(p, axis=0), axis=1).max()) for p in paths)
    assert np.quantile(np.abs(ours - truth), 0.99) <= 0.5 * (spacing + WIDTH_SNAP * d)
    assert ours.min() >= 0.5 * d * (1 - 1e-9) and ours.max() > 0.9 * d


def envelope_depth(
    points: np.ndarray, path: np.ndarray, reaches: np.ndarray, d: float, mean: bool = False
) -> float:
    """For fiber points (n, 3), the least (``mean``: the mean) elliptical radius
    ((x - c) / a)^2 + (z / (d / 2))^2 of them about ``path``'s nearest centreline point,
    its section there (half-width a = (l + r) / 2, off the axis by c = (r - l) / 2 along
    X): < 1 inside that yarn's envelope."""
    _, up, across = fabric_frames(path)
    half, middle = reaches.sum(axis=1) / 2, (reaches[:, 1] - reaches[:, 0]) / 2
    radii = []
    for start in range(0, len(points), 2048):
        q = points[start : start + 2048]
        nearest = np.argmin(((q[:, None] - path[None]) ** 2).sum(axis=2), axis=1)
        v = q - path[nearest]
        x = (np.einsum("ij,ij->i", v, across[nearest]) - middle[nearest]) / half[nearest]
        z = np.einsum("ij,ij->i", v, up[nearest]) / (0.5 * d)
        radii.append(x * x + z * z)
    radii = np.concatenate(radii)
    return float(radii.mean() if mean else radii.min())


@pytest.mark.parametrize("knit", KNITS, ids=lambda k: k.pattern)
def test_a_widened_yarns_fibers_reach_no_deeper_into_another_than_a_contact_lets_them(knit):
    """Fiber by fiber (every point of a course's fibers, flyaways aside, against each
    other course's centreline sampled 4x finer, nearest point, in its section of its
    width): no fiber is deeper inside another yarn than a squeezed contact puts it -
    centrelines (1 - CONTACT_SQUEEZE) d apart put a fiber at the edge of one yarn at
    elliptical radius 1 - 2 CONTACT_SQUEEZE of the other - for the widened yarns as for
    the same fibers in round sections; and the widened yarns' fibers spread wider."""
    shape = knit.geometry("wool")
    d = shape.diameter_m
    yarn = YarnSpec(plies=2, fibers_per_ply=12, hair_density_per_m=0.0, loop_density_per_m=0.0)
    types = stitch_types(knit.pattern, 3, 4)
    paths, dense = course_paths(knit, shape, types, 32), course_paths(knit, shape, types, 128)
    reaches = yarn_reaches(knit, shape)
    sections = {"wide": (reaches, reaches), "round": (d, lambda p: np.full((len(p), 2), d / 2))}
    depths, spread = {}, {}
    for name, (section, envelope) in sections.items():
        depths[name], offsets = math.inf, []
        for j, path in enumerate(paths):
            (bundle,) = yarn_set_bundles([path], get_fiber("wool"), yarn, j, section=(section, d))
            mine = bundle.points.reshape(-1, 3).astype(np.float64)
            offsets.append(envelope_depth(mine, path, np.full((len(path), 2), d / 2), d, True))
            for other in dense[:j] + dense[j + 1 :]:
                depth = envelope_depth(mine, other, envelope(other), d)
                depths[name] = min(depths[name], depth)
        spread[name] = float(np.mean(offsets))
    assert min(depths.values()) >= (1.0 - 2.0 * CONTACT_SQUEEZE) ** 2, depths
    assert spread["wide"] > spread["round"], spread


@pytest.mark.parametrize("plies", [1, 2, 3])
def test_a_knitted_yarns_fibers_fill_its_width_evenly_at_every_turn_of_the_plies(plies):
    """A straight yarn in a section reaching (l, r) = (0.3, 0.5) mm, 0.3 mm high, its
    fibers placed exactly as the fill's model of the plies (no migration, loops or
    hairs): at axis samples a quarter and a half ply turn apart (the plies side by
    side, then one over the other), the fiber centres' places across the section
    follow an ellipse's share of area (Kolmogorov-Smirnov distance within the 1 %
    critical value 1.63 / sqrt(n) of n independent fibers), and every centre lies
    inside the half-ellipses less a fiber radius."""
    reach, height, radius = np.array([0.3e-3, 0.5e-3]), 0.3e-3, 16e-6
    spec = YarnSpec(
        plies=plies,
        fibers_per_ply=1200 // plies,
        migration_rho_min=1.0,
        loop_density_per_m=0.0,
        hair_density_per_m=0.0,
    )
    path = straight(0.0, n=2)
    bundle = yarn_fibers(path, spec, radius, 3, (lambda p: np.tile(reach, (len(p), 1)), height))
    points = bundle.points.astype(np.float64)  # (n, n_s, 3): along x, up z, across -y
    semi_u, semi_v = 0.5 * reach.sum() - radius, 0.5 * height - radius
    middle = 0.5 * (reach[1] - reach[0])
    place = (-points[..., 1] - middle) / semi_u
    assert np.all(place**2 + (points[..., 2] / semi_v) ** 2 <= 1.0 + 1e-5)
    per_turn = spec.samples_per_pitch * spec.ply_pitch_m / min(spec.ply_pitch_m, spec.fiber_pitch_m)
    n = len(points)
    for sample in (0, int(per_turn / 4), int(per_turn / 2)):
        xi = np.sort(place[:, sample])
        share = 0.5 + (xi * np.sqrt(1.0 - xi**2) + np.arcsin(xi)) / math.pi
        steps = np.arange(1, n + 1) / n
        distance = max(np.max(np.abs(steps - share)), np.max(np.abs(steps - 1.0 / n - share)))
        assert distance <= 1.63 / math.sqrt(n), (sample, distance)
