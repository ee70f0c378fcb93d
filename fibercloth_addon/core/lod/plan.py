"""Tiling a UV chart by level of detail (no bpy): the policy (pixel thresholds, tile size),
and each tile's level from the camera's view of it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..base.errors import InputError
from ..base.validation import check_int, check_real
from ..fiber.fibers import get_fiber
from ..textile.surface import UVSurface, surface_layout
from ..textile.swatch import fabric_yarn
from .camera import CameraView
from .levels import (
    EVERY_FIBER,
    OFF_MESH,
    OFFSCREEN,
    OFFSCREEN_CHOICES,
    finest_levels,
    is_volume,
    level_name,
)
from .sampling import MIN_PROXIES_PER_PLY, max_stride

# The sun's angular diameter, 0.53 degrees (its penumbra per metre between a shadow's
# caster and where it falls): off-screen cloth a distance d from the view casts no
# shadow sharper than this times d, so its voxels may be that large.
SHADOW_BLUR = math.radians(0.53)


@dataclass(frozen=True)
class LevelPolicy:
    """How detail is chosen: tile size (m of flat fabric), the pixels a fiber's
    diameter (or a thinned level's widened one) must cover to be built as curves, the
    pixels a yarn spacing must span for thinned curves, the most pixels a voxel may span, the
    coarsest volume level, and what happens outside the frustum ('volume': a shadow of
    voxels at least a tile and the coarsest level in use, coarser with distance from
    the view, ``shadow_levels``; 'drop'), and whether the volume's albedo and phase are
    fitted to the fibers' rendered look (``fit_look``, ``core.volume.volume_look``; else the
    table's); the fewest fibers per ply a thinned curve level keeps; and the voxels a
    designed cloth's narrowest colour run holds where the run spans more than a pixel
    (``run_voxels``, ``design_voxel_m``): with ``refined_designs`` the level of one look
    refined to those voxels where its yarns lie (``TilePlan.design_level``), else that
    finer level built itself.

    Curves while a yarn spacing spans a pixel, the sparsest keeping one fiber per
    ply: at a grazing view the volume then begins only where a yarn is under a
    pixel, and its step is gone (the seam case, docs/measurements.md: with curves to 2
    px and 3 fibers per ply the two volume bands were CIEDE2000 2.35 and 1.88 from
    every fiber, now 0.22 and 0.05). A thinned level keeps about as many points per
    pixel as every fiber (``sampling.thinned_yarn``), so curves farther out cost the
    pixels they cover, not their cloth's area."""

    tile_m: float = 5e-3
    fiber_px: float = 0.5
    yarn_px: float = 1.0
    voxel_px: float = 2.0
    max_level: int = 8
    offscreen: str = "volume"
    fit_look: bool = True
    min_fibers_per_ply: int = MIN_PROXIES_PER_PLY
    run_voxels: int = 8
    refined_designs: bool = True

    def __post_init__(self) -> None:
        check_real("tile_m", self.tile_m, 1e-4, 1.0)
        check_real("fiber_px", self.fiber_px, 1e-3, 1e3)
        check_real("yarn_px", self.yarn_px, 0.1, 1e3)
        check_real("voxel_px", self.voxel_px, 0.1, 100.0)
        check_int("max_level", self.max_level, 0, 12)
        if self.offscreen not in OFFSCREEN_CHOICES:
            raise InputError(
                f"offscreen must be one of {OFFSCREEN_CHOICES}, got {self.offscreen!r}"
            )
        if not isinstance(self.fit_look, bool):
            raise InputError(f"fit_look must be True or False, got {self.fit_look!r}")
        check_int("min_fibers_per_ply", self.min_fibers_per_ply, 1, 64)
        check_int("run_voxels", self.run_voxels, 1, 64)
        if not isinstance(self.refined_designs, bool):
            raise InputError(f"refined_designs must be True or False, got {self.refined_designs!r}")


@dataclass
class TilePlan:
    """Levels of a grid of flat tiles: ``level`` (nx, ny) int (``EVERY_FIBER``, a thinned
    curve level, a volume level >= 0, ``OFFSCREEN`` or ``OFF_MESH``), ``footprint_m``
    (nx, ny) metres per pixel at each tile's nearest point (inf where unseen),
    ``tile_m`` and the finest voxel ``voxel_m``; ``design_levels`` (nx, ny): the level
    whose voxels a designed cloth's colour runs need on each tile (None: the tile's
    level), to which its volume level's grid is refined (``refine.refined_grid``)."""

    level: np.ndarray
    footprint_m: np.ndarray
    tile_m: float
    voxel_m: float
    policy: LevelPolicy = field(repr=False)
    design_levels: "np.ndarray | None" = None

    def design_level(self, level: int) -> int:
        """The level whose voxels volume ``level``'s grid has on a designed cloth: the
        finest any of its tiles needs, at most ``level``."""
        if self.design_levels is None:
            return level
        return int(min(level, self.design_levels[self.level == level].min(initial=level)))

    def levels_at(self, flat: np.ndarray) -> np.ndarray:
        """Level of the tile holding each flat point (N, 2+) (x along U, y along V, m)."""
        i = np.clip((flat[:, 0] // self.tile_m).astype(np.int64), 0, self.level.shape[0] - 1)
        j = np.clip((flat[:, 1] // self.tile_m).astype(np.int64), 0, self.level.shape[1] - 1)
        return self.level[i, j]

    def counts(self) -> dict[str, int]:
        """Tiles per level name ('fibers', 'fibers 1/2', ..., 'volume 0', ...,
        'offscreen', 'off mesh')."""
        values, counts = np.unique(self.level, return_counts=True)
        return {level_name(int(v)): int(c) for v, c in zip(values, counts, strict=True)}

    def voxel_size(self, level: int) -> float:
        """Voxel size (m) of volume ``level``."""
        return self.voxel_m * 2.0**level

    def look_levels(self) -> dict[int, int]:
        """Each volume level of the plan and the level its look is fitted at: the finest
        level in view (a coarser level's look is nearly the same: the blue cotton
        twill's fitted on levels 2 and 4, albedo within 0.003 and g 0.374 against
        0.370, where level 0's was g 0.311), the shadow's too - so a look costs one
        fit. With none in view (a shadow beside curves), none: no camera ray sees the
        shadow, whose light the table's look gives without a fit's renders."""
        volume = self.level >= 0
        seen = self.level[volume & np.isfinite(self.footprint_m)]
        if not seen.size:
            return {}
        return {j: int(seen.min()) for j in np.unique(self.level[volume]).tolist()}


@dataclass(frozen=True)
class ShotFrame:
    """One frame of a shot: its number, the camera there and the mesh where it moved
    (``UVSurface.moved``: the weave's UVs and scale kept)."""

    frame: int
    camera: CameraView
    surface: UVSurface


def shot_plan(plans: "list[TilePlan]") -> TilePlan:
    """One plan for the frames of a shot (``plans``: one per frame, the same chart and
    policy): each tile at the most detail any frame needs (``levels.finest_levels``),
    its nearest footprint - so no tile is coarser in any frame than that frame's own
    plan asks, and nothing switches level between frames (no pop)."""
    first = plans[0]
    if any(p.level.shape != first.level.shape or p.tile_m != first.tile_m for p in plans):
        raise InputError("a shot's plans must tile one chart alike (the mesh's UVs changed)")
    footprint = np.min(np.stack([p.footprint_m for p in plans]), axis=0)
    level = finest_levels([p.level for p in plans])
    designs = None
    if any(p.design_levels is not None for p in plans):
        designs = finest_levels(
            [p.level if p.design_levels is None else p.design_levels for p in plans]
        )
    return TilePlan(level, footprint, first.tile_m, first.voxel_m, first.policy, designs)


def finest_voxel_m(section_height_m: float, fiber_radius_m: float) -> float:
    """Volume level 0's voxel (m): a quarter of the yarn height and at least three
    fiber diameters (so a voxel has sub-voxels for the variance)."""
    return max(section_height_m / 4.0, 6.0 * fiber_radius_m)


def plan_tiles(
    surface: UVSurface,
    origin: np.ndarray,
    size_m: tuple[float, float],
    thickness_m: float,
    camera: CameraView,
    fiber_radius_m: float,
    voxel_m: float,
    policy: LevelPolicy,
    spacing_m: float = math.inf,
    most_stride: int = 1,
    run_m: float = math.inf,
) -> TilePlan:
    """Levels of the tiles covering a flat ``size_m`` (x, y) fabric laid from UV
    ``origin`` on ``surface`` (``thickness_m`` thick), seen by ``camera``; thinned
    curve levels up to ``most_stride`` where the yarn ``spacing_m`` resolves; volume
    voxels that resolve a design's narrowest colour run ``run_m`` (``design_voxel_m``)."""
    t = policy.tile_m
    nx, ny = (max(1, math.ceil(s / t)) for s in size_m)
    # Each tile's corners, edge midpoints and centre on the surface bound it.
    steps = np.arange(2 * max(nx, ny) + 1) * 0.5 * t
    gx, gy = np.meshgrid(steps[: 2 * nx + 1], steps[: 2 * ny + 1], indexing="ij")
    nodes, on_mesh = surface.map_flat(
        np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], 1), origin
    )
    nodes = nodes.reshape(2 * nx + 1, 2 * ny + 1, 3)
    on_mesh = on_mesh.reshape(2 * nx + 1, 2 * ny + 1)
    offsets = [(a, b) for a in range(3) for b in range(3)]
    stack = np.stack([nodes[a : a + 2 * nx : 2, b : b + 2 * ny : 2] for a, b in offsets], 2)
    valid = np.stack([on_mesh[a : a + 2 * nx : 2, b : b + 2 * ny : 2] for a, b in offsets], 2)
    count = valid.sum(axis=2)
    centre = (stack * valid[..., None]).sum(axis=2) / np.maximum(count, 1)[..., None]
    reach = np.where(valid, np.linalg.norm(stack - centre[:, :, None], axis=3), 0.0).max(axis=2)
    radius = reach + 0.5 * thickness_m
    flat_centre, flat_radius = centre.reshape(-1, 3), radius.ravel()
    seen = camera.sees(flat_centre, flat_radius).reshape(nx, ny)
    footprint = camera.footprint_m(flat_centre, flat_radius).reshape(nx, ny)
    footprint = np.where(seen, footprint, np.inf)
    fiber_px = 2.0 * fiber_radius_m / footprint
    design_level = _coarsest_levels(design_voxel_m(footprint, run_m, policy), voxel_m, policy)
    volume_level = design_level
    if policy.refined_designs:
        one_look = design_voxel_m(footprint, math.inf, policy)
        volume_level = _coarsest_levels(one_look, voxel_m, policy)
    with np.errstate(divide="ignore"):
        thin = np.ceil(np.log2(np.maximum(policy.fiber_px / fiber_px, 1.0)))
    curves = (thin <= math.log2(most_stride)) & (spacing_m >= policy.yarn_px * footprint)
    level = np.where(curves, EVERY_FIBER - thin, volume_level).astype(np.int64)
    level[~seen] = OFFSCREEN
    if policy.offscreen == "volume":
        level[~seen] = shadow_levels(
            flat_centre.reshape(nx, ny, 3), radius, seen, level, t, voxel_m, policy
        )[~seen]
    level[count == 0] = OFF_MESH
    designs = np.where((level >= 0) & seen, np.minimum(design_level, level), level)
    return TilePlan(level, footprint, t, voxel_m, policy, designs)


def design_voxel_m(footprint_m: np.ndarray, run_m: float, policy: LevelPolicy) -> np.ndarray:
    """The largest voxel (m) a tile's volume may have: ``policy.voxel_px`` pixels of
    ``footprint_m`` metres (0 where unseen: level 0), and where a designed cloth's
    narrowest colour run ``run_m`` (m: a stripe or a check, ``design_run_m``) spans
    more than a pixel, at most a ``policy.run_voxels``-th of the run but not under a
    pixel - so a check the camera resolves keeps its colour to its edges, and a
    garment shows its checks until they are under a pixel.

    Measured (``bench_design.py``, the gingham straight down, 64 spp; per-check median
    CIEDE2000 from every fiber, noise floor in brackets): at 1.1 times its switch
    distance (a check 7 px) voxels of 2 px 2.14, their white checks' red and green at
    0.95 of the fibers' (tinted by the blue beside them), of 1 px 1.52 (0.92); at 2.5
    times (3 px) 3.64 and 2.63 (2.17). Capped only where the run spans more than a
    voxel's 2 px, the scarf's whole view showed a step in its checks' contrast where
    the cap ended; at a pixel the checks fade out in the fibers too."""
    seen = np.isfinite(footprint_m)
    allowed = np.where(seen, footprint_m * policy.voxel_px, 0.0)
    resolved = seen & (run_m > footprint_m)
    capped = np.minimum(allowed, np.maximum(run_m / policy.run_voxels, footprint_m))
    return np.where(resolved, capped, allowed)


def _coarsest_levels(allowed_m: np.ndarray, voxel_m: float, policy: LevelPolicy) -> np.ndarray:
    """The coarsest volume level j whose voxel ``voxel_m`` 2^j is at most ``allowed_m``,
    0 to ``policy.max_level``."""
    ratio = np.maximum(np.nan_to_num(allowed_m / voxel_m, posinf=2.0**policy.max_level), 1.0)
    return np.clip(np.floor(np.log2(ratio)), 0, policy.max_level).astype(np.int64)


def shadow_levels(
    centres: np.ndarray,
    radii: np.ndarray,
    seen: np.ndarray,
    level: np.ndarray,
    tile_m: float,
    voxel_m: float,
    policy: LevelPolicy,
) -> np.ndarray:
    """The level of each tile as the off-screen shadow: voxels at least a tile in size
    and the coarsest level in view, and coarser with the tile's distance d from what
    the camera sees (the box of the seen tiles' spheres; ``centres`` (nx, ny, 3),
    ``radii`` (nx, ny) m) - at most ``SHADOW_BLUR`` d, the penumbra the sun (the
    sharpest common light) gives a shadow cast from d away, so no shadow the cloth
    casts into view is sharper than its voxels."""
    shadow = math.floor(math.log2(max(tile_m / voxel_m, 1.0)))
    nearest = min(policy.max_level, max(shadow, int(level[seen & is_volume(level)].max(initial=0))))
    if not seen.any():
        return np.full(level.shape, policy.max_level, dtype=np.int64)
    reach = radii[seen][:, None]
    low, high = (centres[seen] - reach).min(axis=0), (centres[seen] + reach).max(axis=0)
    outside = np.maximum(np.maximum(low - centres, centres - high), 0.0)
    distance = np.maximum(np.linalg.norm(outside, axis=2) - radii, 0.0)
    return np.maximum(nearest, _coarsest_levels(SHADOW_BLUR * distance, voxel_m, policy))


def split_by_level(path: np.ndarray, levels: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """A polyline (N, 3) cut where the level of its points changes: (level, run)
    pairs whose runs share their end points, so together they are the whole path."""
    change = np.flatnonzero(levels[1:] != levels[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(path) - 1]])
    return [
        (int(levels[a]), path[a : b + 1])
        for a, b in zip(starts, ends, strict=True)
        if b > a or len(path) == 1
    ]


def plan_for(
    surface: UVSurface,
    fabric,
    fiber,
    yarn,
    camera: CameraView,
    policy: LevelPolicy,
    layout=None,
    designs: tuple = (None, None),
) -> TilePlan:
    """The tile plan of ``fabric`` over the surface's chart (``surface_layout``) seen by
    ``camera``: its thickness, finest voxel, yarn spacing and thinning limit from the
    fabric's geometry and yarns, the voxels resolving its warp and weft ``designs``'
    colour runs (``design_run_m``)."""
    spec = get_fiber(fiber)
    geometry = fabric.geometry(spec)
    layout = layout or surface_layout(surface, fabric, spec)
    height = min(geometry.warp_section.height_m, geometry.weft_section.height_m)
    per_ply = min(
        fabric_yarn(fabric, spec, yarn, tex).fibers_per_ply
        for tex in (fabric.warp_tex, fabric.weft_tex)
    )
    return plan_tiles(
        surface,
        layout.origin,
        (layout.width_m, layout.height_m),
        geometry.thickness_m,
        camera,
        spec.radius_m,
        finest_voxel_m(height, spec.radius_m),
        policy,
        min(fabric.warp_spacing_m, fabric.weft_spacing_m),
        max_stride(per_ply, policy.min_fibers_per_ply),
        design_run_m(designs, (fabric.warp_spacing_m, fabric.weft_spacing_m)),
    )


def design_run_m(designs: tuple, spacings_m: tuple) -> float:
    """The narrowest colour run (m) of the sets' designs (each a ``SetDesign`` or None,
    its yarns ``spacings_m`` apart): the fewest yarns in a row of one look of its
    sequence times the spacing; ``math.inf`` without one."""
    return min(
        (
            design.sequence.narrowest_run() * spacing
            for design, spacing in zip(designs, spacings_m, strict=True)
            if design is not None
        ),
        default=math.inf,
    )
