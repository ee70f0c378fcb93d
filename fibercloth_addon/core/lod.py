"""Level of detail for cloth on a mesh (no bpy): fibers only where the camera resolves
them, a structured volume of coarser voxels further away, nothing the camera cannot
see (or a coarse shadow-casting volume there).

The UV chart is cut into square tiles (``LevelPolicy.tile_m`` of flat fabric). Each
tile's bounding sphere on the surface is tested against the camera's frustum and its
pixel footprint is taken at its nearest point (metres per pixel at that depth):

* level ``FIBERS`` where a fiber's diameter covers at least ``fiber_px`` pixels (the
  rule ``blender.scene.choose_representation`` applies to a whole swatch);
* else, while a yarn spacing still spans ``yarn_px`` pixels (the weave's texture
  resolves), thinned fiber curves: every m-th fiber (m = 2^k, the least that makes a
  widened fiber ``fiber_px`` wide, at most ``max_stride``: three fibers per ply),
  sampled m times more coarsely (``thinned_yarn``), widened to keep the fibers'
  light (``level_match.match_width``; level ``curve_level(m)``) - the glints and the
  yarns' texture stay curves until a pixel averages them;
* else volume level j >= 0: the largest j whose voxel h_j = h_0 2^j spans at most
  ``voxel_px`` pixels, h_0 the finest voxel (a quarter of the yarn height, at least
  three fiber diameters, as ``swatch.volume_voxel_size``);
* outside the frustum: a volume of voxels about a tile in size, or the coarsest
  level in use if that is coarser - it still casts the cloth's shadow, whose optical
  depth through the sheet a coarse voxel keeps (extinction x voxel per unit area) -
  or nothing (``offscreen="drop"``: level ``OFFSCREEN``); ``OFF_MESH`` where no
  surface lies.

Volumes voxelize proxy fibers: every m-th real fiber and hair of each yarn, widened
to the projected width of all, m = fibers per ply / (the ply's cross-section over
(h_j / 2)^2), at least 1 (``proxy_count``). The proxies are an unbiased subset of
the real fibers, so their projected width per volume - the mean extinction - is the
real fibers' (segments carry extinction 2 r L |w x t| / V, linear in r); the sub-voxel
scale follows the proxies' diameter (hairs aside) as a swatch volume's follows the
fibers' (``subvoxels_for``). Cost per pixel then falls with distance instead of growing with
the area a pixel covers.
Voxels wider than two yarn spacings keep every q-th yarn of a set, widened q times,
q = voxel / (2 spacing) (``yarn_stride``), and yarns are sampled about twice per voxel
(``volume_sampling``), so a far level's cost follows its voxels, not its yarns.
A yarn is split into runs of one level each, meeting at a shared centreline point, so
every piece of yarn is in exactly one representation.
The proxies keep the mean extinction but not the real fibers' variance (fewer, wider
fibers; at one sub-voxel none): each level's variance is matched so that it passes
the light the real fibers pass through the cloth (``level_match``, measured on a
flat patch of the fabric, ``MatchPatch``, and recorded in the summary).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import InputError
from .fibers import get_fiber
from .level_match import (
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
from .surface import UVSurface, bundles_on_surface, runs_on_surface, surface_layout
from .swatch import fabric_set_bundles, fabric_yarn
from .validation import check_int, check_real
from .voxelize import Segments, VoxelGrid, fiber_segments, subvoxels_for, voxelize
from .yarn import FiberBundle

FIBERS, OFFSCREEN, OFF_MESH = -1, -100, -101  # thinned curves: FIBERS - k (curve_level)
LOD_VERSION = 4  # part of the level VDBs' content keys: bump when what a level holds changes
OFFSCREEN_CHOICES = ("volume", "drop")
CALIBRATION_PITCHES = 20  # twist pitches of yarn measuring a coarse sampling's length loss
NEAREST_M = 1e-4  # tiles closer than this to the camera plane count as this close
MATCH_PATCH_SPACINGS = 16  # side of the flat patch a level is matched on, in yarn spacings
MIN_PROXIES_PER_PLY = 3  # a thinned curve level keeps at least this many fibers per ply
MIN_THINNED_SAMPLES = 8  # samples per twist pitch a thinned curve level keeps at least


def curve_level(stride: int) -> int:
    """Level code of fiber curves keeping every ``stride``-th fiber (a power of 2;
    ``FIBERS`` for 1)."""
    return FIBERS - int(round(math.log2(stride)))


def is_curves(level: int) -> bool:
    """Whether ``level`` is built as fiber curves (every fiber or a thinned level)."""
    return OFFSCREEN < level <= FIBERS


def curve_stride(level: int) -> int:
    """Every how many fibers a curve ``level`` keeps."""
    return 2 ** (FIBERS - level)


def thinned_yarn(yarn, stride: int):
    """``yarn`` as a curve level keeping every ``stride``-th fiber samples it:
    ``stride`` times fewer samples per twist pitch (at least ``MIN_THINNED_SAMPLES``)
    - its pixels are about ``stride`` times wider, so its segments span as many
    pixels as every fiber's do (the width match sees the same sampling)."""
    fewer = max(MIN_THINNED_SAMPLES, yarn.samples_per_pitch // stride)
    return replace(yarn, samples_per_pitch=min(yarn.samples_per_pitch, fewer))


def thinned_set_bundles(fabric, spec, yarn, warp_runs, weft_runs, every: int, progress=None):
    """Warp and weft bundles of a curve level keeping every ``every``-th fiber along
    flat runs (``swatch.fabric_set_bundles`` of the ``thinned_yarn``)."""
    thinned = thinned_yarn(yarn, every)
    return fabric_set_bundles(fabric, spec, thinned, warp_runs, weft_runs, progress, (every,) * 2)


def max_stride(fibers_per_ply: int) -> int:
    """The largest power of 2 that keeps ``MIN_PROXIES_PER_PLY`` fibers per ply."""
    return 2 ** max(0, math.floor(math.log2(max(1.0, fibers_per_ply / MIN_PROXIES_PER_PLY))))


@dataclass(frozen=True)
class CameraView:
    """A camera: ``position`` (3,) m, ``rotation`` (3, 3) world-from-camera (columns:
    right, up, backwards; it looks along -z), ``frame`` (x_min, x_max, y_min, y_max)
    of the image on the plane at unit depth (perspective) or in metres
    (orthographic), and the image size in pixels."""

    position: np.ndarray
    rotation: np.ndarray
    frame: tuple[float, float, float, float]
    width_px: int
    height_px: int
    orthographic: bool = False

    def __post_init__(self) -> None:
        x0, x1, y0, y1 = (float(v) for v in self.frame)
        if not (x1 > x0 and y1 > y0) or not all(map(math.isfinite, (x0, x1, y0, y1))):
            raise InputError(f"camera frame must have x_min < x_max, y_min < y_max: {self.frame}")
        check_int("width_px", self.width_px, 1, 65536)
        check_int("height_px", self.height_px, 1, 65536)

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) in camera space (x right, y up, depth = -z)."""
        return (np.asarray(points, np.float64) - self.position) @ np.asarray(self.rotation)

    def metres_per_pixel(self, depth: np.ndarray) -> np.ndarray:
        """Width of one pixel (m) at ``depth`` (m) in front of the camera."""
        x0, x1 = self.frame[:2]
        scale = (x1 - x0) / self.width_px
        return np.full_like(depth, scale) if self.orthographic else scale * depth

    def sees(self, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Whether each sphere (centres (N, 3), radii (N,) m) reaches into the frustum
        (its side planes and the camera's front)."""
        p = self.to_camera(centres)
        depth = -p[:, 2]
        inside = depth >= -radii
        x0, x1, y0, y1 = self.frame
        for coord, low, high in ((p[:, 0], x0, x1), (p[:, 1], y0, y1)):
            if self.orthographic:
                inside &= (coord >= low - radii) & (coord <= high + radii)
            else:  # signed distance to the plane coord = bound * depth
                inside &= (low * depth - coord) / math.hypot(1.0, low) <= radii
                inside &= (coord - high * depth) / math.hypot(1.0, high) <= radii
        return inside


@dataclass(frozen=True)
class LevelPolicy:
    """How detail is chosen: tile size (m of flat fabric), the pixels a fiber's
    diameter (or a thinned level's widened one) must cover to be built as curves, the
    pixels a yarn spacing must span for thinned curves, the most pixels a voxel may span, the
    coarsest volume level, and what happens outside the frustum ('volume': the
    coarsest level in use; 'drop'), and whether the volume's albedo and phase are
    fitted to the fibers' rendered look (``fit_look``, ``core.volume_look``; else the
    table's)."""

    tile_m: float = 5e-3
    fiber_px: float = 0.5
    yarn_px: float = 2.0
    voxel_px: float = 2.0
    max_level: int = 6
    offscreen: str = "volume"
    fit_look: bool = True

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


@dataclass
class TilePlan:
    """Levels of a grid of flat tiles: ``level`` (nx, ny) int (``FIBERS``, a thinned
    curve level, a volume level >= 0, ``OFFSCREEN`` or ``OFF_MESH``), ``footprint_m``
    (nx, ny) metres per pixel at each tile's nearest point (inf where unseen),
    ``tile_m`` and the finest voxel ``voxel_m``."""

    level: np.ndarray
    footprint_m: np.ndarray
    tile_m: float
    voxel_m: float
    policy: LevelPolicy = field(repr=False)

    def levels_at(self, flat: np.ndarray) -> np.ndarray:
        """Level of the tile holding each flat point (N, 2+) (x along U, y along V, m)."""
        i = np.clip((flat[:, 0] // self.tile_m).astype(np.int64), 0, self.level.shape[0] - 1)
        j = np.clip((flat[:, 1] // self.tile_m).astype(np.int64), 0, self.level.shape[1] - 1)
        return self.level[i, j]

    def counts(self) -> dict[str, int]:
        """Tiles per level name ('fibers', 'fibers 1/2', ..., 'volume 0', ...,
        'offscreen', 'off mesh')."""
        names = {FIBERS: "fibers", OFFSCREEN: "offscreen", OFF_MESH: "off mesh"}
        values, counts = np.unique(self.level, return_counts=True)
        return {
            names.get(int(v), level_name(int(v))): int(c)
            for v, c in zip(values, counts, strict=True)
        }

    def voxel_size(self, level: int) -> float:
        """Voxel size (m) of volume ``level``."""
        return self.voxel_m * 2.0**level


def level_name(level: int) -> str:
    """'fibers 1/m' for a thinned curve level, 'volume j' for a volume level."""
    return f"fibers 1/{curve_stride(level)}" if is_curves(level) else f"volume {level}"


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
) -> TilePlan:
    """Levels of the tiles covering a flat ``size_m`` (x, y) fabric laid from UV
    ``origin`` on ``surface`` (``thickness_m`` thick), seen by ``camera``; thinned
    curve levels up to ``most_stride`` where the yarn ``spacing_m`` resolves."""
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
    depth = -camera.to_camera(flat_centre)[:, 2] - flat_radius
    footprint = camera.metres_per_pixel(np.maximum(depth, NEAREST_M)).reshape(nx, ny)
    footprint = np.where(seen, footprint, np.inf)
    fiber_px = 2.0 * fiber_radius_m / footprint
    ratio = np.where(np.isfinite(footprint), footprint * policy.voxel_px, voxel_m) / voxel_m
    volume_level = np.clip(np.floor(np.log2(np.maximum(ratio, 1.0))), 0, policy.max_level)
    with np.errstate(divide="ignore"):
        thin = np.ceil(np.log2(np.maximum(policy.fiber_px / fiber_px, 1.0)))
    curves = (thin <= math.log2(most_stride)) & (spacing_m >= policy.yarn_px * footprint)
    level = np.where(curves, FIBERS - thin, volume_level).astype(np.int64)
    level[~seen] = OFFSCREEN
    if policy.offscreen == "volume":  # voxels as big as a tile: the cloth's shadow
        shadow = math.floor(math.log2(max(t / voxel_m, 1.0)))
        used = level[level >= 0]
        level[~seen] = min(policy.max_level, max(shadow, int(used.max(initial=0))))
    level[count == 0] = OFF_MESH
    return TilePlan(level, footprint, t, voxel_m, policy)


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


def proxy_count(fibers_per_ply: int, ply_area_m2: float, voxel_m: float) -> int:
    """Proxy fibers per ply in voxels of ``voxel_m``: one per half voxel squared of the
    ply's cross-section (``ply_area_m2``), at most the real count."""
    return int(min(fibers_per_ply, max(1, math.ceil(ply_area_m2 / (0.5 * voxel_m) ** 2))))


def plan_for(
    surface: UVSurface, fabric, fiber, yarn, camera: CameraView, policy: LevelPolicy, layout=None
) -> TilePlan:
    """The tile plan of ``fabric`` over the surface's chart (``surface_layout``) seen by
    ``camera``: its thickness, finest voxel, yarn spacing and thinning limit from the
    fabric's geometry and yarns."""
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
        max_stride(per_ply),
    )


@dataclass(frozen=True)
class LevelVolume:
    """One volume level: its proxy ``segments`` (world m), voxel size ``voxel_m``,
    ``subvoxels`` per axis and the ``match`` of its transmittance to the fibers'."""

    segments: Segments
    voxel_m: float
    subvoxels: int
    match: LevelMatch

    def grid(self) -> VoxelGrid:
        """The level voxelized, its variance offset by the match (``level_match``)."""
        grid = voxelize(self.segments, voxel_size_m=self.voxel_m, subvoxels=self.subvoxels)
        return matched_grid(grid, self.match.offset)


@dataclass
class GarmentParts:
    """What a camera needs of cloth on a surface: warp and weft fiber bundles (mapped,
    world m; every fiber and the thinned curve levels') and per volume level a
    ``LevelVolume``; ``plan`` and a ``summary`` (yarn counts, tiles per level, points,
    each level's transmittance match)."""

    warp: list[FiberBundle]
    weft: list[FiberBundle]
    volumes: dict[int, "LevelVolume"]
    plan: TilePlan
    summary: dict


def garment_on_surface(
    surface: UVSurface,
    fabric,
    fiber,
    yarn,
    camera: CameraView,
    policy: LevelPolicy = LevelPolicy(),
    progress=None,
    skip_levels: "set[int] | None" = None,
    plan: "TilePlan | None" = None,
) -> GarmentParts:
    """``surface.fabric_on_surface`` at the detail ``camera`` needs: the fabric's
    yarn runs split by tile level (``plan``, by default ``plan_for``); curve runs
    built as fibers (thinned ones every m-th, width matched), volume runs as the
    level's (proxy) fibers and returned as segments. ``skip_levels`` names volume
    levels whose segments are not needed (their VDB is already cached)."""
    spec = get_fiber(fiber)
    geometry = fabric.geometry(spec)
    layout = surface_layout(surface, fabric, spec)
    sections = (geometry.warp_section, geometry.weft_section)
    plan = plan or plan_for(surface, fabric, spec, yarn, camera, policy, layout)
    spacings = (fabric.warp_spacing_m, fabric.weft_spacing_m)
    runs: dict[int, tuple[list, list]] = {}
    for k, paths in enumerate((layout.warp_paths, layout.weft_paths)):
        for yarn_index, run in runs_on_surface(surface, paths, layout.origin, True):
            for level, piece in split_by_level(run, plan.levels_at(run)):
                if level in (OFFSCREEN, OFF_MESH) or level in (skip_levels or ()):
                    continue
                if is_curves(level) or keeps_yarn(yarn_index, plan.voxel_size(level), spacings[k]):
                    runs.setdefault(level, ([], []))[k].append(piece)
    total = max(1, len(runs))

    def stage(index: int):
        return (lambda f: progress((index + f) / total)) if progress else None

    warp, weft, volumes, widths = [], [], {}, {}
    patch = MatchPatch(fabric, spec, yarn)
    for index, level in enumerate(sorted(runs)):
        warp_runs, weft_runs = runs[level]
        if is_curves(level):
            m = curve_stride(level)
            sets = thinned_set_bundles(fabric, spec, yarn, warp_runs, weft_runs, m, stage(index))
            factor = patch.curve_factor(level, widths)
            warp_part, weft_part = (
                bundles_on_surface(surface, scaled_radii(b, factor), layout.origin) for b in sets
            )
            warp, weft = warp + warp_part, weft + weft_part
            continue
        h = plan.voxel_size(level)
        bundles = _level_bundles(
            fabric, spec, yarn, sections, level, h, warp_runs, weft_runs, stage(index)
        )
        mapped = bundles_on_surface(surface, bundles, layout.origin)
        if mapped:
            volumes[level] = level_volume(mapped, level, h, patch)
    summary = {**layout.summary(surface), **parts_summary(plan, warp + weft, volumes, widths)}
    return GarmentParts(warp, weft, volumes, plan, summary)


def scaled_radii(bundles: list[FiberBundle], factor: float) -> list[FiberBundle]:
    """The bundles with every radius times ``factor``."""
    if factor == 1.0:
        return bundles
    return [replace(b, radius_m=(b.radius_m * factor).astype(np.float32)) for b in bundles]


def level_volume(proxies: list[FiberBundle], level: int, voxel_m: float, patch) -> LevelVolume:
    """Volume ``level`` of mapped ``proxies``: their segments, sub-voxels and the
    level's transmittance match on ``patch`` (a ``FlatPatch``)."""
    match = patch.match(level, voxel_m)
    return LevelVolume(fiber_segments(proxies), voxel_m, proxy_subvoxels(proxies, voxel_m), match)


def parts_summary(plan: TilePlan, fibers: list[FiberBundle], volumes: dict, widths: dict) -> dict:
    """What a garment's plan built: tiles per level, tile and finest voxel sizes, fiber
    points, segments and the transmittance match per volume level, the width match
    per thinned curve level (``widths``: stride -> ``WidthMatch``)."""
    return {
        "curve_match": {f"1/{m}": w.as_dict() for m, w in sorted(widths.items())},
        "tiles": plan.counts(),
        "tile_m": plan.tile_m,
        "finest_voxel_m": plan.voxel_m,
        "fiber_points": sum(b.point_count for b in fibers),
        "volume_segments": {str(j): v.segments.count for j, v in volumes.items()},
        "level_match": {str(j): v.match.as_dict() for j, v in volumes.items()},
    }


def _level_bundles(fabric, spec, yarn, sections, level, h, warp_runs, weft_runs, progress):
    """Flat fibers of volume ``level`` (voxel ``h``): every m-th real fiber (and hair)
    of each yarn, m from ``proxy_count``, widened to the same projected width, its
    twist sampled about twice per voxel (``volume_sampling``)."""
    every = []
    for tex, section in zip((fabric.warp_tex, fabric.weft_tex), sections, strict=True):
        real = fabric_yarn(fabric, spec, yarn, tex).fibers_per_ply
        area = math.pi * section.width_m * section.height_m / 4.0 / yarn.plies
        every.append(real // proxy_count(real, area, h))
    coarse, widen = volume_sampling(fabric, spec, yarn, h, warp_runs or weft_runs, every)
    sets = fabric_set_bundles(
        fabric, spec, coarse, warp_runs, weft_runs, progress, (every[0], every[1])
    )
    spacings = (fabric.warp_spacing_m, fabric.weft_spacing_m)
    return [
        replace(b, radius_m=(b.radius_m * widen * yarn_stride(h, spacing)).astype(np.float32))
        for bundles, spacing in zip(sets, spacings, strict=True)
        for b in bundles
    ]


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

    def __init__(self, spacing_m: float, thickness_m: float) -> None:
        self.spacing, self.thickness = spacing_m, thickness_m
        self._fibers: "list[FiberBundle] | None" = None
        self._segments: "Segments | None" = None
        self._reference: "tuple[float, float] | None" = None
        self._widths: dict[int, WidthMatch] = {}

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
        """The real fibers' transmittance over ``MATCH_DIRECTIONS`` (traced once)."""
        if self._reference is None:
            self._reference = self.fiber_transmittance()
        return self._reference

    def width_match(self, stride: int) -> WidthMatch:
        """The radius factor of the curve level keeping every ``stride``-th fiber
        that passes the real fibers' light on the same rays (once per stride)."""
        if stride not in self._widths:
            side = self.fiber_side()
            segments = fiber_segments(self.fibers_over(side, stride))
            origins, reach = self.rays(side, 0.0)
            self._widths[stride] = match_width(
                segments, self.reference(), stride, origins, MATCH_DIRECTIONS, reach
            )
        return self._widths[stride]

    def curve_factor(self, level: int, widths: dict) -> float:
        """Radius factor of curve ``level`` (1 with every fiber); a thinned level's
        ``WidthMatch`` is recorded in ``widths`` under its stride."""
        m = curve_stride(level)
        if m == 1:
            return 1.0
        widths[m] = self.width_match(m)
        return widths[m].factor

    def level_grid(self, level: int, voxel_m: float) -> tuple[VoxelGrid, float]:
        """Level ``level``'s proxies over the patch, voxelized (unmatched), and the
        patch's side (m), sub-voxels as on a garment."""
        side = self.inner_side() + 2.0 * self._margin(voxel_m) + 4.0 * voxel_m
        bundles = self.proxies_over(level, voxel_m, side)
        segments = fiber_segments(bundles)
        k = proxy_subvoxels(bundles, voxel_m)
        return voxelize(segments, voxel_size_m=voxel_m, subvoxels=k), side

    def match(self, level: int, voxel_m: float) -> LevelMatch:
        """Level ``level``'s (voxel ``voxel_m``) offset matching the fibers over
        ``MATCH_DIRECTIONS`` (the fibers traced once per patch)."""
        return self.matched_level(level, voxel_m)[1]

    def matched_level(self, level: int, voxel_m: float) -> tuple[VoxelGrid, LevelMatch]:
        """Level ``level``'s grid over the patch with its variance matched, and the match."""
        grid, side = self.level_grid(level, voxel_m)
        rays = self.rays(side, voxel_m)[0]
        match = match_level(grid, self.reference(), rays, MATCH_DIRECTIONS)
        return matched_grid(grid, match.offset), match


class MatchPatch(FlatPatch):
    """A woven fabric's ``FlatPatch``: its yarns laid over a flat square
    (``surface_layout``), a level's proxies with the garment's yarn stride and
    sampling."""

    def __init__(self, fabric, spec, yarn) -> None:
        self.fabric, self.spec, self.yarn = fabric, get_fiber(spec), yarn
        geometry = fabric.geometry(self.spec)
        self.sections = (geometry.warp_section, geometry.weft_section)
        spacing = max(fabric.warp_spacing_m, fabric.weft_spacing_m)
        super().__init__(spacing, geometry.thickness_m)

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

    def proxies_over(self, level: int, voxel_m: float, side_m: float) -> list[FiberBundle]:
        layout = self._layout(side_m)
        runs = [
            [p for i, p in enumerate(paths) if keeps_yarn(i, voxel_m, spacing)]
            for paths, spacing in (
                (layout.warp_paths, self.fabric.warp_spacing_m),
                (layout.weft_paths, self.fabric.weft_spacing_m),
            )
        ]
        return _level_bundles(
            self.fabric, self.spec, self.yarn, self.sections, level, voxel_m, *runs, None
        )


def yarn_stride(voxel_m: float, spacing_m: float) -> int:
    """Every how many yarns of a set a volume of ``voxel_m`` voxels keeps (widened as
    many times): yarns at least two per voxel, so a voxel still averages several."""
    return max(1, math.floor(voxel_m / (2.0 * spacing_m)))


def keeps_yarn(index: int, voxel_m: float, spacing_m: float) -> bool:
    """Whether a volume of ``voxel_m`` voxels keeps the ``index``-th yarn of a set
    (every ``yarn_stride``-th)."""
    return index % yarn_stride(voxel_m, spacing_m) == 0


def volume_sampling(fabric, spec, yarn, h: float, runs: list, every) -> tuple:
    """``yarn`` sampled about twice per voxel ``h`` along its length (fewer samples per
    twist pitch, at least 4; beyond that, pitches stretched by the factor still
    needed - twist is invisible in such voxels), and the factor restoring the
    extinction the coarser polyline loses (a helix of k samples per turn is
    sin(pi/k) / (pi/k) shorter): the ratio of projected width, sum 2 r L, of the real
    and the coarse fibers over ``CALIBRATION_PITCHES`` coarse pitches of the first
    run."""
    pitch = min(yarn.ply_pitch_m, yarn.fiber_pitch_m)
    samples = int(min(yarn.samples_per_pitch, max(4, math.ceil(pitch / (0.5 * h)))))
    if samples == yarn.samples_per_pitch or not runs:
        return yarn, 1.0
    stretch_pitch = max(1.0, 0.5 * h * samples / pitch)
    coarse = replace(
        yarn,
        samples_per_pitch=samples,
        ply_pitch_m=yarn.ply_pitch_m * stretch_pitch,
        fiber_pitch_m=yarn.fiber_pitch_m * stretch_pitch,
    )
    run = runs[0]
    along = np.cumsum(np.r_[0.0, np.linalg.norm(np.diff(run, axis=0), axis=1)])
    span = CALIBRATION_PITCHES * pitch * stretch_pitch
    piece = run[: max(2, int(np.searchsorted(along, span)) + 1)]
    widths = []
    for spec_used in (yarn, coarse):
        bundles = fabric_set_bundles(fabric, spec, spec_used, [piece], [], None, (every[0], 1))[0]
        widths.append(sum(_projected_width(b) for b in bundles))
    return coarse, widths[0] / widths[1]


def _projected_width(bundle: FiberBundle) -> float:
    """sum 2 r L over the bundle's fibers (m^2)."""
    steps = np.linalg.norm(np.diff(bundle.points.astype(np.float64), axis=1), axis=2)
    return float(np.sum(2.0 * bundle.radius_m * steps.sum(axis=1)))
