"""Scripting API: what the operators do, callable from Python and ``blender --background``.

    from fibercloth_addon.blender import api
    objs = api.build_swatch(fiber="silk", dye="disperse_orange_3", depth_of_shade=0.01)
    api.setup_render(objs, resolution=256, samples=32)
    api.render_png("/tmp/swatch.png")
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Optional

import bpy
import numpy as np

from ..core.closure import HairClosureParams, physical_hair_params
from ..core.dyes import Dye
from ..core.fibers import FiberSpec, get_fiber
from ..core.paths import as_polyline
from ..core.validation import check_real
from ..core.weave import Weave
from ..core.yarn import FiberBundle, YarnSpec, default_yarn, yarn_bundles
from .curves import curves_from_fibers
from .shading import hair_material

Progress = Optional[Callable[[float], None]]


def material_name(fiber: FiberSpec, dye: "str | Dye | None", depth_of_shade: float) -> str:
    """Material name for a fiber/dye/shade combination, e.g. 'FC silk disperse_orange_3 1.00%'."""
    if dye is None:
        return f"FC {fiber.name} undyed"
    dye_name = dye if isinstance(dye, str) else dye.name
    return f"FC {fiber.name} {dye_name} {depth_of_shade * 100:.2f}%"


def generate_yarn(paths: Sequence[object], fiber: "str | FiberSpec" = "silk",
                  dye: "str | Dye | None" = None, depth_of_shade: float = 0.0,
                  yarn: Optional[YarnSpec] = None, name: str = "FiberYarn", seed: int = 0,
                  progress: Progress = None) -> bpy.types.Object:
    """One Curves object holding the fibers (and hair flyaways) of a yarn along each
    polyline in ``paths`` (m).

    All inputs are validated, and all fibers generated, before anything is added to
    the scene.
    """
    spec = get_fiber(fiber)
    params = physical_hair_params(spec, dye, depth_of_shade)
    bundles = yarn_set_bundles(paths, spec, yarn or default_yarn(spec.name), seed, progress)
    return _yarn_object(bundles, name, material_name(spec, dye, depth_of_shade), params)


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


def _yarn_object(bundles: Sequence[FiberBundle], name: str, material: str,
                 params: HairClosureParams) -> bpy.types.Object:
    obj = curves_from_fibers(bundles, name)
    obj.data.materials.append(hair_material(material, params))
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
                 progress: Progress = None) -> list[bpy.types.Object]:
    """Warp and weft Curves objects of a woven swatch (plain weave unless ``weave``
    says otherwise; the fiber's default yarn unless ``yarn`` is given), sharing one
    material."""
    spec = get_fiber(fiber)
    yarn = yarn or default_yarn(spec.name)
    weave = weave or swatch_weave(spec, yarn)
    params = physical_hair_params(spec, dye, depth_of_shade)

    def half(fraction_offset: float) -> Progress:
        return (lambda f: progress(fraction_offset + 0.5 * f)) if progress else None

    # Both yarn sets are generated before either object exists: a failure leaves nothing.
    warp = yarn_set_bundles(weave.warp_paths(), spec, yarn, seed=0, progress=half(0.0))
    weft = yarn_set_bundles(weave.weft_paths(), spec, yarn, seed=10_000, progress=half(0.5))
    material = material_name(spec, dye, depth_of_shade)
    return [_yarn_object(warp, f"{name}_warp", material, params),
            _yarn_object(weft, f"{name}_weft", material, params)]


def objects_bounds(objects: Sequence[bpy.types.Object]) -> tuple[np.ndarray, np.ndarray]:
    """World-space axis-aligned bounds (min, max) of the objects' bounding boxes (m)."""
    corners = np.array([tuple(obj.matrix_world @ _vec(c)) for obj in objects for c in obj.bound_box])
    return corners.min(axis=0), corners.max(axis=0)


def _vec(corner: Sequence[float]):
    from mathutils import Vector
    return Vector(corner)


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
    camera = bpy.data.objects.get("FC Camera") or bpy.data.objects.new("FC Camera", cam_data)
    if camera.name not in scene.collection.objects:
        scene.collection.objects.link(camera)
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
    sun = bpy.data.objects.get("FC Sun") or bpy.data.objects.new("FC Sun", sun_data)
    if sun.name not in scene.collection.objects:
        scene.collection.objects.link(sun)
    sun.rotation_euler = (math.radians(40.0), 0.0, math.radians(120.0))

    world = scene.world or bpy.data.worlds.new("FC World")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    background = world.node_tree.nodes.get("Background")
    if background:
        background.inputs["Color"].default_value = (0.08, 0.09, 0.11, 1.0)
        background.inputs["Strength"].default_value = 1.0

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.seed = 0
    scene.cycles_curves.shape = "THICK"
    scene.render.resolution_x = resolution
    scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    return camera


def render_png(filepath: str) -> str:
    """Render the scene camera with Cycles to a PNG at ``filepath``; returns the path."""
    scene = bpy.context.scene
    scene.render.filepath = filepath
    bpy.ops.render.render(write_still=True)
    return filepath
