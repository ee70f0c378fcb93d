"""Flat patches a level is matched on (no bpy): a square of the fabric whose real
fibers' transmittance each volume level's variance and each thinned level's width
are matched to.

What a patch measures (its fibers' transmittance, each level's and grid's match, each
thinned level's width) is a few numbers that depend only on the cloth, the fiber,
the yarn and the match's settings: each is cached by that content in the cache's
``level_matches`` folder, so a garment, its volume's look fit and a swatch of the same
cloth trace the fibers once, and a second build traces nothing."""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import TypeVar

import numpy as np

from ..base import storage
from ..base.cache_entries import remembered_json
from ..fiber.fibers import get_fiber
from ..textile.fabric import set_length_ratio
from ..textile.knit import cloth_record
from ..textile.surface import UVSurface, surface_layout
from ..textile.yarn import FiberBundle
from ..volume.level_match import (
    MATCH_DIRECTIONS,
    MATCH_RAYS,
    LevelMatch,
    WidthMatch,
    fibers_transmittance,
    match_level,
    match_width,
    matched_grid,
    ray_origins,
)
from ..volume.refine import refined_by
from ..volume.voxelize import (
    VOXELIZER_VERSION,
    Segments,
    VoxelGrid,
    fiber_segments,
    subvoxels_for,
    voxelize,
)
from .levels import LOD_VERSION, curve_stride
from .plan import finest_voxel_m
from .sampling import (
    keeps_yarn,
    length_factor,
    level_bundles,
    look_capsules,
    look_run,
    run_points_per_voxel,
    thinned_set_bundles,
    volume_run,
    yarn_look_widths,
    yarn_proxies_at,
    yarn_proxy_bundles,
    yarn_proxy_radii,
)

MATCH_PATCH_SPACINGS = 16  # side of the flat patch a level is matched on, in yarn spacings
MATCH_CACHE_VERSION = 2  # part of the cached matches' keys: bump when a match changes
Measured = TypeVar("Measured")


def proxy_subvoxels(bundles: list[FiberBundle], voxel_m: float) -> int:
    """Sub-voxels per axis of a level: about one diameter of its regular proxies (the
    median; hair flyaways, which are not widened as much, aside)."""
    radii = np.concatenate([b.radius_m[b.flyaway != 2] for b in bundles])
    return subvoxels_for(voxel_m, 2.0 * float(np.median(radii)))


class FlatPatch:
    """A flat square of cloth (``spacings`` repeats of ``spacing`` inside its margins,
    more for voxels that need it) on which each volume level's transmittance is
    matched to the real fibers' (``level_match``): the fibers are traced once, each
    level's proxies are laid as on a garment and voxelized; a thinned curve level's
    width is matched on the same rays. Subclasses give the fibers (every m-th,
    widened, for a thinned level) and a volume level's proxies over a square from
    (0, 0) of a given side (``fibers_over``, ``proxies_over``) and the finest voxel
    (``finest_voxel_m``)."""

    spacings = MATCH_PATCH_SPACINGS

    def __init__(self, spacing_m: float, thickness_m: float, cache_dir=None) -> None:
        self.spacing, self.thickness = spacing_m, thickness_m
        self.cache_dir = cache_dir  # None: $FIBERCLOTH_CACHE or the user cache
        self._fibers: "list[FiberBundle] | None" = None
        self._segments: "Segments | None" = None
        self._reference: "tuple[float, float] | None" = None
        self._widths: dict[int, WidthMatch] = {}

    def content(self) -> dict:
        """Everything the patch's fibers and proxies depend on (JSON; the cache key)."""
        raise NotImplementedError

    def finest_voxel_m(self) -> float:
        raise NotImplementedError

    def fibers_over(self, side_m: float, every: int = 1) -> list[FiberBundle]:
        raise NotImplementedError

    def proxies_over(self, level: int, voxel_m: float, side_m: float) -> list[FiberBundle]:
        raise NotImplementedError

    def _margin(self, voxel_m: float) -> float:
        """Rays start this far inside the patch: past its cut yarn ends, a voxel and
        the widest sideways travel through the cloth (cos theta = 1/4)."""
        return 2.0 * self.spacing + voxel_m + 4.0 * self.thickness

    def rays(
        self, side_m: float, voxel_m: float, directions=MATCH_DIRECTIONS, rays=MATCH_RAYS, seed=0
    ) -> tuple[list, float]:
        """Ray origins per direction over a patch of ``side_m`` (crossing its mid-plane
        inside the margin) and a reach (m) that takes every ray through the cloth."""
        margin = self._margin(voxel_m)
        top = 2.0 * self.thickness + voxel_m
        low, high = np.full(2, margin), np.full(2, side_m - margin)
        origins = ray_origins(low, high, 0.5 * self.thickness, top, directions, rays, seed)
        return origins, 4.0 * (top + self.thickness + 2.0 * voxel_m)

    def inner_side(self) -> float:
        """Side (m) of the square inside the fibers' margins: ``spacings`` spacings."""
        return self.spacings * self.spacing

    def fiber_side(self) -> float:
        """Side (m) of the patch of real fibers."""
        return self.inner_side() + 2.0 * self._margin(0.0)

    def fibers(self) -> list[FiberBundle]:
        """The real fibers of the patch (flat, from (0, 0) to ``fiber_side()``), built
        once (the transmittance trace and the look fit's curves share them)."""
        if self._fibers is None:
            self._fibers = self.fibers_over(self.fiber_side())
        return self._fibers

    def fiber_transmittance(
        self, directions=MATCH_DIRECTIONS, rays=MATCH_RAYS, seed=0
    ) -> tuple[float, float]:
        """The real fibers' transmittance over ``directions`` and its stderr."""
        if self._segments is None:
            self._segments = fiber_segments(self.fibers())
        origins, reach = self.rays(self.fiber_side(), 0.0, directions, rays, seed)
        return fibers_transmittance(self._segments, origins, directions, reach)

    def reference(self) -> tuple[float, float]:
        """The real fibers' transmittance over ``MATCH_DIRECTIONS`` and its stderr
        (traced once, cached)."""
        if self._reference is None:
            self._reference = self.remembered(
                {"reference": True}, self.fiber_transmittance, _floats, tuple
            )
        return self._reference

    def remembered(
        self,
        what: dict,
        measure: "Callable[[], Measured]",
        record: "Callable[[Measured], object]",
        restore: "Callable[[object], Measured]",
    ) -> Measured:
        """``measure()`` of the patch, read from the cache when an entry for
        ``what`` (and the patch's content) is there and whole, else measured and
        written (``record`` makes its JSON, ``restore`` reads it back; an entry that
        does not restore, or holds a non-finite number, is reported and replaced)."""
        key = storage.content_key(
            {
                "patch": [type(self).__name__, self.content(), self.spacings],
                "what": what,
                "match": [MATCH_CACHE_VERSION, LOD_VERSION, VOXELIZER_VERSION, MATCH_RAYS],
                "directions": MATCH_DIRECTIONS.round(12).tolist(),
            },
            24,
        )
        path = storage.cache_dir(self.cache_dir) / "level_matches" / f"{key}.json"
        return remembered_json(path, measure, record, restore, "level match")

    def width_match(self, stride: int) -> WidthMatch:
        """The radius factor of the curve level keeping every ``stride``-th fiber
        that passes the real fibers' light on the same rays (once per stride)."""
        if stride not in self._widths:
            self._widths[stride] = self.remembered(
                {"width": stride},
                lambda: self._measure_width(stride),
                _as_dict,
                _restorer(WidthMatch),
            )
        return self._widths[stride]

    def _measure_width(self, stride: int) -> WidthMatch:
        side = self.fiber_side()
        segments = fiber_segments(self.fibers_over(side, stride))
        origins, reach = self.rays(side, 0.0)
        return match_width(segments, self.reference(), stride, origins, MATCH_DIRECTIONS, reach)

    def curve_factor(self, level: int, widths: dict) -> float:
        """Radius factor of curve ``level`` (1 with every fiber); a thinned level's
        ``WidthMatch`` is recorded in ``widths`` under its stride."""
        m = curve_stride(level)
        if m == 1:
            return 1.0
        widths[m] = self.width_match(m)
        return widths[m].factor

    def grid_side(self, voxel_m: float) -> float:
        """Side (m) of the square a grid of ``voxel_m`` voxels is laid over: the rays'
        margins and two voxels more on each side."""
        return self.inner_side() + 2.0 * self._margin(voxel_m) + 4.0 * voxel_m

    def level_grid(
        self, level: int, voxel_m: float, by_set: bool = False
    ) -> tuple[VoxelGrid, float]:
        """Level ``level``'s proxies over the patch, voxelized (unmatched), and the
        patch's side (m), sub-voxels as on a garment; ``by_set``: the warp's proxies of
        look 0 and the weft's of look 1 (``looks_by_set``), the grid holding their shares."""
        side = self.grid_side(voxel_m)
        bundles = self.proxies_over(level, voxel_m, side)
        bundles = looks_by_set(bundles) if by_set else bundles
        segments = fiber_segments(bundles)
        k = proxy_subvoxels(bundles, voxel_m)
        return voxelize(segments, voxel_size_m=voxel_m, subvoxels=k), side

    def fiber_grid(self, voxel_m: float, subvoxels: int) -> tuple[VoxelGrid, float]:
        """A grid of the real fibers themselves over the patch (voxel ``voxel_m``,
        ``subvoxels`` per axis: a swatch volume's recipe), unmatched, and the side (m)."""
        side = self.grid_side(voxel_m)
        segments = fiber_segments(self.fibers_over(side))
        return voxelize(segments, voxel_size_m=voxel_m, subvoxels=subvoxels), side

    def fiber_grid_match(self, voxel_m: float, subvoxels: int) -> LevelMatch:
        """The 1 / alpha offset that gives ``fiber_grid`` the fibers' transmittance over
        ``MATCH_DIRECTIONS`` (cached)."""
        return self.remembered(
            {"fiber_grid": [voxel_m, subvoxels]},
            lambda: self._match_grid(*self.fiber_grid(voxel_m, subvoxels), voxel_m),
            _as_dict,
            _restorer(LevelMatch),
        )

    def _match_grid(self, grid: VoxelGrid, side: float, voxel_m: float) -> LevelMatch:
        """The offset matching ``grid`` (over a patch of ``side``) to the fibers."""
        return match_level(grid, self.reference(), self.rays(side, voxel_m)[0], MATCH_DIRECTIONS)

    def match(self, level: int, voxel_m: float, grid=None) -> LevelMatch:
        """Level ``level``'s (voxel ``voxel_m``) offset matching the fibers over
        ``MATCH_DIRECTIONS`` (cached; ``grid``: its ``level_grid`` when already made)."""

        def measure() -> LevelMatch:
            return self._match_grid(*(grid or self.level_grid(level, voxel_m)), voxel_m)

        return self.remembered(
            {"level": [level, voxel_m]}, measure, _as_dict, _restorer(LevelMatch)
        )

    def capsules_over(self, side_m: float, voxel_m: float, by_set: bool) -> list[FiberBundle]:
        """Every yarn's centreline capsules over a square of ``side_m`` for look grids of
        ``voxel_m`` voxels (``sampling.look_capsules``; ``by_set``: the warp's of look
        0, the weft's of look 1, else all of look 0)."""
        raise NotImplementedError

    def refined(self, grid: VoxelGrid, voxel_m: float, by_set: bool = False) -> VoxelGrid:
        """A level's (matched) ``grid`` over the patch refined to ``voxel_m`` where the
        patch's yarns lie (``refine.refined_by``), as a designed garment's level is."""
        capsules = self.capsules_over(self.grid_side(grid.voxel_size_m), voxel_m, by_set)
        return refined_by(grid, fiber_segments(capsules, np.float32), voxel_m)

    def matched_level(
        self, level: int, voxel_m: float, by_set: bool = False
    ) -> tuple[VoxelGrid, LevelMatch]:
        """Level ``level``'s grid over the patch with its variance matched, and the
        match (the same with ``by_set``: looks do not change the extinction)."""
        grid = self.level_grid(level, voxel_m, by_set)
        match = self.match(level, voxel_m, grid)
        return matched_grid(grid[0], match.offset), match


class MatchPatch(FlatPatch):
    """A woven fabric's ``FlatPatch``: its yarns laid over a flat square
    (``surface_layout``), a level's proxies with the garment's yarn stride and
    sampling."""

    def __init__(self, fabric, spec, yarn, cache_dir=None) -> None:
        self.fabric, self.spec, self.yarn = fabric, get_fiber(spec), yarn
        geometry = fabric.geometry(self.spec)
        self.sections = (geometry.warp_section, geometry.weft_section)
        spacing = max(fabric.warp_spacing_m, fabric.weft_spacing_m)
        super().__init__(spacing, geometry.thickness_m, cache_dir)

    def content(self) -> dict:
        return cloth_content(self.fabric, self.spec, self.yarn)

    @cached_property
    def length_ratios(self) -> tuple[float, float]:
        """Each set's ``fabric.set_length_ratio`` (found once, when volume runs are first
        thinned: a build whose level volumes are all read back never needs it)."""
        return tuple(set_length_ratio(self.fabric, self.spec, k) for k in (0, 1))

    def finest_voxel_m(self) -> float:
        height = min(section.height_m for section in self.sections)
        return finest_voxel_m(height, self.spec.radius_m)

    def _layout(self, side_m: float):
        corners = np.array([[0, 0, 0], [side_m, 0, 0], [side_m, side_m, 0], [0, side_m, 0]])
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]], float).reshape(2, 3, 2)
        square = UVSurface(corners.astype(float), np.array([[0, 1, 2], [0, 2, 3]]), uv)
        return surface_layout(square, self.fabric, self.spec)

    def fibers_over(self, side_m: float, every: int = 1) -> list[FiberBundle]:
        layout = self._layout(side_m)
        sets = thinned_set_bundles(
            self.fabric, self.spec, self.yarn, layout.warp_paths, layout.weft_paths, every
        )
        return sum(sets, [])

    def capsules_over(self, side_m: float, voxel_m: float, by_set: bool) -> list[FiberBundle]:
        layout = self._layout(side_m)
        capsules = []
        for k, paths in enumerate((layout.warp_paths, layout.weft_paths)):
            # the set's own yarn (no design), of look k by set, else 0
            ((_, width),) = yarn_look_widths(
                self.fabric, self.spec, self.yarn, (None, None), k, [0]
            )[0]
            runs = [(0, look_run(p, voxel_m)) for p in paths]
            capsules += look_capsules(runs, [[(k if by_set else 0, width)]])
        return capsules

    def proxies_over(self, level: int, voxel_m: float, side_m: float) -> list[FiberBundle]:
        layout = self._layout(side_m)
        yarn_proxies = yarn_proxies_at(
            self.fabric, self.spec, self.yarn, self.sections, voxel_m, False
        )
        kept = [
            [
                volume_run(p, voxel_m, ratio, run_points_per_voxel(yarn_proxies))
                for i, p in enumerate(paths)
                if keeps_yarn(i, voxel_m, spacing)
            ]
            for paths, spacing, ratio in (
                (layout.warp_paths, self.fabric.warp_spacing_m, self.length_ratios[0]),
                (layout.weft_paths, self.fabric.weft_spacing_m, self.length_ratios[1]),
            )
        ]
        runs = [[run for run, _, _ in pairs] for pairs in kept]
        factors = tuple(length_factor([(a, b) for _, a, b in pairs]) for pairs in kept)
        if yarn_proxies:
            radii = yarn_proxy_radii(self.fabric, self.spec, self.yarn, voxel_m, factors)
            return yarn_proxy_bundles(runs, radii, self.yarn.plies)
        return level_bundles(
            self.fabric,
            self.spec,
            self.yarn,
            self.sections,
            level,
            voxel_m,
            *runs,
            None,
            length_factors=factors,
        )


def looks_by_set(bundles: list[FiberBundle]) -> list[FiberBundle]:
    """A flat patch's bundles (one per yarn run), every fiber of look 0 in those that
    run along x - the warp, as ``surface_layout`` lays it on the patch's square - and
    of look 1 in those along y, the weft."""
    runs = [np.abs(b.points[:, -1] - b.points[:, 0]).sum(axis=0) for b in bundles]
    return [b.with_look(int(run[1] > run[0])) for b, run in zip(bundles, runs, strict=True)]


def cloth_content(cloth, spec, yarn) -> dict:
    """A cloth's (a ``Fabric``'s or ``Knit``'s fields), its fiber's and its yarn's content."""
    return {"cloth": cloth_record(cloth), "fiber": spec.__dict__, "yarn": yarn.as_dict()}


def _as_dict(match) -> dict:
    return match.as_dict()


def _restorer(kind: type) -> "Callable[[dict], object]":
    """What reads a match of float fields (``LevelMatch``, ``WidthMatch``) back from
    its entry (an unknown or missing field: TypeError)."""
    return lambda entry: kind(**{k: float(v) for k, v in entry.items()})


def _floats(values) -> list[float]:
    return [float(x) for x in values]
