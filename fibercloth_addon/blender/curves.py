"""Fiber bundles -> Blender Curves objects (the new hair curves type), built in bulk."""

from __future__ import annotations

from collections.abc import Sequence

import bpy
import numpy as np

from ..core.base.errors import InputError
from ..core.textile.yarn import FiberBundle
from .follow import UVH_ATTRIBUTE


def curves_from_fibers(
    bundles: Sequence[FiberBundle], name: str, collection: "bpy.types.Collection | None" = None
) -> bpy.types.Object:
    """A Curves object holding one curve per fiber of every bundle, with per-point
    ``radius`` (m) and per-curve ``fiber_ply`` (int), ``fiber_random`` (float in
    [0, 1)) and ``fiber_flyaway`` (int: 1 loop, 2 hair flyaway) attributes, and where
    every bundle lies on a surface per-point ``fibercloth_uvh`` (its UV and height,
    ``blender.follow``). Bundles may differ in points per fiber.

    Everything is written with ``foreach_set``; no per-point Python loop. On failure
    nothing is left in ``bpy.data``.
    """
    sizes = np.concatenate([np.full(b.fiber_count, b.points.shape[1]) for b in bundles])
    positions = np.concatenate([b.points.reshape(-1, 3) for b in bundles]).astype(np.float32)
    radii = np.concatenate([np.repeat(b.radius_m, b.points.shape[1]) for b in bundles])
    data = bpy.data.hair_curves.new(name)
    try:
        data.add_curves(sizes.tolist())
        data.position_data.foreach_set("vector", positions.ravel())
        radius = data.attributes.get("radius") or data.attributes.new("radius", "FLOAT", "POINT")
        radius.data.foreach_set("value", radii.astype(np.float32))
        for attr_name, attr_type, key in (
            ("fiber_ply", "INT", "ply"),
            ("fiber_random", "FLOAT", "random"),
            ("fiber_flyaway", "INT", "flyaway"),
        ):
            values = np.concatenate([getattr(b, key) for b in bundles])
            attribute = data.attributes.new(attr_name, attr_type, "CURVE")
            attribute.data.foreach_set("value", values)
        if bundles and all(b.surface_uvh is not None for b in bundles):
            uvh = np.concatenate([b.surface_uvh.reshape(-1, 3) for b in bundles])
            bound = data.attributes.new(UVH_ATTRIBUTE, "FLOAT_VECTOR", "POINT")
            bound.data.foreach_set("vector", uvh.astype(np.float32).ravel())
        obj = bpy.data.objects.new(name, data)
    except Exception:
        bpy.data.hair_curves.remove(data)
        raise
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def polylines_from_curve_object(obj: bpy.types.Object) -> list[np.ndarray]:
    """World-space polylines (each (n, 3), m) of a Curve object as Blender evaluates it:
    Bezier and NURBS splines at their own resolution, with modifiers and shape keys,
    ignoring bevel and extrusion (the yarn follows the centre line). Closed splines
    return to their first point.

    Evaluates a temporary copy, so the user's object is never touched."""
    if obj is None or obj.type != "CURVE":
        raise wrong_object(obj, "a curve", "yarn follows curve objects")
    probe = obj.copy()
    probe.data = obj.data.copy()
    probe.data.bevel_depth, probe.data.extrude, probe.data.bevel_object = 0.0, 0.0, None
    bpy.context.scene.collection.objects.link(probe)
    try:
        depsgraph = bpy.context.evaluated_depsgraph_get()
        depsgraph.update()
        evaluated = probe.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        try:
            vertices = np.empty(len(mesh.vertices) * 3)
            mesh.vertices.foreach_get("co", vertices)
            edges = np.empty(len(mesh.edges) * 2, dtype=np.int64)
            mesh.edges.foreach_get("vertices", edges)
        finally:
            evaluated.to_mesh_clear()
        matrix = np.array(evaluated.matrix_world)
    finally:
        curve = probe.data
        bpy.data.objects.remove(probe)
        bpy.data.curves.remove(curve)
    points = vertices.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    return [points[chain] for chain in edge_chains(edges.reshape(-1, 2), len(points))]


def wrong_object(obj: "bpy.types.Object | None", wanted: str, why: str) -> InputError:
    """The error for ``obj`` (possibly None) not being ``wanted``: it names the object
    and what it is ("object 'Box' is a mesh object, not a curve: ...")."""
    if obj is None:
        return InputError(f"object is nothing, not {wanted}: {why}")
    kind = obj.type.lower()
    article = "an" if kind[:1] in "aeiou" else "a"
    return InputError(f"object {obj.name!r} is {article} {kind} object, not {wanted}: {why}")


def edge_chains(edges: np.ndarray, count: int) -> list[list[int]]:
    """Vertex index chains of a graph of open paths and loops (vertex degree <= 2), in
    order; a loop repeats its first vertex at the end."""
    neighbours: list[list[int]] = [[] for _ in range(count)]
    for a, b in edges.tolist():
        neighbours[a].append(b)
        neighbours[b].append(a)
    seen = np.zeros(count, dtype=bool)
    chains = []
    starts = [v for v in range(count) if len(neighbours[v]) == 1] + list(range(count))
    for start in starts:
        if seen[start] or not neighbours[start]:
            continue
        chain, previous, current = [start], -1, start
        seen[start] = True
        while True:
            ahead = [n for n in neighbours[current] if n != previous]
            if not ahead:
                break
            previous, current = current, ahead[0]
            if seen[current]:
                chain.append(current)  # closed the loop
                break
            seen[current] = True
            chain.append(current)
        chains.append(chain)
    return chains
