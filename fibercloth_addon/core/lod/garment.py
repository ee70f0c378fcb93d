"""A garment's parts on a mesh by level (no bpy): fiber curves per tile level, the
volume levels of proxy fibers, and the summary a build records."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..fiber.fibers import get_fiber
from ..textile.surface import (
    PATH_SAMPLES,
    UVSurface,
    bundles_on_surface,
    numbered_polylines_on_surface,
    numbered_runs_on_surface,
    polylines_on_surface,
    surface_layout,
)
from ..textile.swatch import NO_DESIGN
from ..textile.yarn import FiberBundle
from ..volume.level_match import LevelMatch, matched_grid
from ..volume.refine import refined_by
from ..volume.voxelize import Segments, VoxelGrid, fiber_segments, voxelize
from .camera import CameraView
from .levels import curve_stride, is_built, is_curves
from .patches import MatchPatch, proxy_subvoxels
from .plan import LevelPolicy, TilePlan, plan_for, split_by_level
from .sampling import (
    keeps_yarn,
    length_factor,
    level_bundles,
    look_capsules,
    look_run,
    path_samples,
    run_points_per_voxel,
    thinned_set_bundles,
    volume_run,
    yarn_look_widths,
    yarn_proxies_at,
    yarn_proxy_bundles,
    yarn_proxy_radii,
)


@dataclass(frozen=True)
class LevelVolume:
    """One volume level: its proxy ``segments`` (world m), voxel size ``voxel_m``,
    ``subvoxels`` per axis and the ``match`` of its transmittance to the fibers'; for a
    designed cloth whose colour runs need finer voxels than its fibers' (``TilePlan.
    design_level``), ``capsules``: every yarn's capsules by look (``sampling.look_capsules``)
    and the voxel ``refined_voxel_m`` its grid takes."""

    segments: Segments
    voxel_m: float
    subvoxels: int
    match: LevelMatch
    capsules: "Segments | None" = None
    refined_voxel_m: float = 0.0

    @property
    def grid_voxel_m(self) -> float:
        """The voxel (m) of the level's ``grid``."""
        return self.voxel_m if self.capsules is None else self.refined_voxel_m

    def grid(self) -> VoxelGrid:
        """The level voxelized, its variance offset by the match (``level_match``); with
        ``capsules``, refined to their finer voxels (``refine.refined_by``)."""
        grid = voxelize(self.segments, voxel_size_m=self.voxel_m, subvoxels=self.subvoxels)
        grid = matched_grid(grid, self.match.offset)
        if self.capsules is None:
            return grid
        return refined_by(grid, self.capsules, self.refined_voxel_m)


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
    cache_dir=None,
    designs=NO_DESIGN,
) -> GarmentParts:
    """``surface.fabric_on_surface`` at the detail ``camera`` needs: the fabric's
    yarn runs split by tile level (``plan``, by default ``plan_for``); curve runs
    built as fibers (thinned ones every m-th, width matched), volume runs as the
    level's (proxy) fibers and returned as segments; the matches are cached in
    ``cache_dir`` (``patches``). ``skip_levels`` names volume levels whose segments
    are not needed (their VDB is already cached). With ``designs`` every yarn, curve
    or proxy, is of the look its set's sequence lays at its index
    (``FiberBundle.look``; a volume level's grid holds each look's share)."""
    spec = get_fiber(fiber)
    geometry = fabric.geometry(spec)
    layout = surface_layout(surface, fabric, spec)
    sections = (geometry.warp_section, geometry.weft_section)
    plan = plan or plan_for(surface, fabric, spec, yarn, camera, policy, layout, designs)
    spacings = (fabric.warp_spacing_m, fabric.weft_spacing_m)
    # The centrelines are streamed: a yarn that no level of the tiles along its line
    # keeps is never made, and only the pieces a built level keeps are copied out (a
    # volume level's a few points per voxel), so memory and time follow what the camera
    # needs rather than the cloth's area.
    patch = MatchPatch(fabric, spec, yarn, cache_dir)
    designed = designs != NO_DESIGN
    yarn_levels = {
        j: yarn_proxies_at(fabric, spec, yarn, sections, plan.voxel_size(j), designed)
        for j in np.unique(plan.level).tolist()
        if is_built(j) and not is_curves(j)
    }
    # Volume levels refined for a design's colour runs (``TilePlan.design_level``):
    # every yarn's run there, whether or not the level keeps its proxies.
    refined = {
        j: plan.voxel_size(plan.design_level(j))
        for j in yarn_levels
        if designed and plan.design_level(j) < j
    }
    look_runs: dict[int, tuple[list, list]] = {}
    runs: dict[int, tuple[list, list]] = {}  # level -> each set's (yarn index, run) pairs
    lengths: dict[int, tuple[list, list]] = {}  # level -> each set's (run, kept) lengths
    for k in (0, 1):
        samples = yarn_samples(
            plan, k, spacings[k], spacings[1 - k], skip_levels or set(), set(refined)
        )
        paths = layout.set_paths(k, samples)
        for yarn_index, run in numbered_runs_on_surface(surface, paths, layout.origin):
            for level, piece in split_by_level(run, plan.levels_at(run)):
                if not is_built(level) or level in (skip_levels or ()):
                    continue
                h = plan.voxel_size(level)
                if level in refined:
                    kept = look_run(piece, refined[level])
                    look_runs.setdefault(level, ([], []))[k].append((yarn_index, kept))
                if is_curves(level):
                    runs.setdefault(level, ([], []))[k].append((yarn_index, piece.copy()))
                elif keeps_yarn(yarn_index, h, spacings[k]):
                    kept, length, kept_length = volume_run(
                        piece, h, patch.length_ratios[k], run_points_per_voxel(yarn_levels[level])
                    )
                    runs.setdefault(level, ([], []))[k].append((yarn_index, kept))
                    lengths.setdefault(level, ([], []))[k].append((length, kept_length))
    total = max(1, len(runs))

    def stage(index: int):
        return (lambda f: progress((index + f) / total)) if progress else None

    warp, weft, volumes, widths = [], [], {}, {}
    for index, level in enumerate(sorted(runs)):
        warp_runs, weft_runs = ([run for _, run in pairs] for pairs in runs[level])
        design = (designs, tuple([i for i, _ in pairs] for pairs in runs[level]))
        if is_curves(level):
            m = curve_stride(level)
            sets = thinned_set_bundles(
                fabric, spec, yarn, warp_runs, weft_runs, m, stage(index), design
            )
            factor = patch.curve_factor(level, widths)
            warp_part, weft_part = (
                bundles_on_surface(surface, scaled_radii(b, factor), layout.origin) for b in sets
            )
            warp, weft = warp + warp_part, weft + weft_part
            continue
        h = plan.voxel_size(level)
        factors = tuple(length_factor(pairs) for pairs in lengths[level])
        if yarn_levels[level]:
            mapped = yarn_proxy_bundles(
                [polylines_on_surface(surface, r, layout.origin) for r in (warp_runs, weft_runs)],
                yarn_proxy_radii(fabric, spec, yarn, h, factors),
                yarn.plies,
            )
        else:
            bundles = level_bundles(
                fabric,
                spec,
                yarn,
                sections,
                level,
                h,
                warp_runs,
                weft_runs,
                stage(index),
                design,
                factors,
            )
            mapped = bundles_on_surface(surface, bundles, layout.origin, bind=False)
        if mapped:
            volumes[level] = level_volume(mapped, level, h, patch)
        if mapped and level in look_runs:
            capsules = level_look_capsules(
                surface, layout.origin, look_runs[level], (fabric, spec, yarn, designs)
            )
            looks = fiber_segments(capsules, np.float32)
            volumes[level] = replace(volumes[level], capsules=looks, refined_voxel_m=refined[level])
    summary = {**layout.summary(surface), **parts_summary(plan, warp + weft, volumes, widths)}
    return GarmentParts(warp, weft, volumes, plan, summary)


def level_look_capsules(surface, origin, runs: tuple[list, list], cloth: tuple) -> list:
    """The look capsules (``sampling.look_capsules``) of a level's flat runs, each set's
    (yarn index, run) pairs, mapped onto the surface; ``cloth``: (fabric, fiber spec,
    yarn, designs)."""
    capsules = []
    for k, pairs in enumerate(runs):
        if not pairs:
            continue
        widths = yarn_look_widths(*cloth[:3], cloth[3], k, [i for i, _ in pairs])
        mapped = numbered_polylines_on_surface(surface, [run for _, run in pairs], origin)
        capsules += look_capsules(mapped, widths)
    return capsules


def yarn_samples(
    plan: TilePlan, which: int, spacing_m: float, crossing_m: float, skip: set, refined=()
) -> Callable[[int], int]:
    """The centreline samples per crossing (``crossing_m`` apart) the ``index``-th yarn
    of a set needs (``which`` 0: warps along x at y = index x spacing, 1: wefts along
    y): ``PATH_SAMPLES`` where a fiber-curve tile lies along its line (curves keep every
    yarn), else what the finest volume level along it that keeps the yarn (every
    ``yarn_stride``-th; every yarn for a level in ``refined``, refined by every yarn's
    capsules) needs (``path_samples``); 0 (not made) where no built level
    keeps it."""
    lines = plan.level if which == 1 else plan.level.T  # tiles along each yarn's line
    levels = [
        [int(j) for j in np.unique(line) if is_built(j) and int(j) not in skip] for line in lines
    ]

    def samples(index: int) -> int:
        line = min(int(index * spacing_m // plan.tile_m), len(levels) - 1)
        if any(is_curves(j) for j in levels[line]):
            return PATH_SAMPLES
        keeping = [
            j
            for j in levels[line]
            if j in refined or keeps_yarn(index, plan.voxel_size(j), spacing_m)
        ]
        if not keeping:
            return 0
        return path_samples(plan.voxel_size(min(keeping)), crossing_m, PATH_SAMPLES)

    return samples


def scaled_radii(bundles: list[FiberBundle], factor: float) -> list[FiberBundle]:
    """The bundles with every radius times ``factor``."""
    if factor == 1.0:
        return bundles
    return [replace(b, radius_m=(b.radius_m * factor).astype(np.float32)) for b in bundles]


def level_volume(proxies: list[FiberBundle], level: int, voxel_m: float, patch) -> LevelVolume:
    """Volume ``level`` of mapped ``proxies``: their segments, sub-voxels and the
    level's transmittance match on ``patch`` (a ``FlatPatch``)."""
    match = patch.match(level, voxel_m)
    segments = fiber_segments(proxies, np.float32)  # the proxies' own points: float32
    return LevelVolume(segments, voxel_m, proxy_subvoxels(proxies, voxel_m), match)


def parts_summary(plan: TilePlan, fibers: list[FiberBundle], volumes: dict, widths: dict) -> dict:
    """What a garment's plan built: tiles per level, tile and finest voxel sizes, fiber
    points, segments, grid voxel and the transmittance match per volume level, the width
    match per thinned curve level (``widths``: stride -> ``WidthMatch``)."""
    return {
        "curve_match": {f"1/{m}": w.as_dict() for m, w in sorted(widths.items())},
        "tiles": plan.counts(),
        "tile_m": plan.tile_m,
        "finest_voxel_m": plan.voxel_m,
        "fiber_points": sum(b.point_count for b in fibers),
        "volume_segments": {str(j): v.segments.count for j, v in volumes.items()},
        "volume_voxel_m": {str(j): v.grid_voxel_m for j, v in volumes.items()},
        "level_match": {str(j): v.match.as_dict() for j, v in volumes.items()},
    }
