"""Scripting API: what the operators do, callable from Python and ``blender --background``.

    from fibercloth_addon.blender import api
    objs = api.build_swatch(fiber="silk", dye="disperse_orange_3", depth_of_shade=0.01)
    api.setup_render(objs, resolution=256, samples=32)
    api.render_png("/tmp/swatch.png")
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Optional

import bpy
import numpy as np

from ..core import fit
from ..core.bcsdf import cached_table, default_cache_dir, volume_scattering
from ..core.closure import physical_hair_params
from ..core.crosssection import DEFAULT_SECTION
from ..core.dyes import Dye, absorption_coefficient, dye_name
from ..core.fibers import FiberSpec, get_fiber
from ..core.paths import as_polyline
from ..core.validation import check_real
from ..core.voxelize import VOXELIZER_VERSION, fiber_segments, subvoxels_for, voxelize
from ..core.weave import Weave
from ..core.yarn import FiberBundle, YarnSpec, default_yarn, yarn_bundles
from . import volume
from .curves import curves_from_fibers
from .shading import fitted_material, fresh_material, hair_material

Progress = Optional[Callable[[float], None]]


def material_name(fiber: FiberSpec, dye: "str | Dye | None", depth_of_shade: float) -> str:
    """Material name for a fiber/dye/shade combination, e.g. 'FC silk disperse_orange_3 1.00%'."""
    if dye is None:
        return f"FC {fiber.name} undyed"
    return f"FC {fiber.name} {dye_name(dye)} {depth_of_shade * 100:.2f}%"


def generate_yarn(paths: Sequence[object], fiber: "str | FiberSpec" = "silk",
                  dye: "str | Dye | None" = None, depth_of_shade: float = 0.0,
                  yarn: Optional[YarnSpec] = None, name: str = "FiberYarn", seed: int = 0,
                  progress: Progress = None, closure: str = "physical",
                  quality: str = "draft", cross_section: Optional[str] = None,
                  shading: str = "svm") -> bpy.types.Object:
    """One Curves object holding the fibers (and hair flyaways) of a yarn along each
    polyline in ``paths`` (m), with the ``closure`` material (see ``fiber_material``).

    All inputs are validated, and all fibers generated, before anything is added to
    the scene.
    """
    spec = get_fiber(fiber)
    physical_hair_params(spec, dye, depth_of_shade)             # validates the dye inputs
    bundles = yarn_set_bundles(paths, spec, yarn or default_yarn(spec.name), seed, progress)
    material = fiber_material(spec, dye, depth_of_shade, closure, quality, cross_section, shading)
    return _yarn_object(bundles, name, material)


def fiber_material(fiber: "str | FiberSpec", dye: "str | Dye | None", depth_of_shade: float,
                   closure: str = "physical", quality: str = "draft",
                   cross_section: Optional[str] = None, shading: str = "svm") -> bpy.types.Material:
    """The fibers' material. ``closure='physical'``: Principled Hair (Huang) from the
    measured values. ``'fitted'``: the Chiang closure fitted to the fiber's baked
    table (``quality`` of the bake; both the table and the fit are cached by their
    inputs), as native nodes or the OSL shader (``shading``; OSL needs the scene's OSL
    shading system); the fit's and the physical default's errors are kept on the
    material."""
    spec = get_fiber(fiber)
    name = material_name(spec, dye, depth_of_shade)
    physical = physical_hair_params(spec, dye, depth_of_shade)
    if closure == "physical":
        return hair_material(name, physical)
    if closure != "fitted":
        raise ValueError(f"closure must be 'physical' or 'fitted', got {closure!r}")
    section = cross_section or DEFAULT_SECTION[spec.name]
    table, result = fit.fit_fiber(spec, dye, depth_of_shade, section, quality)
    material = fitted_material(f"{name} fitted" + (" osl" if shading == "osl" else ""), result.params,
                               shading=shading)
    material["fibercloth_bake"] = {"fiber": spec.name, "dye": dye_name(dye),
                                   "depth_of_shade": depth_of_shade, "cross_section": section,
                                   "quality": quality if isinstance(quality, str) else "custom"}
    material["fibercloth_fit_error"] = result.error
    material["fibercloth_default_error"] = result.default_error
    material["fibercloth_bake_cache"] = table.meta["cache"]
    material["fibercloth_fit_cache"] = result.cache
    return material


def yarn_set_bundles(paths: Sequence[object], fiber: FiberSpec, yarn: YarnSpec, seed: int,
                     progress: Progress = None) -> list[FiberBundle]:
    """Fiber bundles of a yarn along each polyline (seed + i for the i-th); validates
    every path first, naming the bad one."""
    polylines = [as_polyline(p, f"paths[{i}]") for i, p in enumerate(paths)]
    if not polylines:
        raise ValueError("paths is empty: give at least one polyline")
    bundles = []
    for i, polyline in enumerate(polylines):
        bundles.extend(yarn_bundles(polyline, yarn, fiber.radius_m, seed=seed + i))
        if progress:
            progress((i + 1) / len(polylines))
    return bundles


def _yarn_object(bundles: Sequence[FiberBundle], name: str, material: bpy.types.Material) -> bpy.types.Object:
    obj = curves_from_fibers(bundles, name)
    obj.data.materials.append(material)
    return obj


def default_path(length_m: float = 5e-3, origin: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """A straight path along +x of ``length_m`` starting at ``origin`` (m)."""
    start = np.asarray(origin, dtype=np.float64)
    return np.stack([start, start + np.array([length_m, 0.0, 0.0])])


def swatch_weave(fiber: "str | FiberSpec", yarn: YarnSpec, warps: int = 4, wefts: int = 4,
                 pattern: str = "plain") -> Weave:
    """A weave whose spacing and crimp follow the yarn's radius: yarns 1.75 yarn
    diameters apart, crimp amplitude 1.05 yarn radii (no interpenetration)."""
    r = yarn.yarn_radius_m(get_fiber(fiber).radius_m)
    return Weave(pattern=pattern, warps=warps, wefts=wefts, spacing_m=3.5 * r, crimp_m=1.05 * r)


def build_swatch(fiber: "str | FiberSpec" = "silk", dye: "str | Dye | None" = "disperse_orange_3",
                 depth_of_shade: float = 0.01, yarn: Optional[YarnSpec] = None,
                 weave: Optional[Weave] = None, name: str = "FiberSwatch",
                 progress: Progress = None, closure: str = "physical",
                 quality: str = "draft", cross_section: Optional[str] = None,
                 shading: str = "svm") -> list[bpy.types.Object]:
    """Warp and weft Curves objects of a woven swatch (plain weave unless ``weave``
    says otherwise; the fiber's default yarn unless ``yarn`` is given), sharing one
    material (``closure``, ``quality``, ``shading``: see ``fiber_material``)."""
    spec = get_fiber(fiber)
    physical_hair_params(spec, dye, depth_of_shade)             # validates the dye inputs
    warp, weft = swatch_bundles(spec, yarn, weave, progress)
    material = fiber_material(spec, dye, depth_of_shade, closure, quality, cross_section, shading)
    return [_yarn_object(warp, f"{name}_warp", material),
            _yarn_object(weft, f"{name}_weft", material)]


def swatch_bundles(fiber: "str | FiberSpec", yarn: Optional[YarnSpec] = None, weave: Optional[Weave] = None,
                   progress: Progress = None) -> tuple[list[FiberBundle], list[FiberBundle]]:
    """Warp and weft fiber bundles of a swatch, both generated before anything is built
    (a failure leaves nothing); the same seeds for curves and volumes."""
    spec = get_fiber(fiber)
    yarn = yarn or default_yarn(spec.name)
    weave = weave or swatch_weave(spec, yarn)

    def half(fraction_offset: float) -> Progress:
        return (lambda f: progress(fraction_offset + 0.5 * f)) if progress else None

    warp = yarn_set_bundles(weave.warp_paths(), spec, yarn, seed=0, progress=half(0.0))
    weft = yarn_set_bundles(weave.weft_paths(), spec, yarn, seed=10_000, progress=half(0.5))
    return warp, weft


def volume_voxel_size(fiber: "str | FiberSpec", yarn: YarnSpec) -> float:
    """Default voxel size (m): a quarter of the yarn radius, and at least three fiber
    diameters so every voxel has sub-voxels for the variance (``subvoxels_for``)."""
    spec = get_fiber(fiber)
    return max(yarn.yarn_radius_m(spec.radius_m) / 4.0, 3.0 * 2.0 * spec.radius_m)


def build_swatch_volume(fiber: "str | FiberSpec" = "silk", dye: "str | Dye | None" = "disperse_orange_3",
                        depth_of_shade: float = 0.01, yarn: Optional[YarnSpec] = None,
                        weave: Optional[Weave] = None, law: str = "gamma", shading: str = "svm",
                        directional: bool = True, voxel_size_m: Optional[float] = None,
                        albedo: Optional[Sequence[float]] = None, anisotropy: Optional[float] = None,
                        directory: "str | None" = None, name: str = "FiberSwatchVolume",
                        progress: Progress = None) -> bpy.types.Object:
    """The swatch of ``build_swatch`` as a structured volume: its fibers voxelized
    (mean and variance of extinction at the fiber-diameter sub-voxel scale, orientation
    tensor), written to a VDB and shaded with the gamma law (or Beer-Lambert).

    The VDB is named by a content hash of its inputs and re-used when present
    (``obj["fibercloth_cache"]`` says "hit" or "miss"). It goes to ``directory``,
    else ``//fibercloth_volumes`` beside a saved .blend, else the cache folder.
    Albedo and anisotropy come from the fiber's baked BCSDF table when one is cached
    (``bcsdf.volume_scattering``), else from the arguments (default: the absorption
    of the dye only, isotropic).
    """
    spec = get_fiber(fiber)
    yarn = yarn or default_yarn(spec.name)
    weave = weave or swatch_weave(spec, yarn)
    h = check_real("voxel_size_m", voxel_size_m, 0.0, 1.0, low_open=True) if voxel_size_m else \
        volume_voxel_size(spec, yarn)
    k = subvoxels_for(h, 2.0 * spec.radius_m)
    names = volume.grids_read(law, directional)
    key = _content_key({"fiber": spec.name, "fiber_radius_m": spec.radius_m, "yarn": yarn.as_dict(),
                        "weave": [weave.pattern, weave.warps, weave.wefts, weave.spacing_m, weave.crimp_m,
                                  weave.samples_per_crossing],
                        "voxel_size_m": h, "subvoxels": k, "grids": names,
                        "voxelizer": VOXELIZER_VERSION})
    folder = Path(bpy.path.abspath(directory)) if directory else (
        Path(bpy.path.abspath("//fibercloth_volumes")) if bpy.data.filepath else default_cache_dir() / "volumes")
    path = folder / f"{name}-{key}.vdb"
    status = "hit" if path.exists() else "miss"
    if status == "miss":
        warp, weft = swatch_bundles(spec, yarn, weave, progress)
        grid = voxelize(fiber_segments(warp + weft), voxel_size_m=h, subvoxels=k)
        volume.write_vdb(grid, path, names, {"fibercloth_key": key, "fiber": spec.name})
    scatter_albedo, g = _volume_scattering(spec, dye, depth_of_shade, albedo, anisotropy)
    material = volume.volume_material(f"FC volume {law} {shading} {spec.name}", h, law, directional,
                                      scatter_albedo, g, shading)
    obj = volume.volume_object(path, name)
    obj.data.materials.append(material)
    obj["fibercloth_cache"] = status
    obj["fibercloth_voxel_size_m"] = h
    obj["fibercloth_subvoxels"] = k
    return obj


def _volume_scattering(fiber: FiberSpec, dye, depth_of_shade: float, albedo, anisotropy):
    """Albedo and g: given, else from a cached table, else the single-pass survival
    exp(-mu_a chord) of the dye (1 undyed) and isotropic scattering."""
    table = cached_table(fiber, dye, depth_of_shade)
    if table is not None:
        fallback = volume_scattering(table)
    elif dye is None:
        fallback = ((1.0, 1.0, 1.0), 0.0)
    else:
        a = absorption_coefficient(dye, depth_of_shade, fiber)
        fallback = (tuple(float(x) for x in np.exp(-a.rgb * a.rgb_path_length_m)), 0.0)
    return (tuple(albedo) if albedo is not None else fallback[0],
            float(anisotropy) if anisotropy is not None else fallback[1])


def _content_key(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def scene_fitted_materials(scene: "bpy.types.Scene | None" = None) -> list[bpy.types.Material]:
    """Fitted FiberCloth materials that objects in ``scene`` use (each once)."""
    scene = scene or bpy.context.scene
    seen: dict[str, bpy.types.Material] = {}
    for obj in scene.objects:
        for material in getattr(obj.data, "materials", []) or []:
            if material is not None and "fibercloth_bake" in material:
                seen.setdefault(material.name, material)
    return list(seen.values())


def bake_scene(scene: "bpy.types.Scene | None" = None, progress: Progress = None) -> list[dict]:
    """Bake and refit exactly the tables the scene's fitted materials use (cache hits
    reported); rebuilds each material in place. Returns one record per material."""
    materials = scene_fitted_materials(scene)
    records = []
    for k, material in enumerate(materials):
        inputs = dict(material["fibercloth_bake"])
        if inputs["quality"] == "custom":
            records.append({"material": material.name, "skipped": "custom bake quality"})
            continue
        rebuilt = fiber_material(inputs["fiber"], inputs["dye"], inputs["depth_of_shade"], "fitted",
                                 inputs["quality"], inputs["cross_section"])
        records.append({"material": rebuilt.name, "bake": rebuilt["fibercloth_bake_cache"],
                        "fit": rebuilt["fibercloth_fit_cache"], "fit_error": rebuilt["fibercloth_fit_error"]})
        if progress:
            progress((k + 1) / len(materials))
    return records


def fiber_pixels(fiber: "str | FiberSpec", center: Sequence[float],
                 scene: "bpy.types.Scene | None" = None) -> float:
    """How many pixels a fiber's diameter covers at ``center`` (m) seen from the scene
    camera at the render resolution (inf without a camera)."""
    scene = scene or bpy.context.scene
    camera = scene.camera
    if camera is None:
        return math.inf
    bpy.context.view_layer.update()
    distance = float(np.linalg.norm(np.array(camera.matrix_world.translation) - np.asarray(center, float)))
    width_px = scene.render.resolution_x * scene.render.resolution_percentage / 100.0
    data = camera.data
    if data.type == "ORTHO":
        metres_per_pixel = data.ortho_scale / width_px
    else:
        metres_per_pixel = 2.0 * distance * math.tan(0.5 * data.angle) / width_px
    return 2.0 * get_fiber(fiber).radius_m / max(metres_per_pixel, 1e-30)


def choose_representation(fiber: "str | FiberSpec", center: Sequence[float],
                          scene: "bpy.types.Scene | None" = None, threshold_px: float = 0.5) -> str:
    """'volume' when a fiber covers under ``threshold_px`` pixels from the scene camera
    (cloth at a distance), else 'curves'."""
    return "volume" if fiber_pixels(fiber, center, scene) < threshold_px else "curves"


def objects_bounds(objects: Sequence[bpy.types.Object]) -> tuple[np.ndarray, np.ndarray]:
    """World-space axis-aligned bounds (min, max) of the objects' bounding boxes (m)."""
    bpy.context.view_layer.update()          # fresh matrix_world for new objects
    corners = np.array([tuple(obj.matrix_world @ _vec(c)) for obj in objects for c in obj.bound_box])
    return corners.min(axis=0), corners.max(axis=0)


def _vec(corner: Sequence[float]):
    from mathutils import Vector
    return Vector(corner)


def _scene_object(name: str, data: bpy.types.ID) -> bpy.types.Object:
    """The object ``name`` (created with ``data`` if missing), linked to the scene."""
    scene = bpy.context.scene
    obj = bpy.data.objects.get(name) or bpy.data.objects.new(name, data)
    if obj.name not in scene.collection.objects:
        scene.collection.objects.link(obj)
    return obj


def _background(scene: bpy.types.Scene, colour: Sequence[float], strength: float) -> None:
    world = scene.world or bpy.data.worlds.new("FC World")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    background = world.node_tree.nodes.get("Background")
    if background:
        background.inputs["Color"].default_value = (*colour, 1.0)
        background.inputs["Strength"].default_value = strength


def _cycles(scene: bpy.types.Scene, resolution: int, samples: int) -> None:
    """Cycles CPU, fixed seed, no denoising, round thick curves, ray-marched volumes
    (on the fiber volumes, extinction ~1e5 /m, they gave the same transmitted light as
    null scattering, 0.2496 against 0.2495 on the backlit swatch, in 1/20 of the time)."""
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.seed = 0
    scene.cycles_curves.shape = "THICK"
    scene.cycles.volume_biased = True
    scene.cycles.volume_bounces = 4          # fibers scatter many times: one bounce is too dark
    scene.render.resolution_x = scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100


def _emission_material(name: str, strength: float) -> bpy.types.Material:
    """A white emission material of ``strength`` (0: an absorber that shows nothing)."""
    material, tree = fresh_material(name)
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = strength
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs[0], out.inputs["Surface"])
    return material


def setup_render(objects: Sequence[bpy.types.Object], resolution: int = 256, samples: int = 32,
                 elevation_deg: float = 50.0, azimuth_deg: float = -35.0,
                 zoom: float = 1.0) -> bpy.types.Object:
    """Camera, lights and Cycles CPU settings framing ``objects`` (``zoom`` > 1 moves
    the camera closer to their centre); returns the camera.

    Clipping is set from the scene size, so true-scale fibers (micrometres) render.
    """
    from mathutils import Vector

    scene = bpy.context.scene
    low, high = objects_bounds(objects)
    center = 0.5 * (low + high)
    size = float(np.max(high - low))

    cam_data = bpy.data.cameras.get("FC Camera") or bpy.data.cameras.new("FC Camera")
    cam_data.lens = 50.0
    cam_data.clip_start = size * 1e-3
    cam_data.clip_end = size * 100.0
    camera = _scene_object("FC Camera", cam_data)
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    direction = Vector((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))
    # 50 mm lens on a 36 mm sensor: half field of view atan(18/50); fit the swatch.
    distance = 0.62 * size / math.tan(math.atan(18.0 / 50.0)) / check_real("zoom", zoom, 0.0, 1e3, low_open=True)
    camera.location = Vector(center) + direction * distance
    camera.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera

    sun_data = bpy.data.lights.get("FC Sun") or bpy.data.lights.new("FC Sun", "SUN")
    sun_data.energy = 4.0
    sun_data.angle = math.radians(2.0)
    _scene_object("FC Sun", sun_data).rotation_euler = (math.radians(40.0), 0.0, math.radians(120.0))
    _background(scene, (0.08, 0.09, 0.11), 1.0)
    _cycles(scene, resolution, samples)
    scene.render.image_settings.file_format = "PNG"
    return camera


def setup_backlit(objects: Sequence[bpy.types.Object], resolution: int = 128, samples: int = 16,
                  crop: float = 0.6) -> bpy.types.Object:
    """A transmission set-up: orthographic camera looking down -z at the central
    ``crop`` of the objects' extent, a uniform emitting plane (radiance 1) below them,
    black world. Pixel values are then the transmitted fraction of light."""
    scene = bpy.context.scene
    low, high = objects_bounds(objects)
    center = 0.5 * (low + high)
    size = float(np.max((high - low)[:2]))
    cam_data = bpy.data.cameras.get("FC Backlit Camera") or bpy.data.cameras.new("FC Backlit Camera")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = crop * size
    cam_data.clip_start = 1e-6
    cam_data.clip_end = 10.0 * size
    camera = _scene_object("FC Backlit Camera", cam_data)
    camera.location = (center[0], center[1], high[2] + size)
    camera.rotation_euler = (0.0, 0.0, 0.0)
    scene.camera = camera
    mesh = bpy.data.meshes.get("FC Backlight") or bpy.data.meshes.new("FC Backlight")
    if not mesh.vertices:
        mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    plane = _scene_object("FC Backlight", mesh)
    plane.location = (center[0], center[1], low[2] - 0.5 * size)
    plane.scale = (2 * size, 2 * size, 1.0)
    mesh.materials.clear()
    mesh.materials.append(_emission_material("FC Backlight", 1.0))
    _background(scene, (0.0, 0.0, 0.0), 0.0)
    _cycles(scene, resolution, samples)
    scene.view_settings.view_transform = "Standard"
    return camera


def black_material() -> bpy.types.Material:
    """A material that absorbs everything (black fibers for transmission tests)."""
    return _emission_material("FC Black", 0.0)


def render_pixels() -> np.ndarray:
    """Render the scene camera and return the linear RGBA pixels (h, w, 4) float32."""
    scene = bpy.context.scene
    bpy.ops.render.render()
    image = bpy.data.images["Render Result"]
    path = str(Path(bpy.app.tempdir) / "fibercloth_render.exr")
    settings = scene.render.image_settings
    previous = settings.file_format
    settings.file_format = "OPEN_EXR"
    try:
        image.save_render(path)
    finally:
        settings.file_format = previous
    loaded = bpy.data.images.load(path)
    pixels = np.empty(len(loaded.pixels), dtype=np.float32)
    loaded.pixels.foreach_get(pixels)
    shape = (loaded.size[1], loaded.size[0], 4)
    bpy.data.images.remove(loaded)
    return pixels.reshape(shape)


def render_png(filepath: str) -> str:
    """Render the scene camera with Cycles to a PNG at ``filepath``; returns the path."""
    scene = bpy.context.scene
    scene.render.filepath = filepath
    scene.render.image_settings.file_format = "PNG"
    bpy.ops.render.render(write_still=True)
    return filepath
