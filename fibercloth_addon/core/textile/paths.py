"""Polyline paths: validation, arc-length resampling and rotation-minimizing frames."""

from __future__ import annotations

import numpy as np

from ..base.errors import InputError

# Cloth lives within a kilometre of the origin; larger coordinates are a unit slip.
MAX_COORDINATE_M = 1e3


def as_polyline(points: object, field: str = "path") -> np.ndarray:
    """Return ``points`` as a float64 (n, 3) array of at least two distinct, finite points.

    Raises ``ValueError`` naming ``field`` for a wrong shape, NaN/inf, or zero length.
    """
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{field} must be an (n, 3) array of points, got shape {array.shape}")
    if array.shape[0] < 2:
        raise InputError(f"{field} needs at least 2 points, got {array.shape[0]}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{field} contains NaN or infinite coordinates")
    if np.max(np.abs(array)) > MAX_COORDINATE_M:
        raise InputError(
            f"{field} has coordinates beyond +-{MAX_COORDINATE_M:g} m "
            f"(largest {np.max(np.abs(array)):.3g} m): check the units"
        )
    if arc_lengths(array)[-1] <= 0.0:
        raise InputError(f"{field} has zero length")
    return array


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each point (m), starting at 0."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample(points: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points evenly spaced in arc length along the polyline, and their arc
    length s (m). Repeated points in the input are harmless."""
    s = arc_lengths(points)
    keep = np.concatenate([[True], np.diff(s) > 0.0])
    s, points = s[keep], points[keep]
    s_new = np.linspace(0.0, s[-1], count)
    resampled = np.stack([np.interp(s_new, s, points[:, k]) for k in range(3)], axis=1)
    return resampled, s_new


def is_closed(points: np.ndarray) -> bool:
    """Whether the polyline ends where it starts (within 1e-9 of its length)."""
    return bool(np.linalg.norm(points[-1] - points[0]) <= 1e-9 * arc_lengths(points)[-1])


def path_tangents(points: np.ndarray) -> np.ndarray:
    """Unit tangents by central differences; periodic across the seam of a closed path,
    so a loop has one tangent at its start/end point."""
    if is_closed(points) and len(points) > 2:
        ring = points[:-1]
        tangents = np.roll(ring, -1, axis=0) - np.roll(ring, 1, axis=0)
        tangents = np.vstack([tangents, tangents[:1]])
    else:
        tangents = np.gradient(points, axis=0)
    return tangents / np.linalg.norm(tangents, axis=1, keepdims=True)


def fabric_frames(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A yarn's frames in a flat fabric (+z its normal), each (n, 3) along the polyline:
    the tangent, the normal made perpendicular to it (up) and the direction across the
    yarn in the fabric plane (tangent x up)."""
    tangent = path_tangents(points)
    up = np.array([0.0, 0.0, 1.0]) - tangent[:, 2:3] * tangent
    up /= np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-12)
    return tangent, up, np.cross(tangent, up)


def rotation_minimizing_frames(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tangent, normal, binormal (each (n, 3), orthonormal) along a polyline.

    Normals are propagated by the double-reflection method (Wang, Juettler, Zheng, Liu,
    "Computation of rotation minimizing frames", ACM TOG 27(1), 2008), so the frame
    does not twist about the tangent except as the path's own torsion requires.
    """
    tangents = path_tangents(points)
    normals = np.empty_like(points)
    helper = np.array([0.0, 0.0, 1.0]) if abs(tangents[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    first = np.cross(tangents[0], helper)
    normals[0] = first / np.linalg.norm(first)
    plane = _plane_normal(points, tangents[0], normals[0])
    if plane is not None:
        # A planar open path (every woven thread): the plane's normal m is parallel
        # transported, so the normal keeps its components along m and m x t.
        a, b = normals[0] @ plane, normals[0] @ np.cross(plane, tangents[0])
        normals = a * plane + b * np.cross(plane, tangents)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return tangents, normals, np.cross(tangents, normals)
    # Each step's two reflections make one rotation A_i (t_i to t_(i+1) exactly); the
    # normals are the running products A_(i-1) ... A_0 n_0, taken as a prefix scan
    # (log2 n batched products) rather than point by point.
    steps = _double_reflections(points, tangents)
    shift = 1
    while shift < len(steps):
        steps[shift:] = steps[shift:] @ steps[:-shift]
        shift *= 2
    normals[1:] = steps @ normals[0]
    normals -= np.sum(normals * tangents, axis=1, keepdims=True) * tangents
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    binormals = np.cross(tangents, normals)
    return tangents, normals, binormals


def _reflections(v: np.ndarray) -> np.ndarray:
    """Householder reflections I - 2 v v^T / (v . v) per row of ``v`` (n, 3, 3); the
    identity where v = 0."""
    c = np.sum(v * v, axis=1)
    scale = np.divide(2.0, c, out=np.zeros_like(c), where=c > 0.0)
    return np.eye(3) - scale[:, None, None] * v[:, :, None] * v[:, None, :]


def _double_reflections(points: np.ndarray, tangents: np.ndarray) -> np.ndarray:
    """The rotation of each step of the double-reflection method (n - 1, 3, 3): the
    reflection in the chord, then the one taking the reflected tangent to the next
    (identity for a repeated point)."""
    chords = np.diff(points, axis=0)
    first = _reflections(chords)
    reflected = np.einsum("nij,nj->ni", first, tangents[:-1])
    steps = _reflections(tangents[1:] - reflected) @ first
    steps[np.sum(chords * chords, axis=1) == 0.0] = np.eye(3)
    return steps


def _plane_normal(points: np.ndarray, tangent: np.ndarray, normal: np.ndarray):
    """Unit normal of the plane an open polyline lies in (within 1e-9 of its extent),
    None for a closed or non-planar one; a straight one gets tangent x normal."""
    if len(points) < 3 or is_closed(points):
        return None
    centred = points - points.mean(axis=0)
    extent = float(np.abs(centred).max())
    _, singular, axes = np.linalg.svd(centred, full_matrices=False)
    if singular[1] <= 1e-9 * extent * np.sqrt(len(points)):
        m = np.cross(tangent, normal)
        return m / np.linalg.norm(m)
    if np.abs(centred @ axes[2]).max() > 1e-9 * extent:
        return None
    return axes[2]
