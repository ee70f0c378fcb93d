"""Render set-ups and pixel readers for the Blender tests and the benchmark scripts
(not shipped: the add-on itself only frames and renders to files)."""

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def render_pixels(bpy, path: Path) -> np.ndarray:
    """Render the scene camera to ``path`` (PNG) and return its pixels, (h, w, 4) in [0, 1]."""
    from fibercloth_addon.blender.scene import render_png

    render_png(path)
    return load_pixels(bpy, path)


def load_pixels(bpy, path: Path) -> np.ndarray:
    """The pixels of an image file, (h, w, 4) in [0, 1], read with Blender's loader."""
    from fibercloth_addon.blender.scene import image_pixels

    return image_pixels(path)


def render_linear() -> np.ndarray:
    """Render the scene camera and return the linear RGBA pixels (h, w, 4) float32."""
    import bpy

    from fibercloth_addon.blender.scene import render_linear as render_scene

    return render_scene(bpy.context.scene)


def emission_material(name: str, strength: float):
    """A white emission material of ``strength`` (0: an absorber that shows nothing)."""
    from fibercloth_addon.blender.fiber_shaders import fresh_material

    material, tree = fresh_material(name)
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = strength
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(emission.outputs[0], out.inputs["Surface"])
    return material


def black_material():
    """A material that absorbs everything (black fibers for transmission tests)."""
    return emission_material("FC Black", 0.0)


def setup_backlit(objects: Sequence, resolution: int = 128, samples: int = 16, crop: float = 0.6):
    """A transmission set-up: orthographic camera looking down -z at the central
    ``crop`` of the objects' extent, a uniform emitting plane (radiance 1) below them,
    black world. Pixel values are then the transmitted fraction of light."""
    import bpy

    from fibercloth_addon.blender.scene import (
        objects_bounds,
        scene_object,
        set_background,
        set_cycles,
    )

    scene = bpy.context.scene
    low, high = objects_bounds(objects)
    center = 0.5 * (low + high)
    size = float(np.max((high - low)[:2]))
    cam_data = bpy.data.cameras.get("FC Backlit Camera") or bpy.data.cameras.new(
        "FC Backlit Camera"
    )
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = crop * size
    cam_data.clip_start = 1e-6
    cam_data.clip_end = 10.0 * size
    camera = scene_object("FC Backlit Camera", cam_data)
    camera.location = (center[0], center[1], high[2] + size)
    camera.rotation_euler = (0.0, 0.0, 0.0)
    scene.camera = camera
    mesh = bpy.data.meshes.get("FC Backlight") or bpy.data.meshes.new("FC Backlight")
    if not mesh.vertices:
        mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    plane = scene_object("FC Backlight", mesh)
    plane.location = (center[0], center[1], low[2] - 0.5 * size)
    plane.scale = (2 * size, 2 * size, 1.0)
    mesh.materials.clear()
    mesh.materials.append(emission_material("FC Backlight", 1.0))
    set_background(scene, (0.0, 0.0, 0.0), 0.0)
    set_cycles(scene, resolution, samples)
    scene.view_settings.view_transform = "Standard"
    return camera


def match_reference_settings(scene, bounces: int = 64) -> None:
    """Cycles settings the reference renderer shares: a 1-pixel box filter and
    ``bounces`` of every kind (the reference follows paths until Russian roulette)."""
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 1.0
    for kind in ("max", "diffuse", "glossy", "transmission", "transparent_max", "volume"):
        setattr(scene.cycles, f"{kind}_bounces", bounces)
    scene.cycles.caustics_reflective = scene.cycles.caustics_refractive = True
    scene.cycles.blur_glossy = 0.0
    scene.cycles.sample_clamp_direct = scene.cycles.sample_clamp_indirect = 0.0


def uniform_scale(obj) -> float:
    """The object's world scale as one factor (the cube root of its matrix's
    determinant): what a curve's radius is multiplied by in the world."""
    return float(np.cbrt(abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3]))))


def reference_scene(tables: dict, samples: int = 64, max_depth: int = 64, seed: int = 0):
    """The Blender scene as the reference renderer's ``ReferenceScene``: every Curves
    object (world-space points and radii), its material's BCSDF from ``tables``
    (material name -> ``TableBCSDF``), the scene camera and resolution, the first sun
    and the world's uniform colour; rendered with ``samples`` per pixel and at most
    ``max_depth`` scattering events (``match_reference_settings`` bounces + 1)."""
    import bpy

    from fibercloth_dev.reference.scene import ReferenceScene

    scene = bpy.context.scene
    bpy.context.view_layer.update()
    points, radius, sizes, curve_table, order = [], [], [], [], []
    for obj in scene.objects:
        if obj.type != "CURVES" or obj.hide_render:
            continue
        data = obj.data
        local = np.empty(len(data.points) * 3, np.float32)
        data.position_data.foreach_get("vector", local)
        m = np.array(obj.matrix_world)
        points.append(local.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3])
        r = np.empty(len(data.points), np.float32)
        data.attributes["radius"].data.foreach_get("value", r)
        radius.append(r * uniform_scale(obj))
        offsets = np.empty(len(data.curves) + 1, np.int32)
        data.curve_offset_data.foreach_get("value", offsets)
        sizes.append(np.diff(offsets))
        name = data.materials[0].name
        if name not in order:
            order.append(name)
        curve_table.append(np.full(len(data.curves), order.index(name)))
    if not points:
        raise ValueError("reference_scene: the scene has no Curves objects")
    camera = scene.camera
    sun = next(o for o in scene.objects if o.type == "LIGHT" and o.data.type == "SUN")
    sun_matrix = np.array(sun.matrix_world)[:3, :3]
    if scene.world.node_tree is None:  # a world without nodes (4.2 makes new ones so)
        world = np.array(scene.world.color[:3])
    else:
        background = scene.world.node_tree.nodes["Background"].inputs
        strength = background["Strength"].default_value
        world = np.array(background["Color"].default_value[:3]) * strength
    return ReferenceScene(
        points=np.concatenate(points).astype(np.float64),
        radius=np.concatenate(radius).astype(np.float64),
        curve_sizes=np.concatenate(sizes),
        curve_table=np.concatenate(curve_table),
        tables=[tables[name] for name in order],
        camera_to_world=np.array(camera.matrix_world.normalized()),
        camera_type=camera.data.type,
        camera_size=camera.data.ortho_scale if camera.data.type == "ORTHO" else camera.data.angle,
        width=scene.render.resolution_x,
        height=scene.render.resolution_y,
        sun_direction=sun_matrix[:, 2] / np.linalg.norm(sun_matrix[:, 2]),
        sun_irradiance=np.array(sun.data.color) * sun.data.energy,
        sun_angle=0.5 * sun.data.angle,
        background=world,
        samples=samples,
        max_depth=max_depth,
        seed=seed,
    )


def fiber_layers(objects: Sequence, pitch: float, spacing: float, layers: int = 2):
    """Replace the fibers of ``objects`` (Curves; the first keeps its material, the
    rest are hidden from renders) by ``layers`` layers of straight parallel fibers
    along x across the objects' bounds: centres ``pitch`` fiber diameters apart in a
    layer, each layer ``spacing`` diameters below the last and shifted half a pitch
    (a known packing in place of a yarn's, for splitting a renderer's error from the
    geometry's). The fibers keep the first fiber's radius; returns that object."""
    import bpy

    from fibercloth_addon.blender.scene import objects_bounds

    curves = [o for o in objects if o.type == "CURVES"]
    if not curves:
        raise ValueError("fiber_layers: no Curves object")
    low, high = objects_bounds(curves)
    first = curves[0]
    local_radius = float(first.data.attributes["radius"].data[0].value)
    radius = local_radius * uniform_scale(first)
    diameter = 2.0 * radius
    ys = np.arange(low[1], high[1], pitch * diameter)
    xs = np.linspace(low[0], high[0], 64)
    paths = [
        np.column_stack(
            [xs, np.full_like(xs, y + 0.5 * pitch * diameter * (k % 2)), np.full_like(xs, z)]
        )
        for k in range(layers)
        for z in [high[2] - radius - k * spacing * diameter]
        for y in ys
    ]
    data = bpy.data.hair_curves.new(first.data.name + " layers")
    data.add_curves([len(xs)] * len(paths))
    world = np.concatenate(paths)
    inverse = np.array(first.matrix_world.inverted())
    local = world @ inverse[:3, :3].T + inverse[:3, 3]
    data.position_data.foreach_set("vector", local.astype(np.float32).ravel())
    radii = data.attributes.get("radius") or data.attributes.new("radius", "FLOAT", "POINT")
    radii.data.foreach_set("value", np.full(len(world), local_radius, np.float32))
    for name, kind, value in (("fiber_ply", "INT", 1), ("fiber_random", "FLOAT", 0.5)):
        attribute = data.attributes.new(name, kind, "CURVE")
        attribute.data.foreach_set("value", np.full(len(paths), value))
    data.materials.append(first.data.materials[0])
    first.data = data
    for other in curves[1:]:
        other.hide_render = True
    return first
