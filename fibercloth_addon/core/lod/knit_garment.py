"""Level of detail for knits on a mesh (no bpy): the weaves' chain (``core.lod``) for
weft-knitted courses - fiber curves where the camera resolves fibers, volume levels
of proxy fibers further away, a shadow volume or nothing off screen; thinned fiber
curves between them where the stitches still resolve (their width matched on the
same patch, ``patches.FlatPatch.width_match``).

The knit's chart is tiled as a weave's (``plan.plan_tiles``: the fabric's thickness is
the loops' depth range plus a yarn, the finest voxel a quarter of the yarn diameter,
at least three fiber diameters). Each course is cut where its tiles' level changes
(``plan.split_by_level``); fiber runs get every fiber (``knit.knit_bundles``), a
level's runs every m-th fiber and hair widened m times (the same fibers, a subset:
their projected width per volume, the mean extinction, is the real fibers'), m =
fibers per ply / (ply section / (h / 2)^2) (``sampling.proxy_count``). No course is
skipped at coarse levels (the loops of one course interlock with the next: dropping
courses would open the fabric) and the yarn keeps its own sampling (a knit's yarn
turns within a stitch, a few voxels at most). Each level's variance is matched to
the real fibers' transmittance on a flat patch of ``KNIT_PATCH_STITCHES`` stitches
(``KnitMatchPatch``, the weaves' ``patches.FlatPatch``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..fiber.fibers import FiberSpec, get_fiber
from ..textile.fabric import Fabric, fibers_in_yarn
from ..textile.knit import Knit, KnitGeometry, course_paths, knit_bundles, stitch_types
from ..textile.knit_layout import knit_extent, knit_origin, knit_summary
from ..textile.surface import UVSurface, bundles_on_surface, runs_on_surface
from ..textile.yarn import FiberBundle, YarnSpec
from .camera import CameraView
from .garment import GarmentParts, level_volume, parts_summary, scaled_radii
from .levels import curve_stride, is_built, is_curves
from .patches import FlatPatch, MatchPatch, cloth_content
from .plan import LevelPolicy, TilePlan, design_run_m, finest_voxel_m, plan_tiles, split_by_level
from .sampling import max_stride, proxy_count, thinned_yarn

KNIT_PATCH_STITCHES = 6  # side of the flat patch a knit's level is matched on, in stitches


def fibers_per_ply(knit: Knit, spec: FiberSpec, yarn: YarnSpec) -> int:
    """Real fibers in each ply of the knit's yarn (from its tex)."""
    return max(1, round(fibers_in_yarn(knit.tex, spec) / yarn.plies))


def proxy_every(knit: Knit, spec: FiberSpec, yarn: YarnSpec, shape: KnitGeometry, h: float) -> int:
    """Every how many real fibers of a ply a volume of voxel ``h`` keeps (and widens)."""
    real = fibers_per_ply(knit, spec, yarn)
    area = math.pi * shape.diameter_m**2 / 4.0 / yarn.plies
    return real // proxy_count(real, area, h)


class KnitMatchPatch(FlatPatch):
    """A flat square of the knit (``KNIT_PATCH_STITCHES`` stitches along its larger
    spacing): its courses' real fibers and a level's proxies."""

    spacings = KNIT_PATCH_STITCHES

    def __init__(
        self, knit: Knit, fiber: "str | FiberSpec", yarn: YarnSpec, cache_dir=None
    ) -> None:
        self.knit, self.spec, self.yarn = knit, get_fiber(fiber), yarn
        self.shape = knit.geometry(self.spec)
        spacing = max(knit.wale_spacing_m, knit.course_spacing_m)
        super().__init__(spacing, self.shape.thickness_m, cache_dir)

    def content(self) -> dict:
        return cloth_content(self.knit, self.spec, self.yarn)

    def finest_voxel_m(self) -> float:
        return finest_voxel_m(self.shape.diameter_m, self.spec.radius_m)

    def _courses(self, side_m: float) -> list[np.ndarray]:
        wales = math.ceil(side_m / self.knit.wale_spacing_m) + 1
        courses = math.ceil(side_m / self.knit.course_spacing_m) + 1
        types = stitch_types(self.knit.pattern, wales, courses + 1)
        return course_paths(self.knit, self.shape, types)

    def fibers_over(self, side_m: float, every: int = 1) -> list[FiberBundle]:
        return self.fibers_along(self._courses(side_m), every)

    def fibers_along(
        self, runs: list[np.ndarray], every: int, progress=None, design=None, indices=None
    ) -> list[FiberBundle]:
        """A curve level's fibers (every ``every``-th, ``thinned_yarn``) along flat runs
        (course ``indices`` of the weft ``design``, as ``knit_bundles``)."""
        yarn = thinned_yarn(self.yarn, every)
        return knit_bundles(self.knit, self.spec, yarn, runs, progress, every, design, indices)

    def proxies_over(self, level: int, voxel_m: float, side_m: float) -> list[FiberBundle]:
        return self.proxies(self._courses(side_m), voxel_m)

    def proxies(
        self, runs: list[np.ndarray], voxel_m: float, progress=None, design=None, indices=None
    ) -> list[FiberBundle]:
        """The proxy fibers of a volume of voxel ``voxel_m`` along flat course runs."""
        every = proxy_every(self.knit, self.spec, self.yarn, self.shape, voxel_m)
        return knit_bundles(self.knit, self.spec, self.yarn, runs, progress, every, design, indices)


def knit_plan(
    surface: UVSurface,
    knit: Knit,
    fiber,
    yarn: YarnSpec,
    camera: CameraView,
    policy: LevelPolicy,
    designs: tuple = (None, None),
) -> TilePlan:
    """The tile plan of ``knit`` over the surface's chart seen by ``camera`` (thinned
    curves while a stitch spans ``policy.yarn_px`` pixels; voxels resolving the
    courses' colour runs, the weft's of ``designs``, in the volume's own voxels: a
    knit's volume levels are not refined, ``LevelPolicy.refined_designs``)."""
    spec = get_fiber(fiber)
    shape = knit.geometry(spec)
    _, _, reach = knit_extent(surface, knit, shape)
    width_m, height_m = surface.uv_span * surface.metres_per_uv
    return plan_tiles(
        surface,
        knit_origin(surface, reach),
        (width_m, height_m),
        shape.thickness_m,
        camera,
        spec.radius_m,
        finest_voxel_m(shape.diameter_m, spec.radius_m),
        replace(policy, refined_designs=False),
        min(knit.wale_spacing_m, knit.course_spacing_m),
        max_stride(fibers_per_ply(knit, spec, yarn), policy.min_fibers_per_ply),
        design_run_m(designs[1:], (knit.course_spacing_m,)),
    )


def knit_garment_on_surface(
    surface: UVSurface,
    knit: Knit,
    fiber,
    yarn: YarnSpec,
    camera: CameraView,
    policy: LevelPolicy = LevelPolicy(),
    progress=None,
    skip_levels: "set[int] | None" = None,
    plan: "TilePlan | None" = None,
    cache_dir=None,
    design=None,
) -> GarmentParts:
    """``knit_layout.knit_on_surface`` at the detail ``camera`` needs: the courses split by
    tile level, fiber runs as fibers (``GarmentParts.warp``; ``weft`` stays empty),
    volume runs as the level's proxies (``LevelVolume``, matched on a
    ``KnitMatchPatch``, its matches cached in ``cache_dir``). ``skip_levels``: volume
    levels already cached. ``design``: the weft's, laying each course's look."""
    spec = get_fiber(fiber)
    shape = knit.geometry(spec)
    wales, courses, reach = knit_extent(surface, knit, shape)
    plan = plan or knit_plan(surface, knit, spec, yarn, camera, policy, (None, design))
    origin = knit_origin(surface, reach)
    paths = course_paths(knit, shape, stitch_types(knit.pattern, wales, courses + 1))
    runs: dict[int, list] = {}  # level -> (course index, run) pairs
    for course, run in runs_on_surface(surface, paths, origin, True):
        for level, piece in split_by_level(run, plan.levels_at(run)):
            if is_built(level) and level not in (skip_levels or ()):
                runs.setdefault(level, []).append((course, piece))
    patch = KnitMatchPatch(knit, spec, yarn, cache_dir)
    fibers, volumes, widths = [], {}, {}
    for index, level in enumerate(sorted(runs)):
        stage = (lambda f, i=index: progress((i + f) / len(runs))) if progress else None
        pieces, numbers = [p for _, p in runs[level]], [c for c, _ in runs[level]]
        if is_curves(level):
            flat = patch.fibers_along(pieces, curve_stride(level), stage, design, numbers)
            flat = scaled_radii(flat, patch.curve_factor(level, widths))
            fibers += bundles_on_surface(surface, flat, origin)
            continue
        h = plan.voxel_size(level)
        proxies = patch.proxies(pieces, h, stage, design, numbers)
        mapped = bundles_on_surface(surface, proxies, origin, bind=False)
        if mapped:
            volumes[level] = level_volume(mapped, level, h, patch)
    summary = {
        **knit_summary(surface, knit, shape, wales, courses),
        **parts_summary(plan, fibers, volumes, widths),
    }
    return GarmentParts(fibers, [], volumes, plan, summary)


def cloth_patch(cloth: "Fabric | Knit", fiber, yarn: YarnSpec, cache_dir=None) -> FlatPatch:
    """The flat patch a woven fabric's or a knit's levels are matched (and its
    volume's look fitted) on, its matches cached in ``cache_dir``."""
    if isinstance(cloth, Knit):
        return KnitMatchPatch(cloth, fiber, yarn, cache_dir)
    return MatchPatch(cloth, fiber, yarn, cache_dir)
