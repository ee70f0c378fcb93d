"""Which fibers and yarns a level keeps and how finely it samples them (no bpy):
thinned fiber curves, proxy fibers, the yarn stride and the volume's yarn sampling."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np

from ..textile.design.sets import BlendFibers
from ..textile.swatch import NO_DESIGN, fabric_set_bundles, fabric_yarn, set_looks
from ..textile.yarn import FiberBundle
from ..volume.voxelize import subvoxels_for

CALIBRATION_PITCHES = 20  # twist pitches of yarn measuring a coarse sampling's length loss
MIN_PROXIES_PER_PLY = 1  # a thinned curve level keeps at least this many fibers per ply (default)
MIN_THINNED_SAMPLES = 8  # samples per twist pitch a thinned curve level keeps at least
RUN_POINTS_PER_VOXEL = 4  # centreline points per voxel a volume level keeps of a flat run
YARN_PROXY_POINTS_PER_VOXEL = 2  # what a yarn proxy keeps: as fiber proxies sample their twist
# A volume level whose sub-voxels span this many yarn widths is built of yarn proxies
# (``yarn_proxies_at``): a yarn's plies and fibers then lie within an eighth of a
# sub-voxel of its axis, below what the level's variance resolves.
YARN_PROXY_WIDTHS = 4.0
LOOK_POINTS_PER_VOXEL = 1  # centreline points per voxel a refined level's yarn capsules keep
YARN_CALIBRATION_M = 0.05  # straight yarn measuring a set's projected width per metre
# A level's (designs, yarn indices of its warp and weft runs): ``fabric_set_bundles``'s
# last two arguments; the runs of a garment are pieces of numbered yarns.
DESIGNED_NONE = (NO_DESIGN, (None, None))


def thinned_yarn(yarn, stride: int):
    """``yarn`` as a curve level keeping every ``stride``-th fiber samples it:
    ``stride`` times fewer samples per twist pitch (at least ``MIN_THINNED_SAMPLES``)
    - its pixels are about ``stride`` times wider, so its segments span as many
    pixels as every fiber's do (the width match sees the same sampling)."""
    fewer = max(MIN_THINNED_SAMPLES, yarn.samples_per_pitch // stride)
    return replace(yarn, samples_per_pitch=min(yarn.samples_per_pitch, fewer))


def thinned_set_bundles(
    fabric, spec, yarn, warp_runs, weft_runs, every: int, progress=None, design=DESIGNED_NONE
):
    """Warp and weft bundles of a curve level keeping every ``every``-th fiber along
    flat runs (``swatch.fabric_set_bundles`` of the ``thinned_yarn``); ``design``:
    the sets' designs and the runs' yarn indices (as ``DESIGNED_NONE``)."""
    thinned = thinned_yarn(yarn, every)
    return fabric_set_bundles(
        fabric, spec, thinned, warp_runs, weft_runs, progress, (every,) * 2, *design
    )


def max_stride(fibers_per_ply: int, min_per_ply: int = MIN_PROXIES_PER_PLY) -> int:
    """The largest power of 2 that keeps ``min_per_ply`` fibers per ply."""
    return 2 ** max(0, math.floor(math.log2(max(1.0, fibers_per_ply / min_per_ply))))


def proxy_count(fibers_per_ply: int, ply_area_m2: float, voxel_m: float) -> int:
    """Proxy fibers per ply in voxels of ``voxel_m``: one per half voxel squared of the
    ply's cross-section (``ply_area_m2``), at most the real count."""
    return int(min(fibers_per_ply, max(1, math.ceil(ply_area_m2 / (0.5 * voxel_m) ** 2))))


def volume_run(
    run: np.ndarray, voxel_m: float, length_ratio: float, per_voxel: int = RUN_POINTS_PER_VOXEL
) -> tuple[np.ndarray, float, float]:
    """A flat yarn run (N, 3) as a volume level of ``voxel_m`` voxels keeps it: the
    means of consecutive windows of its points about 1 / ``per_voxel`` of a
    voxel long, between its exact end points (so the runs of neighbouring levels still
    meet), as a new array (a run already that coarse: a copy); the yarn's length there
    - ``length_ratio`` (its set's, ``fabric.set_length_ratio``) times the run's length
    across the fabric's plane, however finely the run is sampled - and the kept
    polyline's (m). Its crimp, a fraction of a voxel, is averaged away;
    ``length_factor`` restores the length."""
    steps = np.diff(run, axis=0)
    length = length_ratio * float(np.linalg.norm(steps[:, :2], axis=1).sum())
    step = float(np.median(np.linalg.norm(steps, axis=1))) if len(steps) else 0.0
    window = int(voxel_m / per_voxel / max(step, 1e-300))
    if window < 2 or len(run) <= 2 * window:
        kept = run.copy()
    else:
        starts = np.arange(1, len(run) - 1, window)
        sizes = np.diff(np.r_[starts, len(run) - 1])[:, None]
        middle = np.add.reduceat(run[1:-1], starts - 1, axis=0) / sizes
        kept = np.concatenate([run[:1], middle, run[-1:]])
    return kept, length, float(np.linalg.norm(np.diff(kept, axis=0), axis=1).sum())


def path_samples(voxel_m: float, crossing_m: float, most: int) -> int:
    """Centreline samples per crossing (``crossing_m`` apart) that a volume of
    ``voxel_m`` voxels needs: two per window ``volume_run`` keeps, at least 1, at most
    ``most``."""
    return int(min(most, max(1, math.ceil(2 * RUN_POINTS_PER_VOXEL * crossing_m / voxel_m))))


def length_factor(lengths: "list[tuple[float, float]]") -> float:
    """How much longer a set's runs were than ``volume_run`` kept them: the sum of
    their lengths over the sum of the kept lengths (1 for none)."""
    kept = sum(k for _, k in lengths)
    return sum(full for full, _ in lengths) / kept if kept > 0 else 1.0


def level_bundles(
    fabric,
    spec,
    yarn,
    sections,
    level,
    h,
    warp_runs,
    weft_runs,
    progress,
    design=DESIGNED_NONE,
    length_factors=(1.0, 1.0),
):
    """Flat fibers of volume ``level`` (voxel ``h``): every m-th real fiber (and hair)
    of each yarn, m from ``proxy_count``, widened to the same projected width, its
    twist sampled about twice per voxel (``volume_sampling``); each of its look
    (``design``, as for ``thinned_set_bundles``). Runs kept by ``volume_run`` give
    each set's ``length_factor``: its radii are widened by it too, so the proxies
    hold the crimped yarns' fiber length."""
    every = [
        real // proxies for real, proxies in _fiber_proxies_per_set(fabric, spec, yarn, sections, h)
    ]
    coarse, widen = volume_sampling(fabric, spec, yarn, h, warp_runs or weft_runs, every)
    sets = fabric_set_bundles(
        fabric, spec, coarse, warp_runs, weft_runs, progress, (every[0], every[1]), *design
    )
    spacings = (fabric.warp_spacing_m, fabric.weft_spacing_m)
    return [
        replace(
            b, radius_m=(b.radius_m * widen * yarn_stride(h, spacing) * factor).astype(np.float32)
        )
        for bundles, spacing, factor in zip(sets, spacings, length_factors, strict=True)
        for b in bundles
    ]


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


def _fiber_proxies_per_set(fabric, spec, yarn, sections, h: float) -> list[tuple[int, int]]:
    """Per set, (real fibers per ply, the level's proxies per ply) (``proxy_count``)."""
    out = []
    for tex, section in zip((fabric.warp_tex, fabric.weft_tex), sections, strict=True):
        real = fabric_yarn(fabric, spec, yarn, tex).fibers_per_ply
        area = math.pi * section.width_m * section.height_m / 4.0 / yarn.plies
        out.append((real, proxy_count(real, area, h)))
    return out


def run_points_per_voxel(yarn_proxies: bool) -> int:
    """Points per voxel ``volume_run`` keeps for a level of yarn proxies or of fiber
    proxies (which resample their runs along the twist)."""
    return YARN_PROXY_POINTS_PER_VOXEL if yarn_proxies else RUN_POINTS_PER_VOXEL


def yarn_proxies_at(fabric, spec, yarn, sections, h: float, designed: bool) -> bool:
    """Whether volume level of voxel ``h`` is built of yarn proxies - per kept yarn one
    capsule chain per ply along its centreline run, together carrying the yarn's whole
    projected width (``yarn_proxy_bundles``) - in place of fiber proxies: for a one-look
    cloth (``designed`` False) whose fiber proxies at ``h`` are one per ply, where their
    sub-voxels (``subvoxels_for`` of the proxies' diameter) span ``YARN_PROXY_WIDTHS``
    yarn widths. Such a level costs per voxel, not per fiber: no fibers are twisted, no
    hairs placed, no ply frames made, and its sub-voxels are those of its fiber proxies."""
    if designed:
        return False
    width = max(section.width_m for section in sections)
    spacings = (fabric.warp_spacing_m, fabric.weft_spacing_m)
    for (real, proxies), spacing in zip(
        _fiber_proxies_per_set(fabric, spec, yarn, sections, h), spacings, strict=True
    ):
        diameter = 2.0 * spec.radius_m * (real // proxies) * yarn_stride(h, spacing)
        if proxies != 1 or h / subvoxels_for(h, diameter) < YARN_PROXY_WIDTHS * width:
            return False
    return True


@lru_cache(maxsize=64)
def yarn_width_per_m(fabric, spec, yarn, which: int) -> float:
    """A set's real yarn's projected width per metre of its axis (m^2 / m): sum 2 r L
    over its fibers and hair flyaways along ``YARN_CALIBRATION_M`` of straight yarn,
    over that length (found once per cloth and set in a process)."""
    samples = max(2, math.ceil(YARN_CALIBRATION_M / min(yarn.ply_pitch_m, yarn.fiber_pitch_m)))
    straight = np.c_[np.linspace(0.0, YARN_CALIBRATION_M, samples + 1), np.zeros((samples + 1, 2))]
    runs = ([straight], []) if which == 0 else ([], [straight])
    bundles = fabric_set_bundles(fabric, spec, yarn, *runs)[which]
    return sum(_projected_width(b) for b in bundles) / YARN_CALIBRATION_M


def yarn_proxy_radii(fabric, spec, yarn, h: float, length_factors) -> tuple[float, float]:
    """Each set's yarn proxy radius (m) per ply at voxel ``h``: half its real yarn's
    projected width per metre (``yarn_width_per_m``) shared by its plies, times the yarn
    stride it stands for and the set's ``length_factor`` (the crimp its kept run
    averaged away)."""
    spacings = (fabric.warp_spacing_m, fabric.weft_spacing_m)
    return tuple(
        0.5
        * yarn_width_per_m(fabric, spec, yarn, k)
        / yarn.plies
        * yarn_stride(h, spacings[k])
        * factor
        for k, factor in zip((0, 1), length_factors, strict=True)
    )


def yarn_proxy_bundles(runs_by_set, radii, plies: int) -> list[FiberBundle]:
    """Per run (N, 3) of each set a bundle of ``plies`` fibers along it, of that set's
    radius (``yarn_proxy_radii``)."""
    return [
        FiberBundle(
            points=np.repeat(np.asarray(run, dtype=np.float32)[None], plies, axis=0),
            radius_m=np.full(plies, radius, dtype=np.float32),
            ply=np.arange(plies, dtype=np.int32),
            random=np.zeros(plies, dtype=np.float32),
            flyaway=np.zeros(plies, dtype=np.int32),
            look=np.zeros(plies, dtype=np.int32),
        )
        for runs, radius in zip(runs_by_set, radii, strict=True)
        for run in runs
        if len(run) >= 2
    ]


def look_run(run: np.ndarray, voxel_m: float) -> np.ndarray:
    """A flat yarn run (N, 3) as a level refined to ``voxel_m`` voxels keeps it: about
    ``LOOK_POINTS_PER_VOXEL`` of its points per voxel (by its mean step), its end
    points among them."""
    step = float(np.linalg.norm(np.diff(run, axis=0), axis=1).mean()) if len(run) > 1 else 0.0
    every = max(1, int(voxel_m / LOOK_POINTS_PER_VOXEL / max(step, 1e-300)))
    return run[np.r_[np.arange(0, len(run) - 1, every), len(run) - 1]]


def yarn_look_widths(
    fabric, spec, yarn, designs, which: int, indices: "list[int]"
) -> "list[list[tuple[int, float]]]":
    """Per yarn of set ``which`` at set ``indices``, its looks' slots and the projected
    width (m^2 per m of yarn: sum 2 r over the fibers) each holds of it: its look's,
    or a blend's components by their share of the fibers and radius (the yarns'
    diameter spread, a few %, left out: a refined level takes shares of them)."""
    tex = (fabric.warp_tex, fabric.weft_tex)[which]
    looks = set_looks(
        designs[which], indices, yarn, lambda own_spec, own: fabric_yarn(fabric, own_spec, own, tex)
    )
    if looks is None:
        own = fabric_yarn(fabric, spec, yarn, tex)
        return [[(0, 2.0 * spec.radius_m * own.plies * own.fibers_per_ply)]] * len(indices)
    out = []
    for own_spec, own, slot in looks:
        fibers = own.plies * own.fibers_per_ply
        if isinstance(slot, BlendFibers):
            parts = zip(slot.slots, slot.counts, slot.radii, strict=True)
            out.append([(k, 2.0 * r * c * fibers) for k, c, r in parts])
        else:
            out.append([(slot, 2.0 * own_spec.radius_m * fibers)])
    return out


def look_capsules(runs: "list[tuple[int, np.ndarray]]", widths: list) -> list[FiberBundle]:
    """Per mapped run (the index of its yarn in ``widths``, (N, 3)) a bundle of one
    capsule chain along it per look of its yarn (``yarn_look_widths``), of radius half
    that look's width: where a refined level's extinction lies and which looks it is
    (``refine.refined_by``)."""
    bundles = []
    for i, run in runs:
        if len(run) < 2:
            continue
        slots, width = (np.array(a) for a in zip(*widths[i], strict=True))
        bundles.append(
            FiberBundle(
                points=np.repeat(np.asarray(run, dtype=np.float32)[None], len(slots), axis=0),
                radius_m=(0.5 * width).astype(np.float32),
                ply=np.zeros(len(slots), dtype=np.int32),
                random=np.zeros(len(slots), dtype=np.float32),
                flyaway=np.zeros(len(slots), dtype=np.int32),
                look=slots.astype(np.int32),
            )
        )
    return bundles
