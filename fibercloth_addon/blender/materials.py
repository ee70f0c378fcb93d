"""Fiber materials keyed by every input that shapes them, and the scene's re-bake.

A material's name ends in a content key of its inputs (fiber, dye, depth of shade,
cross-section, bake quality, closure, shading and the baked table's key), so two looks
never share (and silently rewrite) one material; the same look finds its material
again and rebuilds it in place. ``material["fibercloth_bake"]`` keeps the inputs, so
``bake_scene`` rebuilds exactly what each material was made from.
"""

from __future__ import annotations

from dataclasses import asdict, replace

import bpy

from ..core.base.errors import InputError
from ..core.base.options import CLOSURES, FIBER_SHADINGS
from ..core.base.progress import Progress
from ..core.base.storage import content_key
from ..core.fiber.dyes import Dye, depth_of_shade_percent, dye_name
from ..core.fiber.fibers import FiberSpec, get_fiber, own_cross_section
from ..core.optics import fit
from ..core.optics.baking import BakeInputs, bake, bake_steps
from ..core.optics.closure import physical_hair_params
from ..core.optics.phase import Phase, volume_phase
from ..core.optics.quality import QUALITIES, Quality
from ..core.optics.tables import Table
from ..core.optics.volume_scattering import volume_scattering
from ..core.presets.schema import Preset
from .fiber_shaders import fitted_material, hair_material


def quality_record(quality: "str | Quality") -> "str | dict":
    """A bake quality as stored on a material: its name, or a custom one's fields."""
    if isinstance(quality, Quality):
        return asdict(quality)
    if quality not in QUALITIES:
        raise InputError(
            f"quality must be one of {sorted(QUALITIES)} or a Quality, got {quality!r}"
        )
    return quality


def quality_from_record(record: "str | dict") -> "str | Quality":
    """The inverse of ``quality_record``."""
    return record if isinstance(record, str) else Quality(**dict(record))


def material_name(
    fiber: FiberSpec,
    dye: "str | Dye | None",
    depth_of_shade: float,
    closure: str,
    shading: str,
    key: str,
) -> str:
    """e.g. 'FC silk disperse_orange_3 1.00% fitted 3f2a9c' (osl appended for OSL)."""
    shade = (
        "undyed"
        if dye is None
        else f"{dye_name(dye)} {depth_of_shade_percent(depth_of_shade):.2f}%"
    )
    variant = closure + (" osl" if closure == "fitted" and shading == "osl" else "")
    return f"FC {fiber.name} {shade} {variant} {key[:6]}"


def fiber_material(
    inputs: BakeInputs,
    closure: str = "physical",
    shading: str = "svm",
    progress: Progress = None,
    colour_spread: float = 0.0,
) -> bpy.types.Material:
    """The fibers' material. ``closure='physical'``: Principled Hair (Huang) from the
    measured values. ``'fitted'``: the Chiang closure fitted to the fiber's baked
    table (``quality`` of the bake; both the table and the fit are cached by their
    inputs), as native nodes or the OSL shader (``shading``; OSL needs the scene's OSL
    shading system); the fit's and the physical default's errors are kept on the
    material. ``colour_spread`` varies each fiber's absorption (``fiber_shaders``)."""
    spec = get_fiber(inputs.fiber)
    dye, depth_of_shade = inputs.dye, inputs.depth_of_shade
    if closure not in CLOSURES:
        raise InputError(f"closure must be one of {sorted(CLOSURES)}, got {closure!r}")
    if shading not in FIBER_SHADINGS:
        raise InputError(f"shading must be one of {sorted(FIBER_SHADINGS)}, got {shading!r}")
    physical = physical_hair_params(spec, dye, depth_of_shade)
    record = {
        "fiber": spec.name,
        "spec": asdict(spec),
        "dye": dye_name(dye),
        "depth_of_shade": depth_of_shade,
        "closure": closure,
        **({"colour_spread": colour_spread} if colour_spread else {}),
    }
    if closure == "physical":
        key = content_key(record)
        material = hair_material(
            material_name(spec, dye, depth_of_shade, closure, shading, key), physical, colour_spread
        )
        material["fibercloth_key"] = key
        return material
    section = inputs.cross_section or own_cross_section(spec)
    stored_quality = quality_record(inputs.quality)  # validates the name before any bake
    table, result = fit.fit_fiber(replace(inputs, fiber=spec, cross_section=section), progress)
    record.update(
        cross_section=section, quality=stored_quality, shading=shading, table=table.meta["key"]
    )
    key = content_key(record)
    material = fitted_material(
        material_name(spec, dye, depth_of_shade, closure, shading, key),
        result.closure,
        shading=shading,
        colour_spread=colour_spread,
    )
    material["fibercloth_key"] = key
    material["fibercloth_bake"] = {k: v for k, v in record.items() if k != "spec"}
    material["fibercloth_fit_error"] = result.error
    material["fibercloth_default_error"] = result.default_error
    material["fibercloth_bake_cache"] = table.meta["cache"]
    material["fibercloth_fit_cache"] = result.cache
    return material


def preset_material(
    preset: Preset, cache_dir: "str | None" = None, progress: Progress = None
) -> bpy.types.Material:
    """The fiber material ``preset`` describes."""
    return fiber_material(
        preset.bake_inputs(cache_dir),
        preset.closure,
        preset.fiber_shading,
        progress,
        preset.colour_spread,
    )


class BakeSession:
    """A cancellable bake of one look, for the modal Bake operator: the inputs are
    fixed when the session starts, so edits made in the panel during the bake do not
    change what is built from it. ``steps`` yields the fraction done (closing it
    early caches nothing); ``finish`` builds the fitted material."""

    def __init__(self, preset: Preset, cache_dir: "str | None" = None) -> None:
        self.preset = preset
        self.cache_dir = cache_dir
        self.steps = bake_steps(preset.bake_inputs(cache_dir))

    def run(self, progress: Progress = None) -> Table:
        """Drive every step now (headless) and return the table."""
        while True:
            try:
                fraction = next(self.steps)
            except StopIteration as done:
                return done.value
            if progress:
                progress(fraction)

    def finish(self) -> bpy.types.Material:
        """The fitted material of the look this session baked."""
        return fiber_material(
            self.preset.bake_inputs(self.cache_dir),
            "fitted",
            self.preset.fiber_shading,
            colour_spread=self.preset.colour_spread,
        )


def scene_fitted_materials(scene: "bpy.types.Scene | None" = None) -> list[bpy.types.Material]:
    """Fitted FiberCloth materials that objects in ``scene`` use (each once)."""
    scene = scene or bpy.context.scene
    seen: dict[str, bpy.types.Material] = {}
    for obj in scene.objects:
        for material in getattr(obj.data, "materials", []) or []:
            if material is not None and "fibercloth_bake" in material:
                seen.setdefault(material.name, material)
    return list(seen.values())


def bake_scene(
    scene: "bpy.types.Scene | None" = None,
    progress: Progress = None,
    cache_dir: "str | None" = None,
) -> list[dict]:
    """Bake and refit exactly the tables the scene's fitted materials use (cache hits
    reported), each from the inputs recorded on it (quality, cross-section, shading
    included); rebuilds each material in place. Returns one record per material."""
    materials = scene_fitted_materials(scene)
    records = []
    for k, material in enumerate(materials):
        record = material["fibercloth_bake"].to_dict()
        inputs = BakeInputs(
            record["fiber"],
            record["dye"],
            record["depth_of_shade"],
            record["cross_section"],
            quality_from_record(record["quality"]),
            cache_dir=cache_dir,
        )
        rebuilt = fiber_material(
            inputs,
            "fitted",
            record.get("shading", "svm"),
            colour_spread=record.get("colour_spread", 0.0),
        )
        records.append(
            {
                "material": rebuilt.name,
                "bake": rebuilt["fibercloth_bake_cache"],
                "fit": rebuilt["fibercloth_fit_cache"],
                "fit_error": rebuilt["fibercloth_fit_error"],
            }
        )
        if progress:
            progress((k + 1) / len(materials))
    return records


def preset_table(
    preset: Preset, cache_dir: "str | None" = None, progress: Progress = None
) -> Table:
    """The look's baked table (its quality and cross-section): read from the cache, or
    baked (and cached) when it is not there."""
    return bake(preset.bake_inputs(cache_dir), progress=progress)


def volume_scattering_for(
    preset: Preset, cache_dir: "str | None" = None, progress: Progress = None
) -> tuple[tuple[float, float, float], Phase]:
    """Albedo and phase function of the look's fiber volume from its baked table (the
    preset's own quality and cross-section; baked if not cached): the energy each
    interaction keeps (guided light included, ``volume_scattering.volume_scattering``) and the
    orientation-averaged phase fitted by ``core.optics.phase``. Always the table, so a
    volume looks the same whether or not its table happened to be cached before."""
    table = preset_table(preset, cache_dir, progress)
    return volume_scattering(table)[0], volume_phase(table)


def uses_osl(preset: Preset, representation: str) -> bool:
    """Whether the look's shader for ``representation`` is an OSL script (the scene
    then needs Cycles' OSL shading system)."""
    if representation == "volume":
        return preset.volume_shading == "osl"
    return preset.closure == "fitted" and preset.fiber_shading == "osl"
