"""Flat fabric coordinates mapped onto UV-mapped meshes: distance to the surface,
thread density measured along the surface, yarns ending at UV seams, bad meshes
refused by name. Meshes built here: a plane, a cylinder with a UV seam, a sphere
patch whose UV map stretches."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.textile.surface import (
    LOCATE_ENTRIES,
    UVSurface,
    locate_cell,
    on_chart,
    surface_paths,
)
from fibercloth_dev.meshes import grid_mesh


def lines_along_u(count: int, spacing: float, length: float, height: float):
    """Flat polylines along x (U) at y = k * spacing, z = height."""
    x = np.linspace(0.0, length, 200)
    return [
        np.stack([x, np.full_like(x, k * spacing), np.full_like(x, height)], 1)
        for k in range(count)
    ]


def test_plane_keeps_heights_and_densities():
    """On a 2 x 2 cm plane with an isometric UV map: s_u = s_v = 0.02 m per UV unit,
    points land at their height above the plane (to 1e-12 m) and 40 ends per cm come
    out 40 per cm along the surface."""
    pos, tri, uv = grid_mesh(8, 8, lambda s, t: (0.02 * s, 0.02 * t, 0 * s), lambda s, t: (s, t))
    surface = UVSurface(pos, tri, uv)
    assert surface.scale_u == pytest.approx(0.02) and surface.scale_v == pytest.approx(0.02)
    assert surface.stretch == pytest.approx((1.0, 1.0))
    yarns = surface_paths(surface, lines_along_u(20, 0.01 / 40, 0.015, 1e-4), (0.01, 0.01))
    assert len(yarns) == 20
    for yarn in yarns:
        np.testing.assert_allclose(yarn[:, 2], 1e-4, atol=1e-12)
    gaps = np.diff([y[0, 1] for y in yarns])
    assert 0.01 / gaps.mean() == pytest.approx(40.0, rel=1e-9)


def test_cylinder_wraps_yarns_round_and_keeps_the_density():
    """A cylinder (r = 1 cm, 2 cm tall, 256 facets, u around, v along the axis, a UV
    seam at u = 0/1): yarns along U come back round it at their height (distance
    from the axis r + h, within the facets' chord error r (1 - cos(pi / 256)) =
    0.08 um), adjacent yarns are 1 / (30 per cm) apart along the surface within 2 %,
    and a yarn reaching the seam ends there instead of crossing it."""
    r, h, n = 0.01, 0.02, 256

    def place(s, t):
        a = 2 * math.pi * s
        return r * np.cos(a), r * np.sin(a), h * t

    surface = UVSurface(*grid_mesh(n, 8, place, lambda s, t: (s, t)))
    circumference = 2 * math.pi * r
    height = 2e-4
    yarns = surface_paths(
        surface, lines_along_u(10, 0.01 / 30, 1.2 * circumference, height), (0.0, 0.2)
    )
    assert len(yarns) == 10  # each ends at the seam (u = 1) instead of wrapping twice
    chord = r * (1 - math.cos(math.pi / n))
    for yarn in yarns:
        radial = np.hypot(yarn[:, 0], yarn[:, 1])
        assert np.all(np.abs(radial - (r + height)) <= chord * (1 + height / r) + 1e-12)
        assert np.max(np.linalg.norm(np.diff(yarn, axis=0), axis=1)) < 0.01 * circumference
    along = np.diff([y[0, 2] for y in yarns])
    assert 0.01 / along.mean() == pytest.approx(30.0, rel=0.02)


def test_sphere_patch_reports_its_stretch_and_keeps_the_density_along_v():
    """A sphere patch (r = 5 cm, latitude +-40 deg, longitude +-60 deg, u = longitude,
    v = latitude): metres per UV unit along U vary as cos(latitude), which ``stretch``
    reports (cos 40 deg / median to 1 / median); along V the map is exact, so yarns laid
    along U at 25 per cm are 25 per cm apart along the surface within 2 %, and every
    point lies at its height above the sphere (within the facets' chord error)."""
    r = 0.05
    lat, lon = math.radians(40), math.radians(60)

    def place(s, t):
        phi, theta = (2 * s - 1) * lon, (2 * t - 1) * lat
        return r * np.cos(theta) * np.cos(phi), r * np.cos(theta) * np.sin(phi), r * np.sin(theta)

    surface = UVSurface(*grid_mesh(96, 96, place, lambda s, t: (s, t)))
    low, high = surface.stretch
    assert high / low == pytest.approx(1 / math.cos(lat), rel=0.02)
    yarns = surface_paths(surface, lines_along_u(12, 0.01 / 25, 0.05, 3e-4), (0.1, 0.45))
    assert len(yarns) == 12
    chord = r * (1 - math.cos(max(2 * lon, 2 * lat) / 96 / 2))
    for yarn in yarns:
        assert np.all(np.abs(np.linalg.norm(yarn, axis=1) - (r + 3e-4)) <= 2 * chord + 1e-12)
    mid = [y[len(y) // 2] for y in yarns]
    along = [
        r * math.acos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))
        for a, b in zip(mid[:-1], mid[1:], strict=True)
    ]
    assert 0.01 / np.mean(along) == pytest.approx(25.0, rel=0.02)


def test_yarns_end_at_a_gap_between_uv_islands():
    """A plane whose right half's UVs are shifted by 0.2 (two islands, a gap between):
    a yarn across both is cut in two, and no piece spans the gap."""
    pos, tri, uv = grid_mesh(8, 4, lambda s, t: (0.02 * s, 0.01 * t, 0 * s), lambda s, t: (s, t))
    right = uv[:, :, 0].mean(axis=1) > 0.5
    uv[right, :, 0] += 0.2
    surface = UVSurface(pos, tri, uv)
    yarns = surface_paths(surface, lines_along_u(1, 0.0, 0.025, 0.0), (0.0, 0.5))
    assert len(yarns) == 2
    assert all(np.max(np.linalg.norm(np.diff(y, axis=0), axis=1)) < 0.001 for y in yarns)


def two_panels_touching_in_uv(gap_m: float):
    """Two 1 x 1 cm panels ``gap_m`` apart along x whose UV islands touch at u = 0.5
    (the left panel maps u 0-0.5, the right 0.5-1): continuous in UV, not in 3D."""
    panels = [
        grid_mesh(
            4,
            4,
            lambda s, t, x=x: (x + 0.01 * s, 0.01 * t, 0 * s),
            lambda s, t, u=u: (u + 0.5 * s, t),
        )
        for x, u in ((0.0, 0.0), (0.01 + gap_m, 0.5))
    ]
    offset = len(panels[0][0])
    return UVSurface(
        np.concatenate([panels[0][0], panels[1][0]]),
        np.concatenate([panels[0][1], panels[1][1] + offset]),
        np.concatenate([panels[0][2], panels[1][2]]),
    )


@pytest.mark.parametrize("gap_m", [3e-3, 3e-4])
def test_yarns_are_cut_where_touching_uv_islands_part_in_3d(gap_m):
    """Two panels apart in 3D (3 mm, and 0.3 mm: three 0.1 mm sample steps; a step is
    cut when it goes more than twice as far as the UV map predicts) whose UV islands
    touch: every yarn across the join is cut there (two pieces, one per panel), no
    step of a piece is longer than twice the sample spacing, and on one continuous
    panel of the same chart nothing is cut."""
    surface = two_panels_touching_in_uv(gap_m)
    lines = lines_along_u(12, 0.01 / 12, 0.02, 0.0)  # 200 samples over 2 cm: 0.1 mm steps
    yarns = surface_paths(surface, lines, (0.0, 0.04))
    assert len(yarns) == 2 * len(lines)
    step = 0.02 / 199
    assert max(np.linalg.norm(np.diff(y, axis=0), axis=1).max() for y in yarns) < 2 * step
    assert sum(len(y) for y in yarns) >= len(lines) * (200 - 2)  # at most one sample lost
    joined = UVSurface(
        *grid_mesh(8, 4, lambda s, t: (0.02 * s, 0.01 * t, 0 * s), lambda s, t: (s, t))
    )
    assert len(surface_paths(joined, lines, (0.0, 0.04))) == len(lines)


def test_chart_cuts_by_probes_equal_locating_every_point():
    """on_chart (every 8th point and each polyline's ends located, the rest only
    between probes that disagree) gives exactly what locating every point gives, for
    straight polylines in random directions over two UV islands whose gap is wider
    than 8 samples."""
    pos, tri, uv = grid_mesh(8, 4, lambda s, t: (0.02 * s, 0.01 * t, 0 * s), lambda s, t: (s, t))
    uv[uv[:, :, 0].mean(axis=1) > 0.5, :, 0] += 0.2
    surface = UVSurface(pos, tri, uv)
    rng = np.random.default_rng(5)
    paths = []
    for _ in range(80):  # straight polylines like threads, 0.002 UV apart, any direction
        start, angle = rng.uniform([-0.1, -0.1], [1.3, 1.1]), rng.uniform(0, 2 * np.pi)
        steps = np.arange(int(rng.integers(2, 600)))[:, None] * 0.002
        paths.append(start + steps * [np.cos(angle), np.sin(angle)])
    starts = np.cumsum([len(p) for p in paths])[:-1]
    points = np.concatenate(paths)
    expected = surface.locate(points)[0] >= 0
    assert 0.2 < expected.mean() < 0.9
    np.testing.assert_array_equal(on_chart(surface, points, starts), expected)


def test_locate_finds_each_points_triangle_on_its_finer_grid():
    """A grid mesh with a few fine rows among coarse ones: the lookup grid's cells are
    under the median triangle's box where the listed cells stay within budget (a
    regular grid: 0.375 of it), never over it (a few huge boxes among many small
    ones); every point's triangle and weights equal a brute-force test of every
    triangle."""
    rows = np.r_[np.linspace(0.0, 0.5, 41), np.linspace(0.5, 1.0, 6)[1:]]
    positions, triangles, uv = grid_mesh(
        30,
        len(rows) - 1,
        lambda s, t: (s, np.interp(t, np.linspace(0, 1, len(rows)), rows), 0 * s),
        lambda s, t: (s, np.interp(t, np.linspace(0, 1, len(rows)), rows)),
    )
    surface = UVSurface(positions, triangles, uv)
    low, high = uv.min(axis=1), uv.max(axis=1)
    cell = surface.grid.cell
    median = np.median(high - low, axis=0)
    assert np.all(cell < median)
    assert np.prod(np.floor((high - low) / cell) + 2, axis=1).sum() <= LOCATE_ENTRIES * len(low)
    tiny = np.repeat([[0.0, 0.0], [1.0, 1.0]], [1000, 10], axis=0)
    sizes = np.repeat([1e-3, 0.5], [1000, 10])[:, None]
    assert np.all(locate_cell(tiny, tiny + sizes, np.full(2, 1e-9)) == 1e-3)
    points = np.random.default_rng(3).random((2000, 2))
    found, weights = surface.locate(points)
    assert np.all(found >= 0)  # the chart covers the unit square
    corners = uv[None]  # brute force: barycentric coordinates in every triangle
    e1, e2 = corners[..., 1, :] - corners[..., 0, :], corners[..., 2, :] - corners[..., 0, :]
    d = points[:, None, :] - corners[..., 0, :]
    det = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    w1 = (d[..., 0] * e2[..., 1] - d[..., 1] * e2[..., 0]) / det
    w2 = (e1[..., 0] * d[..., 1] - e1[..., 1] * d[..., 0]) / det
    inside = (w1 >= -1e-9) & (w2 >= -1e-9) & (1 - w1 - w2 >= -1e-9)
    assert np.all(inside[np.arange(len(points)), found])
    k = np.arange(len(points))
    expected = np.stack([1 - w1[k, found] - w2[k, found], w1[k, found], w2[k, found]], 1)
    assert np.allclose(weights, expected, atol=1e-12)


@pytest.mark.parametrize(
    "change, message",
    [
        ("no faces", "has no faces"),
        ("no uv", "has no UV map"),
        ("zero-area face", "zero-area faces"),
        ("flat uv", "degenerate UVs"),
        ("near-zero uv", r"1 faces with degenerate UVs .* of 8 \(faces 0\)"),
        ("nan", "NaN or infinite"),
    ],
)
def test_bad_meshes_are_refused_by_name(change, message):
    pos, tri, uv = grid_mesh(2, 2, lambda s, t: (s, t, 0 * s), lambda s, t: (s, t))
    if change == "no faces":
        tri, uv = np.zeros((0, 3), int), np.zeros((0, 3, 2))
    elif change == "no uv":
        uv = np.zeros((0, 2))
    elif change == "zero-area face":
        pos = pos.copy()
        pos[tri[0, 1]] = pos[tri[0, 0]]
        pos[tri[0, 2]] = pos[tri[0, 0]]
    elif change == "flat uv":
        uv = uv.copy()
        uv[0] = uv[0, 0]
    elif change == "near-zero uv":  # 1e-5 of its size: a stretch of 1e5 along a side
        uv = uv.copy()
        uv[0] = uv[0, 0] + 1e-5 * (uv[0] - uv[0, 0])
    elif change == "nan":
        pos = pos.copy()
        pos[0, 0] = np.nan
    with pytest.raises(InputError, match=message):
        UVSurface(pos, tri, uv)


def test_fabric_fibers_wrap_a_cylinder_within_the_fabric_thickness():
    """A 14 tex cotton plain weave at 36 x 30 /cm over a cylinder patch (r = 3 mm, a
    quarter turn, 3 mm tall): as many warps and wefts as the chart holds at those
    densities along the surface, and every fiber centre within half the fabric's
    thickness (plus the facets' chord error) of the cylinder."""
    from fibercloth_addon.core.textile.fabric import Fabric
    from fibercloth_addon.core.textile.surface import fabric_on_surface
    from fibercloth_addon.core.textile.yarn import default_yarn

    r, h, n = 0.003, 0.003, 64

    def place(s, t):
        a = 0.5 * math.pi * s
        return r * np.cos(a), r * np.sin(a), h * t

    surface = UVSurface(*grid_mesh(n, 8, place, lambda s, t: (s, t)))
    fabric = Fabric("plain", 36.0, 30.0, 14.0, 14.0)
    warp, weft, summary = fabric_on_surface(surface, fabric, "cotton", default_yarn("cotton"))
    arc = 0.5 * math.pi * r
    assert summary["warps"] == int(h * 3600) and summary["wefts"] == int(surface.scale_u * 3000)
    assert surface.scale_u == pytest.approx(arc, rel=1e-3)
    thickness = fabric.geometry("cotton").thickness_m
    chord = r * (1 - math.cos(0.25 * math.pi / n))
    for bundle in warp + weft:
        core = bundle.points[bundle.flyaway == 0].reshape(-1, 3)
        radial = np.hypot(core[:, 0], core[:, 1])
        assert np.all(np.abs(radial - r) <= 0.5 * thickness + chord + 1e-9)


def test_a_moved_surface_keeps_the_weave_at_its_uvs_and_reports_the_stretch():
    """A 2 x 2 cm plane stretched 1.25x along x and sheared by 0.1 (x += 0.1 y): the
    moved surface keeps the woven scale (0.02 m per UV unit), so a flat point lands
    at the same UV - at x = 1.25 u' + 0.1 v' of the moved plane exactly - and the
    spacing factors are the map's own: |dP/du| / s_u = 1.25, |dP/dv| / s_v =
    sqrt(1 + 0.1^2), the U-V angle acos(0.1 x 1.25 / (1.25 sqrt(1.01)))."""
    pos, tri, uv = grid_mesh(6, 6, lambda s, t: (0.02 * s, 0.02 * t, 0 * s), lambda s, t: (s, t))
    rest = UVSurface(pos, tri, uv)
    moved_pos = pos.copy()
    moved_pos[:, 0] = 1.25 * pos[:, 0] + 0.1 * pos[:, 1]
    frame = rest.moved(moved_pos)
    assert (frame.scale_u, frame.scale_v) == (rest.scale_u, rest.scale_v)
    flat = np.array([[0.004, 0.007, 1e-4], [0.011, 0.013, 0.0]])
    origin = np.array([0.1, 0.05])
    points, valid = frame.map_flat(flat, origin)
    assert valid.all()
    u, v = (origin + flat[:, :2] / 0.02).T * 0.02
    np.testing.assert_allclose(points[:, 0], 1.25 * u + 0.1 * v, atol=1e-15)
    np.testing.assert_allclose(points[:, 2], flat[:, 2], atol=1e-15)
    factors = frame.spacing_factors()
    assert factors["along_u"] == pytest.approx((1.25, 1.25), rel=1e-12)
    assert factors["along_v"] == pytest.approx((math.sqrt(1.01),) * 2, rel=1e-12)
    angle = math.degrees(math.acos(0.1 / math.sqrt(1.01)))
    assert factors["uv_angle_deg"] == pytest.approx((angle, angle), rel=1e-9)
    assert rest.spacing_factors()["uv_angle_deg"] == pytest.approx((90.0, 90.0))
    with pytest.raises(InputError, match="vertices"):
        rest.moved(pos[:-1])
    with pytest.raises(InputError, match="NaN"):
        rest.moved(np.where(pos == pos.max(), np.nan, pos))


def test_bundles_mapped_in_one_batch_equal_each_mapped_alone():
    """A cotton plain weave's bundles laid a little off a cylinder's chart (a quarter
    turn, 3 mm tall), so the chart cuts some yarns: mapped together (every yarn's
    centroids located in one batch, the cut yarns and the hairs point by point in
    batches) they are, bit for bit, each bundle mapped on its own - the batch changes
    no point's triangle - and some fibers are dropped off the chart."""
    from fibercloth_addon.core.textile.fabric import Fabric
    from fibercloth_addon.core.textile.surface import bundles_on_surface, surface_layout
    from fibercloth_addon.core.textile.swatch import fabric_set_bundles
    from fibercloth_addon.core.textile.yarn import default_yarn

    def place(s, t):
        a = 0.5 * math.pi * s
        return 0.003 * np.cos(a), 0.003 * np.sin(a), 0.003 * t

    surface = UVSurface(*grid_mesh(64, 8, place, lambda s, t: (s, t)))
    fabric = Fabric("plain", 36.0, 30.0, 14.0, 14.0)
    layout = surface_layout(surface, fabric, "cotton")
    flat = [list(layout.set_paths(k)) for k in (0, 1)]
    warp, weft = fabric_set_bundles(fabric, "cotton", default_yarn("cotton"), *flat)
    bundles = warp + weft
    origin = layout.origin - 0.1  # a tenth of the chart off it, on both sides
    for bind in (True, False):
        together = bundles_on_surface(surface, bundles, origin, bind)
        alone = [m for b in bundles for m in bundles_on_surface(surface, [b], origin, bind)]
        assert len(together) == len(alone) > 0
        kept = sum(b.fiber_count for b in together)
        assert 0 < kept < sum(b.fiber_count for b in bundles)
        assert any(b.flyaway.max() == 2 for b in together)  # hairs mapped point by point
        for a, b in zip(together, alone, strict=True):
            assert np.array_equal(a.points, b.points) and np.array_equal(a.flyaway, b.flyaway)
            assert (a.surface_uvh is None) == (not bind)
            if bind:
                assert np.array_equal(a.surface_uvh, b.surface_uvh)
