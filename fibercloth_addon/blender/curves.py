"""Fiber bundles -> Blender Curves objects (the new hair curves type), built in bulk."""

from __future__ import annotations

from collections.abc import Sequence

import bpy
import numpy as np

from ..core.yarn import FiberBundle


def curves_from_fibers(bundles: Sequence[FiberBundle], name: str,
                       collection: "bpy.types.Collection | None" = None) -> bpy.types.Object:
    """A Curves object holding one curve per fiber of every bundle, with per-point
    ``radius`` (m) and per-curve ``fiber_ply`` (int), ``fiber_random`` (float in
    [0, 1)) and ``fiber_flyaway`` (int: 1 loop, 2 hair flyaway) attributes. Bundles may
    differ in points per fiber.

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
        for attr_name, attr_type, key in (("fiber_ply", "INT", "ply"), ("fiber_random", "FLOAT", "random"),
                                          ("fiber_flyaway", "INT", "flyaway")):
            values = np.concatenate([getattr(b, key) for b in bundles])
            attribute = data.attributes.new(attr_name, attr_type, "CURVE")
            attribute.data.foreach_set("value", values)
        obj = bpy.data.objects.new(name, data)
    except Exception:
        bpy.data.hair_curves.remove(data)
        raise
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def polylines_from_curve_object(obj: bpy.types.Object, samples_per_segment: int = 12) -> list[np.ndarray]:
    """World-space polylines (each (n, 3), m) of a legacy Curve object's splines.

    Bezier splines are sampled with ``mathutils.geometry.interpolate_bezier``; poly and
    NURBS splines use their control points (NURBS: the control polygon).
    """
    from mathutils.geometry import interpolate_bezier

    matrix = np.array(obj.matrix_world)
    polylines = []
    for spline in obj.data.splines:
        if spline.type == "BEZIER":
            bp = list(spline.bezier_points)
            pairs = list(zip(bp[:-1], bp[1:])) + ([(bp[-1], bp[0])] if spline.use_cyclic_u else [])
            pts = []
            for a, b in pairs:
                seg = interpolate_bezier(a.co, a.handle_right, b.handle_left, b.co, samples_per_segment + 1)
                pts.extend(seg[:-1])
            if pairs:
                pts.append(pairs[-1][1].co)
            local = np.array([tuple(p) for p in pts], dtype=np.float64)
        else:
            local = np.array([tuple(p.co)[:3] for p in spline.points], dtype=np.float64)
            if spline.use_cyclic_u and len(local) > 1:
                local = np.vstack([local, local[:1]])
        if len(local) == 0:
            continue
        homogeneous = np.hstack([local, np.ones((len(local), 1))])
        polylines.append((homogeneous @ matrix.T)[:, :3])
    return polylines
