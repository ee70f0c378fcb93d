"""Woven fabric in textile units: yarn diameter from tex against Peirce's empirical
rule, the generated thread paths against Peirce's closed-form crimp and thickness, the
classic jamming limit, contact without interpenetration at every crossing."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.fibers import get_fiber
from fibercloth_addon.core.textile.fabric import (
    Fabric,
    fabric_paths,
    fibers_in_yarn,
    peirce_angle,
    peirce_crimp,
    yarn_diameter_m,
)
from fibercloth_addon.core.textile.weave import WEAVE_PATTERNS


@pytest.mark.parametrize("tex", [5.0, 20.0, 60.0])
def test_cotton_yarn_diameter_follows_peirces_rule(tex):
    """Peirce's empirical cotton rule d = 1 / (28 sqrt(Ne)) inch (Ne = 590.5 / tex), i.e.
    d = 0.0373 sqrt(tex) mm, corresponds to a yarn of 1.1 cm3/g: cotton (1.52 g/cm3)
    at a packing fraction of 0.6. Within 2 %."""
    peirce_mm = 25.4 / (28.0 * math.sqrt(590.5 / tex))
    assert yarn_diameter_m(tex, "cotton", 0.6) * 1e3 == pytest.approx(peirce_mm, rel=0.02)


def test_fiber_count_fills_the_yarn_at_its_packing():
    """N fibers of radius r in a yarn of diameter d: N r^2 / (d / 2)^2 = packing."""
    spec = get_fiber("silk")
    n = fibers_in_yarn(12.0, "silk")
    d = yarn_diameter_m(12.0, "silk", 0.6)
    assert n * spec.radius_m**2 / (0.5 * d) ** 2 == pytest.approx(0.6, rel=1e-9)


def test_jamming_limit_of_round_balanced_threads():
    """Peirce's jammed plain weave of equal round threads: the straight part vanishes,
    h = D / 2 gives theta = 60 deg and p = D sin 60 = 0.866 D. At that spacing (plus
    1e-9) the angle is 60 deg; below it the fabric is refused as jammed."""
    d = 1.0
    theta = peirce_angle(math.sin(math.pi / 3) * (1 + 1e-9) * d, 0.5 * d, d, "ends_per_cm")
    assert math.degrees(theta) == pytest.approx(60.0, abs=0.05)
    with pytest.raises(InputError, match="ends_per_cm: the yarns are jammed"):
        peirce_angle(0.85 * d, 0.5 * d, d, "ends_per_cm")


@pytest.mark.parametrize("pattern", sorted(WEAVE_PATTERNS))
def test_paths_have_peirces_crimp_thickness_and_no_interpenetration(pattern):
    """On every pattern: (1) each plain interlacing of the generated path has Peirce's
    crimp (arc length over spacing, summed numerically on a fine polyline, against
    the closed form) within 0.2 %; (2) the swatch's thickness is the geometry's
    within 0.5 %; (3) at every crossing and 0.3 spacings either side, warp and weft
    centrelines (round yarns) stay at least D/2 apart, the contact distance, within
    1e-6 relative."""
    fabric = Fabric(pattern, 36.0, 30.0, 14.0, 14.0, flattening=1.0)
    g = fabric.geometry("cotton")
    warps, wefts = fabric_paths(fabric, "cotton", 6, 6, samples_per_crossing=400)
    if pattern == "plain":
        warp = warps[0]
        p = fabric.weft_spacing_m
        inside = (warp[:, 0] >= 0.0) & (warp[:, 0] <= p * 5 + 1e-12)
        seg = np.diff(warp[inside], axis=0)
        crimp = np.linalg.norm(seg, axis=1).sum() / (5 * p) - 1.0
        assert crimp == pytest.approx(g.warp_crimp, rel=2e-3)
        assert g.warp_crimp == pytest.approx(peirce_crimp(p, g.contact_m, g.warp_angle))
    warp_section, weft_section = fabric.sections("cotton")
    top = max(
        max(w[:, 2].max() for w in warps) + 0.5 * warp_section.height_m,
        max(w[:, 2].max() for w in wefts) + 0.5 * weft_section.height_m,
    )
    bottom = min(
        min(w[:, 2].min() for w in warps) - 0.5 * warp_section.height_m,
        min(w[:, 2].min() for w in wefts) - 0.5 * weft_section.height_m,
    )
    assert top - bottom == pytest.approx(g.thickness_m, rel=5e-3)
    for j, warp in enumerate(warps):
        for i, weft in enumerate(wefts):
            x0, y0 = i * fabric.weft_spacing_m, j * fabric.warp_spacing_m
            near_x = np.abs(warp[:, 0] - x0) <= 0.3 * fabric.weft_spacing_m
            z_weft = np.interp(y0, weft[:, 1], weft[:, 2])
            # the weft's centreline near the crossing: a line along y at x = x0
            gap = np.hypot(warp[near_x, 0] - x0, warp[near_x, 2] - z_weft)
            assert gap.min() >= 0.5 * g.contact_m * (1 - 1e-6), (pattern, i, j)


def test_flattened_sections_keep_their_area_and_fit_their_spacing():
    """Flattening keeps pi w h / 4 = pi d^2 / 4; a set packed tighter than its free
    width is as wide as its spacing (cover 1) and taller instead."""
    loose = Fabric("plain", 20.0, 20.0, 20.0, 20.0, flattening=1.5)
    dense = Fabric("plain", 70.0, 20.0, 20.0, 20.0, flattening=1.5)
    d = yarn_diameter_m(20.0, "cotton")
    for fabric in (loose, dense):
        for section in fabric.sections("cotton"):
            assert section.width_m * section.height_m == pytest.approx(d * d)
    assert loose.sections("cotton")[0].width_m == pytest.approx(d * math.sqrt(1.5))
    assert dense.sections("cotton")[0].width_m == pytest.approx(dense.warp_spacing_m)
    c1, c2, total = dense.cover("cotton")
    assert c1 == pytest.approx(1.0) and total == pytest.approx(1.0)


@pytest.mark.parametrize(
    "field, value",
    [
        ("pattern", "basket"),
        ("ends_per_cm", 0.0),
        ("picks_per_cm", 500.0),
        ("warp_tex", -1.0),
        ("packing", 0.95),
        ("flattening", 0.5),
    ],
)
def test_bad_fabric_values_are_refused_by_name(field, value):
    with pytest.raises(InputError, match=field):
        Fabric(**{field: value})


def closest_fiber_distance(warp, weft, x0: float, y0: float, window: float) -> float:
    """Smallest distance (m) from a warp fiber point to a weft fiber segment near the
    crossing at (x0, y0), over the regular fibers (no loop flyaways)."""
    points = warp.points[warp.flyaway == 0].reshape(-1, 3).astype(np.float64)
    points = points[np.abs(points[:, 0] - x0) < window]
    fibers = weft.points[weft.flyaway == 0].astype(np.float64)
    a, b = fibers[:, :-1].reshape(-1, 3), fibers[:, 1:].reshape(-1, 3)
    near = np.abs(a[:, 1] - y0) < window
    a, ab = a[near], (b - a)[near]
    t = (points @ ab.T - np.einsum("qk,qk->q", a, ab)[None]) / np.einsum("qk,qk->q", ab, ab)[None]
    closest = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return float(np.linalg.norm(points[:, None] - closest, axis=2).min())


@pytest.mark.parametrize("pattern", sorted(WEAVE_PATTERNS))
def test_woven_fibers_do_not_interpenetrate(pattern):
    """Fiber level, 4 x 4 yarns of 14 tex cotton at 36 x 30 /cm, flattened 1.4: at every
    crossing no warp fiber comes closer to a weft fiber than two fiber radii (point to
    segment, all regular fibers; loop flyaways and hairs, which leave the yarn, are not
    counted). Tolerance 0. Measured: the closest pair is 2.7-3.1 radii apart."""
    from fibercloth_addon.core.textile.swatch import fabric_bundles
    from fibercloth_addon.core.textile.yarn import default_yarn

    fabric = Fabric(pattern, 36.0, 30.0, 14.0, 14.0, flattening=1.4)
    warps, wefts = fabric_bundles("cotton", default_yarn("cotton"), fabric, 4, 4)
    r = get_fiber("cotton").radius_m
    yarn_warps = [b for b in warps if not np.all(b.flyaway == 2)]
    yarn_wefts = [b for b in wefts if not np.all(b.flyaway == 2)]
    assert len(yarn_warps) == len(yarn_wefts) == 4
    closest = min(
        closest_fiber_distance(
            warp,
            weft,
            i * fabric.weft_spacing_m,
            j * fabric.warp_spacing_m,
            0.6 * max(fabric.weft_spacing_m, fabric.warp_spacing_m),
        )
        for j, warp in enumerate(yarn_warps)
        for i, weft in enumerate(yarn_wefts)
    )
    assert closest >= 2.0 * r, closest / r


def test_flattened_paths_have_kemps_crimp():
    """With racetrack yarns the thread lies level over the crossing yarn's flat top:
    the generated plain-weave path's crimp (numerical arc length) is ``kemp_crimp``
    within 0.2 %."""
    from fibercloth_addon.core.textile.fabric import kemp_crimp

    fabric = Fabric("plain", 36.0, 30.0, 14.0, 14.0, flattening=1.6)
    g = fabric.geometry("cotton")
    warp = fabric_paths(fabric, "cotton", 1, 6, samples_per_crossing=400)[0][0]
    p = fabric.weft_spacing_m
    inside = (warp[:, 0] >= 0.0) & (warp[:, 0] <= 5 * p + 1e-12)
    crimp = np.linalg.norm(np.diff(warp[inside], axis=0), axis=1).sum() / (5 * p) - 1.0
    assert g.warp_flat_m > 0.0
    assert crimp == pytest.approx(g.warp_crimp, rel=2e-3)
    assert g.warp_crimp == pytest.approx(kemp_crimp(p, g.contact_m, g.warp_angle, g.warp_flat_m))


def test_every_bundled_preset_lays_out_its_fabric_at_its_densities():
    """Each bundled woven preset's fabric closes Peirce's equations (dense ones by packing
    their yarns tighter, never past MAX_PACKING) and its swatch layout spaces the warps
    1 / ends_per_cm and the wefts 1 / picks_per_cm apart (measured on the paths)."""
    from fibercloth_addon.core.presets.library import load_preset, preset_files
    from fibercloth_addon.core.textile.fabric import MAX_PACKING
    from fibercloth_addon.core.textile.swatch import preset_weave

    for name, path in preset_files().items():
        preset = load_preset(path)
        if preset.knit is not None:  # knitted: test_knit.py
            continue
        layout = preset_weave(preset)
        g = preset.fabric.geometry(preset.fiber_type)
        assert preset.fabric.packing <= g.packing <= MAX_PACKING, name
        warps, wefts = layout.paths()
        ends = 0.01 / np.diff([w[0, 1] for w in warps]).mean()
        picks = 0.01 / np.diff([w[0, 0] for w in wefts]).mean()
        assert ends == pytest.approx(preset.fabric.ends_per_cm, rel=1e-9), name
        assert picks == pytest.approx(preset.fabric.picks_per_cm, rel=1e-9), name


def test_a_fabric_denser_than_its_yarns_can_pack_is_refused():
    """Dense: the yarns pack tighter than their nominal 0.6 to fit; denser than
    hexagonal packing allows: refused, naming the density."""
    dense = Fabric("plain", 56.7, 29.9, 14.8, 14.8)
    assert dense.geometry("cotton").packing > 0.6
    with pytest.raises(
        InputError, match="ends_per_cm 120 x picks_per_cm 100: the yarns are jammed.*0.907"
    ):
        Fabric("plain", 120.0, 100.0, 30.0, 30.0).geometry("cotton")
