"""Knits on a UV-mapped surface: a cylinder (curved), wales and courses per cm measured
along the surface, the fibers at their loop depth about it, a seam cutting courses."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.textile.knit import Knit
from fibercloth_addon.core.textile.knit_layout import knit_on_surface
from fibercloth_addon.core.textile.surface import UVSurface
from fibercloth_addon.core.textile.yarn import default_yarn
from fibercloth_dev.meshes import grid_mesh

R, LENGTH, QUADS = 0.012, 0.02, 96


def cylinder() -> UVSurface:
    """Radius 12 mm, 20 mm long (axis z), U around (a seam at angle 0), V along."""
    pos, tri, uv = grid_mesh(
        QUADS,
        8,
        lambda s, t: (R * np.cos(2 * np.pi * s), R * np.sin(2 * np.pi * s), LENGTH * t),
        lambda s, t: (s, t),
    )
    return UVSurface(pos, tri, uv)


def test_a_knit_wraps_a_cylinder_at_its_densities_and_depth():
    """Stockinette, 5 wales x 7 courses per cm of 60 tex wool: the counts follow the
    surface (wales within 2 % of 5/cm round the circumference, courses of 7/cm along
    the length), and every regular fiber lies within the loop depth D plus the yarn
    radius plus the facets' chord error (R (1 - cos(pi / 96))) of the cylinder."""
    knit = Knit("stockinette", 5.0, 7.0, 60.0)
    yarn = default_yarn("wool", hair_density_per_m=0.0, loop_density_per_m=0.0, plies=2)
    bundles, summary = knit_on_surface(cylinder(), knit, "wool", yarn)
    circumference = 2 * math.pi * R
    assert summary["wales"] / (circumference * 100) == pytest.approx(5.0, rel=0.02)
    loop = summary["loop"]
    span = (summary["courses"] - 1) / 7.0 / 100 + loop["loop_height_m"] + 2 * loop["diameter_m"]
    assert span <= LENGTH + 1e-9 and LENGTH - span < 0.01 / 7.0  # as many courses as fit
    chord = R * (1 - math.cos(math.pi / QUADS))
    bound = loop["depth_m"] + 0.5 * loop["diameter_m"] + chord + 1e-6
    for bundle in bundles:
        points = bundle.points[bundle.flyaway == 0].reshape(-1, 3).astype(np.float64)
        radial = np.hypot(points[:, 0], points[:, 1]) - R
        assert np.all(np.abs(radial) <= bound), (np.abs(radial).max(), bound)
    assert len(bundles) == summary["courses"]  # every course kept, whole


def test_a_mesh_smaller_than_a_stitch_is_refused():
    pos, tri, uv = grid_mesh(2, 2, lambda s, t: (1e-3 * s, 1e-3 * t, 0 * s), lambda s, t: (s, t))
    with pytest.raises(InputError, match="smaller than one stitch"):
        knit_on_surface(UVSurface(pos, tri, uv), Knit(), "wool", default_yarn("wool"))


def test_a_gap_between_uv_islands_cuts_every_course():
    """A 2 x 2 cm plane whose right half's UVs are shifted by 0.2 (two islands): every
    course is cut in two at the gap, and no piece of yarn spans it (no step between
    neighbouring fiber points longer than a loop's height)."""
    pos, tri, uv = grid_mesh(8, 8, lambda s, t: (0.02 * s, 0.02 * t, 0 * s), lambda s, t: (s, t))
    uv[uv[:, :, 0].mean(axis=1) > 0.5, :, 0] += 0.2
    knit = Knit("rib_1x1", 5.0, 7.0, 60.0)
    yarn = default_yarn("wool", hair_density_per_m=0.0, loop_density_per_m=0.0, plies=2)
    bundles, summary = knit_on_surface(UVSurface(pos, tri, uv), knit, "wool", yarn)
    assert len(bundles) == 2 * summary["courses"]
    for bundle in bundles:
        steps = np.linalg.norm(np.diff(bundle.points.astype(np.float64), axis=1), axis=2)
        assert steps.max() < summary["loop"]["loop_height_m"]
