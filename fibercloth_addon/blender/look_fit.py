"""The renders behind a cloth volume's fitted look (``core.volume.volume_look``): a flat
patch of the cloth (``knit_garment.cloth_patch``: a weave's or a knit's) as the
look's fiber curves and as one volume level, in a scene of its own (nothing of the
user's scene is touched or rendered), seen in ``FIT_VIEWS`` (cameras and suns) under a
grey sky above the patch, at ``FIT_RESOLUTION`` and ``FIT_SAMPLES``. The fit is cached
by content (the look, the cloth, the level, the fit's settings, the Blender line), so
each look renders it once per level. The looks of one cloth at one level (a designed
cloth's, and their mixing) are fitted in one such scene (``cloth_volume_looks``): the
patch's fibers, its grid and Cycles' synced scene made once, each look a material swap.

A look is fitted at the finest volume level a garment shows (``TilePlan.look_levels``),
as Zhao et al. (2016, "Downsampling scattering parameters for rendering anisotropic
media", ACM TOG 35(6)) fit each coarser resolution of a medium: the coarser a level's
voxels, the more of the cloth's gaps each one averages, and level 0's look does not
carry to the levels a garment shows (the gingham's white at nadir 0.97 of its
fibers' radiance with level 0's look on level 0, 0.90-0.94 on levels 2-5; its blue's
red 0.92 -> 1.07-1.12), while levels 2 and up look nearly alike.

The sky lights the patch from above only: cloth lies over a body, a table or its own
other layers, not over a glowing world, and light a volume passes up through the
cloth is not light its fibers pass (a sky all round fitted the gingham's blue so that
under a sun alone its volume was 0.6-0.8 of its fibers)."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

from ..core.base import storage
from ..core.base.cache_entries import remembered_json
from ..core.base.progress import Progress
from ..core.lod.knit_garment import cloth_patch
from ..core.lod.levels import LOD_VERSION
from ..core.lod.patches import looks_by_set
from ..core.optics.fit import FIT_VERSION as CLOSURE_FIT_VERSION
from ..core.optics.phase import Phase
from ..core.presets.schema import Preset, preset_to_dict
from ..core.textile.fabric import Fabric
from ..core.textile.knit import Knit, cloth_record
from ..core.volume.look_mixing import MIXING_VERSION, LookMixing, fit_intimacy
from ..core.volume.shares import SHARES_VERSION
from ..core.volume.volume_look import FIT_VERSION, VolumeLook, fit_volume_look
from ..core.volume.voxelize import VOXELIZER_VERSION
from . import volume
from .curves import curves_from_fibers
from .materials import preset_material, uses_osl, volume_scattering_for
from .scene import render_linear, set_cycles
from .sets import cloth_looks

# Camera elevation and azimuth from the warp, then the sun's (deg). Two cameras under
# each of two suns fitted no better (silk's 16 x 16 swatch against its fibers:
# CIEDE2000 6.8 and 5.3 in light_scene's and an unseen light, against 8.4 and 3.5
# with these two views, scripts/bench_swatch_look.py) at twice the renders.
FIT_VIEWS = ((35.0, 30.0, 45.0, 110.0), (65.0, 200.0, 45.0, 110.0))
FIT_SUN_IRRADIANCE = 3.0  # W/m^2
FIT_SKY = 0.25  # grey world radiance
FIT_RESOLUTION = 32
# 8 spp fits the same look as 16 (silk's and cotton's fitted volumes, rendered at 64 spp
# in the fit's two views and five others, within 0.17 CIEDE2000 per view of the
# 16-spp fit's, either way) in 27 % and 19 % less time (docs/measurements.md, stop 34).
FIT_SAMPLES = 8
FIT_DISTANCE_M = 0.05  # orthographic camera's distance from the patch
_KINDS = (
    "objects",
    "cameras",
    "lights",
    "worlds",
    "volumes",
    "hair_curves",
    "materials",
    "node_groups",
    "texts",
    "images",
)  # what a fit makes and removes


def fit_key(
    preset: Preset, cloth: "Fabric | Knit", level: int = 0, refined_to: "int | None" = None
) -> str:
    """Content key of a look's fit over ``cloth`` (a woven fabric or a knit) at volume
    ``level`` (refined to level ``refined_to``'s voxels, ``refine.refined_grid``):
    everything its renders depend on."""
    record = preset_to_dict(preset)
    look = {k: v for k, v in record.items() if k not in ("name", "cloth", "render")}
    # the swatch's size and the representation asked for do not change the fit's renders
    look["render"] = {k: v for k, v in record["render"].items() if k != "representation"}
    return storage.content_key(
        {
            "look": look,
            "cloth": [type(cloth).__name__, cloth_record(cloth)],
            "fit": FIT_VERSION,
            "closure_fit": CLOSURE_FIT_VERSION,  # the fibers' closure the renders shade
            "lod": LOD_VERSION,
            "voxelizer": VOXELIZER_VERSION,
            "level": level if refined_to is None else [level, refined_to],
            "views": FIT_VIEWS,
            "sun": FIT_SUN_IRRADIANCE,
            "sky": FIT_SKY,
            "size": [FIT_RESOLUTION, FIT_SAMPLES],
            "blender": list(bpy.app.version[:2]),
        },
        24,
    )


def look_cloth(preset: Preset) -> "Fabric | Knit":
    """The cloth a look's volumes are fitted on: its knit, its fabric, or its weave's
    pattern at the default counts."""
    return preset.knit or preset.fabric or Fabric(preset.weave)


def volume_look(
    preset: Preset,
    cloth: "Fabric | Knit",
    fit: bool,
    cache_dir=None,
    progress=None,
    level: int = 0,
    patch: "SharedPatch | None" = None,
    refined_to: "int | None" = None,
) -> tuple[tuple[float, float, float], Phase, dict]:
    """Albedo and phase of a volume of ``preset`` over ``cloth`` (a garment's volume
    ``level``, refined to ``refined_to``'s voxels when given; a swatch at level 0), and
    what they came from: fitted to its fibers'
    rendered look at that level (``fitted_volume_look``, cached by content; in
    ``patch``'s scene when given) when ``fit``, else the table's
    (``volume_scattering_for``, the same at every level)."""
    if fit:
        fitted = fitted_volume_look(preset, cloth, cache_dir, progress, level, patch, refined_to)
        record = {"fitted": True, "level": level, **fitted.as_dict()}
        if refined_to is not None:
            record["refined_to"] = refined_to
        return fitted.albedo, Phase("hg", fitted.g), record
    albedo, phase = volume_scattering_for(preset, cache_dir, progress)
    return albedo, phase, {"fitted": False, "albedo": albedo, "g": phase.mean_cosine()}


@dataclass(frozen=True)
class ClothLooks:
    """The volume albedo and phase of each look of a cloth (one for a cloth of one
    look) and what each came from (``volume_look``)."""

    albedos: tuple[tuple[float, float, float], ...]
    phases: tuple[Phase, ...]
    records: tuple[dict, ...]
    mixing: "LookMixing | None" = None  # how intimately a designed cloth's looks mix

    @property
    def designed(self) -> bool:
        """Whether the volumes read the look per voxel (several looks)."""
        return len(self.albedos) > 1

    def vdb_looks(self) -> "tuple[list, list, float] | None":
        """What ``volume.write_vdb`` mixes per voxel: each look's albedo and HG mean
        cosine and the looks' intimacy (None for one look)."""
        if not self.designed:
            return None
        intimacy = self.mixing.intimacy if self.mixing else 0.0
        return [list(a) for a in self.albedos], [p.mean_cosine() for p in self.phases], intimacy

    def record(self) -> dict:
        """What the looks came from, as objects record it."""
        if not self.designed:
            return self.records[0]
        return {"looks": list(self.records), "mixing": self.mixing and self.mixing.as_dict()}


def cloth_volume_looks(
    preset: Preset,
    cloth: "Fabric | Knit | None",
    fit: bool,
    cache_dir=None,
    progress=None,
    level: int = 0,
    refined_to: "int | None" = None,
) -> ClothLooks:
    """``volume_look`` of each look of the cloth (``sets.cloth_looks``) at ``level``
    (refined to ``refined_to``'s voxels when given);
    with the fit, a woven cloth of several looks has their intimacy fitted too
    (``fitted_look_mixing`` on its two most different looks). The fits that are not
    cached render in one scene (``shared_patch``), opened only if one is needed."""
    _, looks = cloth_looks(preset, preset.designs())
    mixes = fit and len(looks) > 1 and isinstance(cloth, Fabric)
    with shared_patch(looks, cloth, cache_dir, level, mixes, refined_to) as patch:
        found = [
            volume_look(look, cloth, fit, cache_dir, progress, level, patch, refined_to)
            for look in looks
        ]
        albedos, phases, records = (tuple(part) for part in zip(*found, strict=True))
        mixing = None
        if mixes:
            spread = np.asarray(albedos)
            apart = np.abs(spread[:, None, :] - spread[None, :, :]).sum(axis=2)
            a, b = np.unravel_index(int(np.argmax(apart)), apart.shape)
            pair = [(looks[k], albedos[k], phases[k].mean_cosine()) for k in (a, b)]
            mixing = fitted_look_mixing(pair, cloth, cache_dir, progress, level, patch, refined_to)
    return ClothLooks(albedos, phases, records, mixing)


def fitted_look_mixing(
    pair: "list[tuple[Preset, tuple, float]]",
    cloth: Fabric,
    cache_dir: "str | None" = None,
    progress: Progress = None,
    level: int = 0,
    patch: "SharedPatch | None" = None,
    refined_to: "int | None" = None,
) -> LookMixing:
    """The intimacy of two looks' mixing in ``cloth``'s volume ``level`` (``pair``: each
    look with its fitted albedo and HG g; the first as the warp, the second as the
    weft): read from the cache, or fitted (``core.volume.look_mixing.fit_intimacy``)
    on this module's renders of the two-look patch (in ``patch``'s scene when given),
    and cached."""
    key = storage.content_key(
        {
            "looks": [[fit_key(look, cloth, level, refined_to), list(a), g] for look, a, g in pair],
            "mixing": MIXING_VERSION,
            "shares": SHARES_VERSION,
        },
        24,
    )
    path = storage.cache_dir(cache_dir) / "look_mixings" / f"{key}.json"

    def fit() -> LookMixing:
        albedos, anisotropies = [list(a) for _, a, _ in pair], [g for _, _, g in pair]
        looks = [look for look, _, _ in pair]
        with _patch_for(patch, looks, cloth, cache_dir, level, True, refined_to) as scene:
            warp, weft = (scene.looks.index(look) for look in looks)
            reference = scene.fiber_rgb(looks=(warp, weft))
            return fit_intimacy(
                reference, lambda t: scene.mixed_rgb(albedos, anisotropies, t), progress
            )

    return remembered_json(path, fit, LookMixing.as_dict, LookMixing.from_dict, "look mixing")


def fitted_volume_look(
    preset: Preset,
    cloth: "Fabric | Knit",
    cache_dir: "str | None" = None,
    progress: Progress = None,
    level: int = 0,
    patch: "SharedPatch | None" = None,
    refined_to: "int | None" = None,
) -> VolumeLook:
    """The look's fitted volume albedo and phase over ``cloth`` at volume ``level``:
    read from the cache, or fitted (``core.volume.volume_look.fit_volume_look`` on
    this module's renders of that level's patch, in ``patch``'s scene when given) and
    cached. A corrupt cache entry is reported and refitted."""
    key = fit_key(preset, cloth, level, refined_to)
    path = storage.cache_dir(cache_dir) / "volume_looks" / f"{key}.json"
    return remembered_json(
        path,
        lambda: _fitted_look(preset, cloth, cache_dir, progress, level, patch, refined_to),
        VolumeLook.as_dict,
        VolumeLook.from_dict,
        "volume look",
    )


def _fitted_look(
    preset: Preset, cloth, cache_dir, progress: Progress, level: int, patch, refined_to=None
):
    """The volume look fitted on this module's renders of the look's patch at ``level``."""
    table_albedo, table_phase = volume_scattering_for(preset, cache_dir)
    with _patch_for(patch, [preset], cloth, cache_dir, level, False, refined_to) as scene:
        look = scene.looks.index(preset)
        reference = scene.fiber_rgb(looks=(look, look))

        def render(albedo: np.ndarray, g: "float | None") -> np.ndarray:
            return scene.volume_rgb(albedo, table_phase if g is None else Phase("hg", g))

        return fit_volume_look(reference, render, table_albedo, table_phase.mean_cosine(), progress)


class SharedPatch:
    """One ``FitPatch`` scene for the fits of a cloth's looks at one level, opened when
    a fit first asks for it (``__call__``) and removed when ``shared_patch`` ends."""

    def __init__(
        self, stack: ExitStack, looks, cloth, cache_dir, level: int, by_set: bool, refined_to
    ):
        self._stack, self._made = stack, None
        self._args = (list(looks), cloth, cache_dir, level, by_set, refined_to)

    def __call__(self) -> "FitPatch":
        if self._made is None:
            self._made = self._stack.enter_context(fit_patch(*self._args))
        return self._made


@contextmanager
def shared_patch(
    looks: "list[Preset]",
    cloth,
    cache_dir=None,
    level: int = 0,
    by_set: bool = False,
    refined_to: "int | None" = None,
) -> Iterator[SharedPatch]:
    """A ``SharedPatch`` of ``looks`` over ``cloth`` at ``level`` (its grid holding
    the sets' shares with ``by_set``, for the looks' mixing; refined to
    ``refined_to``'s voxels when given)."""
    with ExitStack() as stack:
        yield SharedPatch(stack, looks, cloth, cache_dir, level, by_set, refined_to)


@contextmanager
def _patch_for(patch: "SharedPatch | None", looks, cloth, cache_dir, level, by_set, refined_to):
    """``patch``'s scene, or a ``fit_patch`` of ``looks`` for this fit alone."""
    if patch is not None:
        yield patch()
    else:
        with fit_patch(looks, cloth, cache_dir, level, by_set, refined_to) as scene:
            yield scene


class FitPatch:
    """The flat patch of a cloth's ``looks`` in its own scene: its fibers
    (``FlatPatch.fibers``) as two curve objects, the warp's and the weft's
    (``patches.looks_by_set``), each given a look's material per render, and its
    volume ``level`` (variance matched, as a garment's; refined to ``refined_to``'s
    voxels where the patch's yarns lie when given, as a designed garment's level),
    rendered one at a time. With ``by_set`` its grid holds the sets' shares, for the
    volume of two looks mixed."""

    def __init__(
        self,
        scene: bpy.types.Scene,
        looks: "list[Preset]",
        cloth,
        cache_dir,
        folder,
        level: int = 0,
        by_set: bool = False,
        refined_to: "int | None" = None,
    ):
        self.scene, self.looks, self.folder = scene, looks, Path(folder)
        self.cache_dir, self.by_set = cache_dir, by_set
        main = looks[0]
        self.patch = cloth_patch(cloth, main.fiber_type, main.yarn, cache_dir)
        self.target = np.array([0.5 * self.patch.fiber_side()] * 2 + [0.0])
        self.size_m = self.patch.inner_side()
        fibers = looks_by_set(self.patch.fibers())
        self.fibers: dict[int, bpy.types.Object] = {}  # a knit's patch may have one set
        for slot in (0, 1):
            mine = [b for b in fibers if b.fiber_count and int(b.look[0]) == slot]
            if mine:
                curves = curves_from_fibers(mine, f"FC fit fibers {slot}", scene.collection)
                curves.data.materials.append(None)
                self.fibers[slot] = curves
        self._materials: dict[int, bpy.types.Material] = {}
        self.level, self.voxel_m = level, self.patch.finest_voxel_m() * 2.0**level
        self.grid_voxel_m = self.voxel_m  # the voxel of its grid, as refined
        if refined_to is not None:
            self.grid_voxel_m = self.patch.finest_voxel_m() * 2.0**refined_to
        self.names = volume.grids_read(main.volume_law, True)
        self._grid = None
        self.cloud = None  # the volume, written when first rendered
        self.mixed = None

    def grid(self):
        """The level's matched grid over the patch (voxelized once)."""
        if self._grid is None:
            grid = self.patch.matched_level(self.level, self.voxel_m, self.by_set)[0]
            if self.grid_voxel_m < self.voxel_m:
                grid = self.patch.refined(grid, self.grid_voxel_m, self.by_set)
            self._grid = grid
        return self._grid

    def _material(self, look: int) -> bpy.types.Material:
        if look not in self._materials:
            self._materials[look] = preset_material(self.looks[look], self.cache_dir)
        return self._materials[look]

    def _show(self, fibers: bool, volume_object=None) -> None:
        for curves in self.fibers.values():
            curves.hide_render = not fibers
        for cloud in (self.cloud, self.mixed):
            if cloud is not None:
                cloud.hide_render = cloud is not volume_object

    def fiber_rgb(self, views=FIT_VIEWS, looks: tuple[int, int] = (0, 0)) -> np.ndarray:
        """Mean linear RGB of the fibers in each view (V, 3), the warp in look
        ``looks[0]`` and the weft in ``looks[1]`` (indices into ``self.looks``)."""
        for slot, curves in self.fibers.items():
            curves.data.materials[0] = self._material(looks[slot])
        self._show(True)
        return self._render(views)

    def mixed_rgb(self, albedos, anisotropies, intimacy: float, views=FIT_VIEWS) -> np.ndarray:
        """Mean linear RGB of the two-look patch's volume in each view, its voxels'
        looks mixed at ``intimacy`` (``shares.voxel_looks``; a VDB of its own each)."""
        main = self.looks[0]
        path = self.folder / f"mixed-{len(self.scene.collection.objects)}.vdb"
        names = self.names + volume.LOOK_GRIDS
        looks = (albedos, anisotropies, intimacy)
        volume.write_vdb(self.grid(), path, names, {"fiber": main.fiber_type}, looks)
        if self.mixed is not None:
            self.mixed.hide_render = True
        self.mixed = volume.volume_object(path, "FC fit mixed volume", self.scene.collection)
        self.mixed.data.materials.append(
            volume.volume_material(
                "FC fit mixed volume",
                self.grid_voxel_m,
                main.volume_law,
                True,
                shading=main.volume_shading,
                per_voxel_look=True,
            )
        )
        self._show(False, self.mixed)
        return self._render(views)

    def volume_rgb(self, albedo, phase: Phase, views=FIT_VIEWS) -> np.ndarray:
        """Mean linear RGB of the volume with ``albedo`` and ``phase`` in each view
        (the cloth's volume law: its looks share the render settings)."""
        main = self.looks[0]
        if self.cloud is None:
            path = self.folder / "patch.vdb"
            volume.write_vdb(self.grid(), path, self.names, {"fiber": main.fiber_type})
            self.cloud = volume.volume_object(path, "FC fit volume", self.scene.collection)
            self.cloud.data.materials.append(None)
        self.cloud.data.materials[0] = volume.volume_material(
            "FC fit volume",
            self.grid_voxel_m,
            main.volume_law,
            True,
            tuple(float(a) for a in albedo),
            phase,
            main.volume_shading,
        )
        self._show(False, self.cloud)
        return self._render(views)

    def _render(self, views) -> np.ndarray:
        """Mean linear RGB of the patch's inside per view (camera elevation, azimuth,
        sun elevation, azimuth in deg): the orthographic frame kept within the inner
        square of ``size_m`` whatever the azimuth (the frame's foreshortened footprint
        inside its circle)."""
        camera, sun = self.scene.camera, self.scene.objects["FC fit sun"]
        rows = []
        for elevation, azimuth, sun_elevation, sun_azimuth in views:
            sun.rotation_euler = (
                _direction(sun_elevation, sun_azimuth).to_track_quat("Z", "Y").to_euler()
            )
            toward = _direction(elevation, azimuth)
            camera.location = Vector(self.target) + FIT_DISTANCE_M * toward
            camera.rotation_euler = (-toward).to_track_quat("-Z", "Y").to_euler()
            camera.data.ortho_scale = self.size_m / math.sqrt(
                1.0 + 1.0 / math.sin(math.radians(elevation)) ** 2
            )
            rows.append(render_linear(self.scene)[..., :3].reshape(-1, 3).mean(axis=0))
        return np.array(rows, dtype=np.float64)


@contextmanager
def fit_patch(
    looks: "Preset | list[Preset]",
    cloth: "Fabric | Knit",
    cache_dir=None,
    level: int = 0,
    by_set: bool = False,
    refined_to: "int | None" = None,
) -> Iterator[FitPatch]:
    """The ``FitPatch`` of ``looks`` (one look, or a cloth's several: the first is the
    cloth's, whose fiber, yarn and volume law the patch has) at volume ``level`` in a
    scene of its own (a sun, a grey sky above, an orthographic camera, OSL where the
    looks' shaders need it); the scene and everything made for it are removed
    afterwards, the user's scene untouched."""
    looks = [looks] if isinstance(looks, Preset) else list(looks)
    before = {kind: set(getattr(bpy.data, kind)) for kind in _KINDS}
    scene = bpy.data.scenes.new("FiberCloth look fit")
    try:
        with tempfile.TemporaryDirectory() as folder:
            _set_up(scene, looks)
            yield FitPatch(scene, looks, cloth, cache_dir, folder, level, by_set, refined_to)
    finally:
        scene.render.use_persistent_data = False  # frees what Cycles kept
        bpy.data.scenes.remove(scene)
        for kind in _KINDS:
            collection = getattr(bpy.data, kind)
            for block in set(collection) - before[kind]:
                collection.remove(block)


def _set_up(scene: bpy.types.Scene, looks: "list[Preset]") -> None:
    """Cycles at the fit's size, the sun (aimed per view), the sky and the camera."""
    scene.cycles.shading_system = any(
        uses_osl(look, "volume") or uses_osl(look, "curves") for look in looks
    )
    set_cycles(scene, FIT_RESOLUTION, FIT_SAMPLES)
    # Cycles keeps the scene between renders (persistent data: only the camera, sun,
    # a material or which object shows change; the same means, a patch's fiber and
    # volume renders in 3.7-4.3 s instead of 8.8); freed with the fit's scene.
    scene.render.use_persistent_data = True
    scene.render.film_transparent = False
    world = bpy.data.worlds.new("FC fit sky")
    world.use_nodes = True
    _hemisphere_sky(world)
    scene.world = world
    sun = bpy.data.lights.new("FC fit sun", "SUN")
    sun.energy, sun.angle = FIT_SUN_IRRADIANCE, math.radians(2.0)
    scene.collection.objects.link(bpy.data.objects.new("FC fit sun", sun))  # aimed per view
    camera = bpy.data.objects.new("FC fit camera", bpy.data.cameras.new("FC fit camera"))
    camera.data.type = "ORTHO"
    camera.data.clip_start, camera.data.clip_end = 1e-4, 2.0 * FIT_DISTANCE_M
    scene.collection.objects.link(camera)
    scene.camera = camera


def _hemisphere_sky(world: bpy.types.World) -> None:
    """A grey sky of radiance ``FIT_SKY`` above the patch's plane and black below it."""
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = nodes["Background"]
    background.inputs["Color"].default_value = (FIT_SKY,) * 3 + (1,)
    coordinates = nodes.new("ShaderNodeTexCoord")
    axes = nodes.new("ShaderNodeSeparateXYZ")
    above = nodes.new("ShaderNodeMath")
    above.operation = "GREATER_THAN"
    above.inputs[1].default_value = 0.0
    links.new(coordinates.outputs["Generated"], axes.inputs[0])
    links.new(axes.outputs["Z"], above.inputs[0])
    links.new(above.outputs[0], background.inputs["Strength"])


def _direction(elevation_deg: float, azimuth_deg: float) -> Vector:
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return Vector((math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)))
