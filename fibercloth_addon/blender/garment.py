"""A whole garment at the detail the camera needs: ``core.lod`` plans fibers, thinned
fibers, volume levels and what to skip from the scene camera; this module reads the camera, builds
the fiber curves and writes one sparse VDB per volume level (content-keyed: a level
whose inputs did not change is read back, not rebuilt)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import bpy
import numpy as np

from ..core.base import storage
from ..core.lod.garment import garment_on_surface
from ..core.lod.knit_garment import knit_garment_on_surface, knit_plan
from ..core.lod.levels import LOD_VERSION
from ..core.lod.plan import LevelPolicy, plan_for
from ..core.presets.schema import Preset
from ..core.textile.knit import Knit
from ..core.textile.surface import UVSurface
from ..core.volume.voxelize import VOXELIZER_VERSION
from . import volume
from .look_fit import cloth_volume_looks, look_cloth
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
) -> list[bpy.types.Object]:
    """Fiber curves where the scene camera resolves fibers (every fiber, or every m-th
    widened while it resolves the yarns), a Volume object per coarser level (gamma
    law of the look, its VDB cached by content) and nothing or a shadow volume off
    screen (``core.lod``; a knit's courses by ``core.lod.knit_garment``).
    Every file is written before any object is added; each object records the plan
    (``fibercloth_lod``)."""
    cloth = look_cloth(preset)
    knit = isinstance(cloth, Knit)
    camera = camera_view(bpy.context.scene)
    designs = preset.designs()
    plan = (knit_plan if knit else plan_for)(
        surface, cloth, preset.fiber_type, preset.yarn, camera, policy
    )
    # A designed cloth's volumes hold each voxel's look, so its looks come first; one
    # look's are found only once some volume is written.
    designed = any(designs) and bool(np.any(plan.level >= 0))
    fit = policy.fit_look
    looks = cloth_volume_looks(preset, cloth, fit, cache_dir, progress) if designed else None
    mixed = looks.vdb_looks() if looks else None
    names = volume.grids_read(preset.volume_law, True) + (volume.LOOK_GRIDS if mixed else ())
    folder = volume.volume_folder(directory, cache_dir)
    record = {
        **({"design": [design_record(preset), mixed]} if mixed else {}),
        "surface": surface_digest(surface),
        "knit" if knit else "fabric": cloth.__dict__,
        "fiber": preset.fiber_type,
        "yarn": preset.yarn.as_dict(),
        "grids": names,
        "voxelizer": VOXELIZER_VERSION,
        "lod": LOD_VERSION,
    }

    def vdb_path(level: int, plan) -> tuple[Path, str]:
        mask = hashlib.sha256((plan.level == level).tobytes()).hexdigest()
        tiles = {
            "level": level,
            "tiles": mask,
            "shape": list(plan.level.shape),
            "tile": plan.tile_m,
        }
        key = storage.content_key({**record, **tiles}, 16)
        return folder / f"{name}-L{level}-{key}.vdb", key

    cached = {
        int(j)
        for j in np.unique(plan.level)
        if j >= 0 and volume.verified_vdb(*vdb_path(int(j), plan), names)
    }
    parts = (knit_garment_on_surface if knit else garment_on_surface)(
        surface,
        cloth,
        preset.fiber_type,
        preset.yarn,
        camera,
        policy,
        progress,
        cached,
        plan,
        cache_dir,
        designs[1] if knit else designs,
    )
    written = {}
    for level in sorted(set(parts.volumes) | cached):
        path, key = vdb_path(level, plan)
        if level not in cached:
            volume.write_vdb(
                parts.volumes[level].grid(),
                path,
                names,
                {"fibercloth_key": key, "fiber": preset.fiber_type},
                mixed,
            )
        written[level] = (path, "hit" if level in cached else "miss")
    built = {**parts.summary, "mesh": mesh_name}
    if written:  # the look's table (baked if missing), fitted to the fibers' look if asked
        looks = looks or cloth_volume_looks(preset, cloth, fit, cache_dir, progress)
        built["volume_look"] = looks.record()
    summary = json.dumps(built)
    if knit:  # a weft knit's courses follow the weft's sequence
        objects = set_objects(preset, [parts.warp], [designs[1]], name, cache_dir, ("knit",))
    else:
        objects = set_objects(preset, (parts.warp, parts.weft), designs, name, cache_dir)
    for level, (path, status) in written.items():
        h = plan.voxel_size(level)
        obj = volume.volume_object(path, f"{name}_volume_L{level}")
        obj.data.materials.append(
            volume.volume_material(
                f"FC garment {preset.volume_law} {preset.fiber_type} L{level} {path.stem[-6:]}",
                h,
                preset.volume_law,
                True,
                looks.albedos[0],
                looks.phases[0],
                preset.volume_shading,
                per_voxel_look=mixed is not None,
            )
        )
        obj["fibercloth_cache"] = status
        obj["fibercloth_voxel_size_m"] = h
        objects.append(obj)
    for obj in objects:
        obj["fibercloth_lod"] = summary
        obj["fibercloth_surface"] = summary
    return objects
