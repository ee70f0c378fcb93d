"""Scenes for the garment demo and benchmark (bpy): a piece of cloth draped by Blender's
cloth simulation over a sphere, a folded scarf-sized sheet, a camera aimed at a point,
and the lights."""

from __future__ import annotations

import math

import numpy as np


def draped_cloth(size_m: float = 0.15, sphere_radius_m: float = 0.045, frames: int = 40):
    """A square grid of ``size_m`` (40 x 40 quads, UV mapped) dropped by the cloth
    simulation onto a sphere (collision distances 1 mm, fitting the scale) and stepped
    to ``frames``; returns (cloth, sphere) objects."""
    import bpy

    bpy.ops.mesh.primitive_uv_sphere_add(radius=sphere_radius_m, segments=48, ring_count=24)
    sphere = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    bpy.ops.object.modifier_add(type="COLLISION")
    sphere.collision.thickness_outer = 1e-3
    bpy.ops.mesh.primitive_grid_add(
        x_subdivisions=40, y_subdivisions=40, size=size_m, location=(0, 0, sphere_radius_m * 1.2)
    )
    cloth = bpy.context.active_object
    cloth.rotation_euler = (0.0, 0.0, math.radians(30.0))
    bpy.ops.object.shade_smooth()
    bpy.ops.object.modifier_add(type="CLOTH")
    settings = cloth.modifiers["Cloth"]
    settings.collision_settings.distance_min = 1e-3
    settings.collision_settings.self_distance_min = 1e-3
    settings.point_cache.frame_end = frames
    for frame in range(1, frames + 1):
        bpy.context.scene.frame_set(frame)
    return cloth, sphere


def folded_scarf(width_m: float, length_m: float, quads_per_m: float = 200.0):
    """A ``width_m`` x ``length_m`` sheet (UV 0-1) in soft folds: height 1.5 cm x
    sin(2 pi x / 8 cm) across, sagging 4 % of its length along y; returns the object."""
    import bpy

    nx = max(2, round(width_m * quads_per_m))
    ny = max(2, round(length_m * quads_per_m))
    s, t = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="ij")
    x, y = (s - 0.5) * width_m, (t - 0.5) * length_m
    z = 0.015 * np.sin(2 * np.pi * x / 0.08) + 0.04 * length_m * (2 * t - 1) ** 2
    vertices = np.stack([x, y, z], -1).reshape(-1, 3)
    index = np.arange(s.size).reshape(s.shape)
    faces = np.stack([index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]], -1).reshape(
        -1, 4
    )
    mesh = bpy.data.meshes.new("Scarf")
    mesh.from_pydata(vertices.tolist(), [], faces.tolist())
    uv = mesh.uv_layers.new(name="UVMap")
    loops = np.array([v for face in faces for v in face])
    uv.data.foreach_set("uv", np.stack([s.ravel(), t.ravel()], 1)[loops].ravel())
    obj = bpy.data.objects.new("Scarf", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def aim_camera(eye, target, lens_mm: float = 50.0, resolution: int = 512):
    """The scene camera at ``eye`` looking at ``target`` (m), square ``resolution``."""
    import bpy
    from mathutils import Vector

    scene = bpy.context.scene
    camera = scene.camera
    if camera is None:
        camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(camera)
        scene.camera = camera
    camera.location = eye
    camera.rotation_euler = (Vector(target) - Vector(eye)).to_track_quat("-Z", "Y").to_euler()
    camera.data.lens = lens_mm
    camera.data.clip_start = 1e-4
    scene.render.resolution_x = scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    return camera


def light_scene() -> None:
    """A warm sun from the upper left and a dim blue-grey world."""
    import bpy

    from fibercloth_addon.blender.scene import scene_object, set_background

    sun = bpy.data.lights.get("FC Sun") or bpy.data.lights.new("FC Sun", "SUN")
    sun.energy = 4.0
    sun.angle = math.radians(2.0)
    scene_object("FC Sun", sun).rotation_euler = (math.radians(40.0), 0.0, math.radians(120.0))
    set_background(bpy.context.scene, (0.08, 0.09, 0.11), 1.0)
