"""Building a look into the scene: yarn along curves, a woven swatch as fiber curves or
as a structured volume, and ``build`` which chooses among them for a ``Preset``.

Every builder validates its inputs and generates all fibers before it adds anything
to the scene, so a failure leaves the scene as it was.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Optional

import bpy

from ..core.base import storage
from ..core.base.errors import InputError
from ..core.base.progress import Progress
from ..core.base.validation import check_instance, check_real
from ..core.fiber.dyes import Dye
from ..core.fiber.fibers import FiberSpec, get_fiber, own_cross_section
from ..core.lod.knit_garment import cloth_patch
from ..core.lod.levels import LOD_VERSION
from ..core.lod.patches import MATCH_PATCH_SPACINGS
from ..core.optics.closure import physical_hair_params
from ..core.optics.phase import Phase
from ..core.optics.quality import Quality
from ..core.presets.schema import Preset
from ..core.textile.fabric import FabricSwatch
from ..core.textile.knit import check_knit_representation, knit_bundles, knit_paths
from ..core.textile.swatch import (
    NO_DESIGN,
    preset_weave,
    swatch_bundles,
    volume_voxel_size,
    weave_record,
)
from ..core.textile.weave import Weave
from ..core.textile.yarn import FiberBundle, YarnSpec, default_yarn
from ..core.textile.yarn_sets import yarn_set_bundles
from ..core.volume.level_match import matched_grid
from ..core.volume.voxelize import VOXELIZER_VERSION, fiber_segments, subvoxels_for, voxelize
from . import volume
from .curves import curves_from_fibers
from .look_fit import ClothLooks, cloth_volume_looks
from .materials import preset_material, uses_osl
from .scene import choose_representation
from .sets import design_record, set_objects


def look(
    fiber: "str | FiberSpec",
    dye: "str | Dye | None",
    depth_of_shade: float,
    yarn: Optional[YarnSpec] = None,
    closure: str = "physical",
    quality: "str | Quality" = "draft",
    cross_section: Optional[str] = None,
    shading: str = "svm",
    **more: object,
) -> Preset:
    """A ``Preset`` from the builders' keyword arguments (custom fibers and qualities
    allowed; the dye inputs are validated now)."""
    spec = get_fiber(fiber)
    physical_hair_params(spec, dye, depth_of_shade)
    return Preset(
        "api",
        spec.name,
        cross_section or own_cross_section(spec),
        dye,
        depth_of_shade if dye is not None else 0.0,
        yarn or default_yarn(spec.name),
        closure=closure,
        quality=quality,
        fiber_shading=shading,
        **more,
    )


def _yarn_object(
    bundles: Sequence[FiberBundle], name: str, material: bpy.types.Material
) -> bpy.types.Object:
    obj = curves_from_fibers(bundles, name)
    obj.data.materials.append(material)
    return obj


def yarn_from_preset(
    preset: Preset,
    paths: Sequence[object],
    name: str = "FiberYarn",
    seed: int = 0,
    progress: Progress = None,
    cache_dir: "str | None" = None,
    path_names: Optional[Sequence[str]] = None,
) -> bpy.types.Object:
    """One Curves object holding the fibers (and hair flyaways) of the look's yarn
    along each polyline in ``paths`` (m), with the look's material."""
    bundles = yarn_set_bundles(
        paths, get_fiber(preset.fiber_type), preset.yarn, seed, progress, path_names
    )
    return _yarn_object(bundles, name, preset_material(preset, cache_dir))


def swatch_from_preset(
    preset: Preset,
    weave: Optional[Weave] = None,
    name: str = "FiberSwatch",
    progress: Progress = None,
    cache_dir: "str | None" = None,
) -> list[bpy.types.Object]:
    """Warp and weft Curves objects of the look's woven swatch, each set's yarns of
    the looks its colour sequence lays out (an object per look, ``set_objects``)."""
    weave = weave or preset_weave(preset)
    designs = preset.designs()
    sets = swatch_bundles(preset.fiber_type, preset.yarn, weave, progress, designs)
    return set_objects(preset, sets, designs, name, cache_dir)


def volume_from_preset(
    preset: Preset,
    weave: Optional[Weave] = None,
    directional: bool = True,
    voxel_size_m: Optional[float] = None,
    albedo: Optional[Sequence[float]] = None,
    anisotropy: Optional[float] = None,
    directory: "str | None" = None,
    name: str = "FiberSwatchVolume",
    progress: Progress = None,
    cache_dir: "str | None" = None,
    fit_look: bool = True,
) -> bpy.types.Object:
    """The look's swatch as a structured volume: its fibers voxelized (mean and
    variance of extinction at the fiber-diameter sub-voxel scale, orientation tensor),
    written to a VDB and shaded with the look's law and shader.

    A swatch of a fabric (textile units, every bundled preset) is the same cloth as a
    garment's: with ``fit_look`` its variance gets the offset that makes a grid of the
    cloth's real fibers pass their light (``FlatPatch.fiber_grid_match``), and its
    albedo and phase are the look fitted to the cloth's fibers
    (``look_fit.volume_look``, cached by content), as every garment level's are. A
    bare ``Weave`` (or ``fit_look`` off) keeps the poster's gamma law of the fibers'
    own variance and the baked table's albedo and phase (its best-fitting HG, Draine
    or two-lobe HG). ``albedo`` and ``anisotropy`` given override the look.

    The VDB is named by a content hash of its inputs and re-used when present and
    verified (``obj["fibercloth_cache"]`` says "hit" or "miss"; a corrupt or foreign
    file is reported and rebuilt). It goes to ``directory``, else
    ``//fibercloth_volumes`` beside a saved .blend, else the cache folder. What the
    look came from is in ``obj["fibercloth_volume_look"]`` (JSON)."""
    check_instance("fit_look", fit_look, bool, "True or False")
    spec = get_fiber(preset.fiber_type)
    weave = weave or preset_weave(preset)
    h = (
        volume_voxel_size(spec, preset.yarn)
        if voxel_size_m is None
        else check_real("voxel_size_m", voxel_size_m, 0.0, 1.0, low_open=True)
    )
    k = subvoxels_for(h, 2.0 * spec.radius_m)
    designs = preset.designs()
    fitted = fit_look and isinstance(weave, FabricSwatch)
    if albedo is not None and anisotropy is not None:  # the caller's look: nothing fitted
        looks = ClothLooks(
            (tuple(albedo),), (Phase("hg", float(anisotropy)),), ({"fitted": False},)
        )
    else:
        looks = cloth_volume_looks(
            preset, weave.fabric if fitted else None, fitted, cache_dir, progress
        )
        if albedo is not None or anisotropy is not None:  # one of them the caller's
            own = Phase("hg", float(anisotropy)) if anisotropy is not None else looks.phases[0]
            looks = ClothLooks((tuple(albedo or looks.albedos[0]),), (own,), looks.records[:1])
    mixed = looks.vdb_looks()
    names = volume.grids_read(preset.volume_law, directional)
    names += volume.LOOK_GRIDS if mixed else ()
    key = storage.content_key(
        {
            **({"design": [design_record(preset), mixed]} if mixed else {}),
            "fiber": spec.name,
            "fiber_radius_m": spec.radius_m,
            "yarn": preset.yarn.as_dict(),
            "weave": weave_record(weave),
            "voxel_size_m": h,
            "subvoxels": k,
            "grids": names,
            "voxelizer": VOXELIZER_VERSION,
            "matched": [LOD_VERSION, MATCH_PATCH_SPACINGS] if fitted else False,
        },
        16,
    )
    folder = volume.volume_folder(directory, cache_dir)
    path = folder / f"{name}-{key}.vdb"
    status = "hit" if volume.verified_vdb(path, key, names) else "miss"
    if status == "miss":
        warp, weft = swatch_bundles(
            spec, preset.yarn, weave, progress, designs if mixed else NO_DESIGN
        )
        grid = voxelize(fiber_segments(warp + weft), voxel_size_m=h, subvoxels=k)
        if fitted:
            patch = cloth_patch(weave.fabric, spec, preset.yarn, cache_dir)
            grid = matched_grid(grid, patch.fiber_grid_match(h, k).offset)
        meta = {"fibercloth_key": key, "fiber": spec.name}
        volume.write_vdb(grid, path, names, meta, mixed)
    record = dict(looks.record())
    record["overridden"] = [albedo is not None, anisotropy is not None]
    material = volume.volume_material(
        f"FC volume {preset.volume_law} {preset.volume_shading} {spec.name} {key[:6]}",
        h,
        preset.volume_law,
        directional,
        looks.albedos[0],
        looks.phases[0],
        preset.volume_shading,
        per_voxel_look=mixed is not None,
    )
    obj = volume.volume_object(path, name)
    obj.data.materials.append(material)
    obj["fibercloth_cache"] = status
    obj["fibercloth_voxel_size_m"] = h
    obj["fibercloth_subvoxels"] = k
    obj["fibercloth_volume_look"] = json.dumps(record)
    return obj


def build(
    preset: Preset,
    paths: Optional[Sequence[object]] = None,
    path_names: Optional[Sequence[str]] = None,
    representation: Optional[str] = None,
    name: Optional[str] = None,
    directory: "str | None" = None,
    cache_dir: "str | None" = None,
    progress: Progress = None,
) -> tuple[list[bpy.types.Object], str]:
    """Build ``preset`` into the scene: yarn along ``paths`` (polylines in m; fiber
    curves) or else its woven swatch as fiber curves, a volume, or, for 'auto', the
    one that suits the scene camera's distance. ``representation`` overrides the
    preset's. Returns the new objects and the representation used."""
    check_instance("preset", preset, Preset, "e.g. resolve_preset('silk_thread_orange')")
    objects, chosen = _build_objects(
        preset, paths, path_names, representation, name, directory, cache_dir, progress
    )
    if uses_osl(preset, chosen):
        bpy.context.scene.cycles.shading_system = True
    return objects, chosen


def _build_objects(preset, paths, path_names, representation, name, directory, cache_dir, progress):
    """``build`` without the scene settings."""
    chosen = representation or preset.representation
    if paths is not None:
        if not len(paths):
            raise InputError("paths is empty: give at least one curve or polyline")
        return [
            yarn_from_preset(
                preset,
                paths,
                name or "FiberYarn",
                progress=progress,
                cache_dir=cache_dir,
                path_names=path_names,
            )
        ], "curves"
    if preset.knit is not None:
        check_knit_representation(chosen)
        return knit_swatch_from_preset(preset, name or "FiberKnit", progress, cache_dir), chosen
    weave = preset_weave(preset)
    if chosen == "auto":
        chosen = choose_representation(preset.fiber_type, weave.centre_m())
    if chosen == "volume":
        return [
            volume_from_preset(
                preset,
                weave,
                directory=directory,
                progress=progress,
                cache_dir=cache_dir,
                name=name or "FiberSwatchVolume",
            )
        ], chosen
    if chosen != "curves":
        raise InputError(f"representation must be curves, volume or auto, got {chosen!r}")
    return swatch_from_preset(preset, weave, name or "FiberSwatch", progress, cache_dir), chosen


def knit_swatch_from_preset(
    preset: Preset, name: str, progress: Progress = None, cache_dir: "str | None" = None
) -> list[bpy.types.Object]:
    """A flat knitted swatch of the look's knit: ``warps`` wales x ``wefts`` courses
    (``core.textile.knit``), a Curves object of the look's fiber material (one per look
    where its courses follow a weft sequence)."""
    paths, _ = knit_paths(preset.knit, preset.fiber_type, preset.warps, preset.wefts)
    courses = preset.designs()[1]  # a weft knit's courses follow the weft's sequence
    bundles = knit_bundles(
        preset.knit, preset.fiber_type, preset.yarn, paths, progress, design=courses
    )
    return set_objects(preset, [bundles], [courses], name, cache_dir, ("",))


# Keyword forms of the builders (the scripting API's first generation, kept stable).


def generate_yarn(
    paths: Sequence[object],
    fiber: "str | FiberSpec" = "silk",
    dye: "str | Dye | None" = None,
    depth_of_shade: float = 0.0,
    yarn: Optional[YarnSpec] = None,
    name: str = "FiberYarn",
    seed: int = 0,
    progress: Progress = None,
    cache_dir: "str | None" = None,
    **shading: object,
) -> bpy.types.Object:
    """``yarn_from_preset`` with the look given as keywords (``shading``: the closure,
    quality, cross_section and shading of ``look``)."""
    preset = look(fiber, dye, depth_of_shade, yarn, **shading)
    return yarn_from_preset(preset, paths, name, seed, progress, cache_dir)


def build_swatch(
    fiber: "str | FiberSpec" = "silk",
    dye: "str | Dye | None" = "disperse_orange_3",
    depth_of_shade: float = 0.01,
    yarn: Optional[YarnSpec] = None,
    weave: Optional[Weave] = None,
    name: str = "FiberSwatch",
    progress: Progress = None,
    cache_dir: "str | None" = None,
    **shading: object,
) -> list[bpy.types.Object]:
    """``swatch_from_preset`` with the look given as keywords (a 4 x 4 plain weave
    unless ``weave`` says otherwise; ``shading`` as for ``generate_yarn``)."""
    preset = look(fiber, dye, depth_of_shade, yarn, **shading)
    return swatch_from_preset(preset, weave, name, progress, cache_dir)


def build_swatch_volume(
    fiber: "str | FiberSpec" = "silk",
    dye: "str | Dye | None" = "disperse_orange_3",
    depth_of_shade: float = 0.01,
    yarn: Optional[YarnSpec] = None,
    weave: Optional[Weave] = None,
    law: str = "gamma",
    shading: str = "svm",
    quality: "str | Quality" = "draft",
    cross_section: Optional[str] = None,
    **volume_options: object,
) -> bpy.types.Object:
    """``volume_from_preset`` with the look given as keywords (``volume_options``: its
    directional, voxel_size_m, albedo, anisotropy, directory, name, progress and
    cache_dir); ``quality`` and ``cross_section`` pick the baked table its scattering
    comes from."""
    preset = look(
        fiber,
        dye,
        depth_of_shade,
        yarn,
        "fitted",
        quality,
        cross_section,
        volume_law=law,
        volume_shading=shading,
        representation="volume",
    )
    return volume_from_preset(preset, weave, **volume_options)
