"""Scenes for the garment demo and benchmark (bpy): a cloth hanging over a rail, a
folded scarf-sized sheet and a camera aimed at a point (lit by ``blender.scene.light_scene``)."""

from __future__ import annotations

import math

import numpy as np


def hanging_cloth(width_m: float = 0.1, drop_m: float = 0.06, rail_radius_m: float = 0.01):
    """A cloth hanging over a round rail (its axis along x through the origin): over
    the rail, then ``drop_m`` down each side in folds that deepen towards the hem
    (amplitude 0.22 x depth^2 / drop, 2.5 cm wavelength). UV: u along the profile
    (arc length), v along the rail; returns (cloth, rail) objects."""
    import bpy

    nu, nv = 120, 80
    a, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    length = 2 * drop_m + math.pi * rail_radius_m
    arc = a * length
    x = (t - 0.5) * width_m
    theta = np.clip((arc - drop_m) / rail_radius_m, 0.0, math.pi)
    y = -rail_radius_m * np.cos(theta)
    z = rail_radius_m * np.sin(theta)
    for side, depth in ((-1.0, drop_m - arc), (1.0, arc - drop_m - math.pi * rail_radius_m)):
        hang = depth > 0
        fold = 0.22 * depth**2 / drop_m * np.sin(2 * np.pi * x / 0.025 + (side > 0))
        y = np.where(hang, side * rail_radius_m + side * np.abs(fold) * 0.3 + fold * 0.7, y)
        z = np.where(hang, -depth, z)
    vertices = np.stack([x, y, z], -1).reshape(-1, 3)
    cloth = _grid_object("Drape", vertices, a, t)
    bpy.ops.mesh.primitive_cylinder_add(
        radius=rail_radius_m * 0.97, depth=width_m * 1.6, rotation=(0.0, math.pi / 2, 0.0)
    )
    rail = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    return cloth, rail


def _grid_object(name: str, vertices: np.ndarray, s: np.ndarray, t: np.ndarray):
    """The quad grid over the ij-indexed parameters (s, t), UV (s, t), with one vertex
    per parameter pair (``vertices`` (N, 3) in the same order)."""
    index = np.arange(s.size).reshape(s.shape)
    faces = np.stack([index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]], -1)
    return _mesh_object(name, vertices, faces.reshape(-1, 4), np.stack([s.ravel(), t.ravel()], 1))


def _mesh_object(name: str, vertices: np.ndarray, faces: np.ndarray, uv_vertex: np.ndarray):
    """A mesh object from quads with per-vertex UVs, linked to the scene."""
    import bpy

    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices.tolist(), [], faces.tolist())
    uv = mesh.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", uv_vertex[faces.ravel()].ravel())
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def folded_scarf(
    width_m: float,
    length_m: float,
    quads_per_m: float = 200.0,
    fold_m: float = 0.015,
    sag: float = 0.04,
):
    """A ``width_m`` x ``length_m`` sheet (UV 0-1) in soft folds: height ``fold_m`` x
    sin(2 pi x / 8 cm) across, sagging ``sag`` of its length along y (flat with both
    0); returns the object."""

    nx = max(2, round(width_m * quads_per_m))
    ny = max(2, round(length_m * quads_per_m))
    s, t = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="ij")
    x, y = (s - 0.5) * width_m, (t - 0.5) * length_m
    z = fold_m * np.sin(2 * np.pi * x / 0.08) + sag * length_m * (2 * t - 1) ** 2
    vertices = np.stack([x, y, z], -1).reshape(-1, 3)
    return _grid_object("Scarf", vertices, s, t)


def sleeve(width_m: float = 0.03, length_m: float = 0.02, radius_m: float = 0.02):
    """A ``width_m`` arc of a ``radius_m`` cylinder (a sleeve's top), ``length_m`` along y,
    its apex at the origin facing +z; UV u around, v along; returns the object."""
    nu, nv = 60, 8
    s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    angle = (s - 0.5) * width_m / radius_m
    x, z = radius_m * np.sin(angle), radius_m * (np.cos(angle) - 1.0)
    vertices = np.stack([x, length_m * t, z], -1).reshape(-1, 3)
    return _grid_object("Sleeve", vertices, s, t)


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
