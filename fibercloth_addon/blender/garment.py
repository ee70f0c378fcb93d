"""A whole garment at the detail the camera needs: ``core.lod`` plans fibers, thinned
fibers, volume levels and what to skip from the scene camera; this module reads the camera, builds
the fiber curves and writes one sparse VDB per volume level (content-keyed: a level
whose inputs did not change is read back, not rebuilt)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

import bpy
import numpy as np

from ..core.base import storage
from ..core.base.errors import WorkError
from ..core.lod.garment import GarmentParts, garment_on_surface
from ..core.lod.knit_garment import knit_garment_on_surface, knit_plan
from ..core.lod.levels import LOD_VERSION, is_volume
from ..core.lod.plan import LevelPolicy, ShotFrame, plan_for, shot_plan
from ..core.presets.schema import Preset
from ..core.textile.knit import Knit, cloth_record
from ..core.textile.surface import UVSurface
from ..core.volume.voxelize import VOXELIZER_VERSION
from . import volume
from .look_fit import ClothLooks, cloth_volume_looks, look_cloth
from .scene import camera_view
from .sets import design_record, set_objects


def surface_digest(surface: UVSurface) -> str:
    """SHA-256 of the surface's positions, triangles and UVs (part of VDB keys)."""
    digest = hashlib.sha256()
    for array in (surface.positions, surface.triangles, surface.uv):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def garment_on_mesh(
    preset: Preset,
    surface: UVSurface,
    mesh_name: str,
    policy: LevelPolicy,
    name: str,
    progress=None,
    cache_dir: "str | None" = None,
    directory: "str | None" = None,
    shot: Sequence[ShotFrame] = (),
) -> list[bpy.types.Object]:
    """Fiber curves where the scene camera resolves fibers (every fiber, or every m-th
    widened while it resolves the yarns), a Volume object per coarser level (gamma
    law of the look, its VDB cached by content) and nothing or a shadow volume off
    screen (``core.lod``; a knit's courses by ``core.lod.knit_garment``), which camera
    rays do not see (it is there for the shadow and the light the cloth sends on).

    With ``shot`` (its frames, ``mesh.shot_frames``) each tile gets the finest level
    any frame needs (``plan.shot_plan``: nothing switches level between frames), the
    curves are built on ``surface`` (they follow the mesh, ``blender.follow``) and each
    volume level is voxelized anew on every frame's mesh: one VDB per frame (each
    cached by its content, that frame's mesh included), read by its Volume object as a
    sequence placed frame by frame - so a farm renders any frame without the add-on.
    Every file is written before any object is added; each object records the plan
    (``fibercloth_lod``)."""
    cloth = look_cloth(preset)
    knit = isinstance(cloth, Knit)
    camera = camera_view(bpy.context.scene)
    designs = preset.designs()
    planner = knit_plan if knit else plan_for
    plans = [
        planner(on, cloth, preset.fiber_type, preset.yarn, view, policy, designs=designs)
        for on, view in [(surface, camera)] + [(f.surface, f.camera) for f in shot]
    ]
    plan = shot_plan(plans) if shot else plans[0]
    # The volume levels' looks are fitted at the finest level in view (``look_levels``;
    # a shadow alone takes the table's). A designed cloth's volumes hold each voxel's
    # look, so its looks come first; one look's are found only once a volume is written.
    designed = any(designs) and bool(np.any(plan.level >= 0))
    fitted_at = plan.look_levels()
    fit = policy.fit_look and bool(fitted_at)
    found: dict[int, ClothLooks] = {}

    def looks_at(level: int) -> ClothLooks:
        """The cloth's looks on volume ``level`` (fitted once per fitted level, on its
        patch refined as a designed cloth's level is: ``TilePlan.design_level``, the
        level itself for one look or a knit)."""
        at = fitted_at[level] if fit else 0
        if at not in found:
            finer = plan.design_level(at)
            refined = finer if finer < at else None
            found[at] = cloth_volume_looks(preset, cloth, fit, cache_dir, progress, at, refined)
        return found[at]

    def mixed_at(level: int) -> "tuple[list, list, float] | None":
        return looks_at(level).vdb_looks() if designed else None

    names = volume.grids_read(preset.volume_law, True)
    names += volume.LOOK_GRIDS if designed else ()
    folder = volume.volume_folder(directory, cache_dir)
    record = {
        "knit" if knit else "fabric": cloth_record(cloth),
        "fiber": preset.fiber_type,
        "yarn": preset.yarn.as_dict(),
        "grids": names,
        "voxelizer": VOXELIZER_VERSION,
        "lod": LOD_VERSION,
    }
    frames = [f.surface for f in shot] or [surface]
    digests = [surface_digest(on) for on in frames]
    codes = [int(j) for j in np.unique(plan.level)]
    levels = [j for j in codes if is_volume(j)]

    def vdb_path(level: int, index: int) -> tuple[Path, str]:
        """The VDB of volume ``level`` on the ``index``-th frame's mesh and its key."""
        mask = hashlib.sha256((plan.level == level).tobytes()).hexdigest()
        tiles = {
            "level": level,
            "tiles": mask,
            "shape": list(plan.level.shape),
            "tile": plan.tile_m,
            **({"design_level": plan.design_level(level)} if designed else {}),
        }
        design = {"design": [design_record(preset), mixed_at(level)]} if designed else {}
        keyed = {**record, **design}
        key = storage.content_key({**keyed, "surface": digests[index], **tiles}, 16)
        if not shot:
            return folder / f"{name}-L{level}-{key}.vdb", key
        sequence = storage.content_key({**keyed, "frames": digests, **tiles}, 16)
        return folder / f"{name}-L{level}-{sequence}-{index + 1:04d}.vdb", key

    def build(on: UVSurface, skip: set, part) -> GarmentParts:
        return (knit_garment_on_surface if knit else garment_on_surface)(
            on,
            cloth,
            preset.fiber_type,
            preset.yarn,
            camera,
            policy,
            part,
            skip,
            plan,
            cache_dir,
            designs[1] if knit else designs,
        )

    stages = len(frames) + bool(shot)

    def stage(index: int):
        return (lambda f: progress((index + f) / stages)) if progress else None

    # Without a shot one build makes the curves and the volumes; with one, the curves
    # first (every volume level skipped), then each frame's volumes (no curve level).
    parts = build(surface, set(levels), stage(0)) if shot else None
    curve_levels = {j for j in codes if not is_volume(j)}
    written: dict[int, list[tuple[Path, str]]] = {}
    for index, on in enumerate(frames):
        files = {j: vdb_path(j, index) for j in levels}
        cached = {j for j, file in files.items() if volume.verified_vdb(*file, names)}
        made = build(on, cached | (curve_levels if shot else set()), stage(index + bool(shot)))
        if parts is None:
            parts = made
        elif index == 0:  # the shot's first frame: what its volume levels hold
            parts.summary.update({k: made.summary[k] for k in ("volume_segments", "level_match")})
        for level in sorted(set(made.volumes) | cached):
            path, key = files[level]
            if level not in cached:
                volume.write_vdb(
                    made.volumes[level].grid(),
                    path,
                    names,
                    {"fibercloth_key": key, "fiber": preset.fiber_type},
                    mixed_at(level),
                )
            written.setdefault(level, []).append((path, "hit" if level in cached else "miss"))
    if any(len(files) != len(frames) for files in written.values()):
        raise WorkError(
            f"{name}: a volume level holds no fibers on some frame of the shot; "
            "build it without a frame range"
        )
    built = {**parts.summary, "mesh": mesh_name}
    if shot:
        built["shot"] = {"frames": [shot[0].frame, shot[-1].frame], "tiles": plan.counts()}
    if written:  # the look's table (baked if missing), fitted to the fibers' look if asked
        built["volume_look"] = looks_at(min(written)).record()
        built["look_levels"] = {str(j): fitted_at[j] for j in sorted(written)} if fit else {}
    summary = json.dumps(built)
    if knit:  # a weft knit's courses follow the weft's sequence
        objects = set_objects(preset, [parts.warp], [designs[1]], name, cache_dir, ("knit",))
    else:
        objects = set_objects(preset, (parts.warp, parts.weft), designs, name, cache_dir)
    for level, files in written.items():
        h = plan.voxel_size(plan.design_level(level))  # its grid's voxel, refined or not
        paths = [path for path, _ in files]
        label = f"{name}_volume_L{level}"
        obj = (
            volume.volume_sequence_object(paths, shot[0].frame, label)
            if shot
            else volume.volume_object(paths[0], label)
        )
        looks = looks_at(level)
        obj.data.materials.append(
            volume.volume_material(
                f"FC garment {preset.volume_law} {preset.fiber_type} L{level} {paths[0].stem[-6:]}",
                h,
                preset.volume_law,
                True,
                looks.albedos[0],
                looks.phases[0],
                preset.volume_shading,
                per_voxel_look=designed,
            )
        )
        obj["fibercloth_volume_look"] = json.dumps(looks.record())
        obj["fibercloth_cache"] = "hit" if all(s == "hit" for _, s in files) else "miss"
        # A level only off screen is the shadow: its voxels (a tile or more) may reach
        # past their tiles into the frame as a blur above the cloth; camera rays skip it.
        obj.visible_camera = bool(np.isfinite(plan.footprint_m[plan.level == level]).any())
        obj["fibercloth_voxel_size_m"] = h
        objects.append(obj)
    for obj in objects:
        obj["fibercloth_lod"] = summary
        obj["fibercloth_surface"] = summary
    return objects
