"""The reference renderer's integrator: camera rays, next-event estimation to the sun,
exit directions drawn from the table, Russian roulette (numpy, wavefront over a pass)."""

from __future__ import annotations

import math

import numpy as np

from fibercloth_addon.core.base.errors import InputError

from .geometry import CurveGeometry, dot, leave_fiber, normalise
from .scene import ReferenceScene

ROULETTE_DEPTH = 4
RAYS_PER_PASS = 1 << 20


def fiber_angles(t: np.ndarray, w_light: np.ndarray, w_view: np.ndarray) -> tuple:
    """sin(theta) of both directions about the fiber axis t and the azimuth of
    ``w_view`` measured from ``w_light``'s (right-handed about t)."""
    sin_l, sin_v = dot(w_light, t), dot(w_view, t)
    u = normalise(w_light - sin_l[:, None] * t)
    v = np.cross(t, u)
    return sin_l, sin_v, np.arctan2(dot(w_view, v), dot(w_view, u))


def direction_from_angles(t: np.ndarray, w_ref: np.ndarray, sin_w, phi_w) -> np.ndarray:
    """The direction at sin(theta) ``sin_w`` and azimuth ``phi_w`` from ``w_ref``'s."""
    u = normalise(w_ref - dot(w_ref, t)[:, None] * t)
    v = np.cross(t, u)
    cos_w = np.sqrt(np.maximum(1.0 - sin_w**2, 0.0))
    return normalise(
        sin_w[:, None] * t
        + (cos_w * np.cos(phi_w))[:, None] * u
        + (cos_w * np.sin(phi_w))[:, None] * v
    )


def camera_rays(scene: ReferenceScene, geometry: CurveGeometry, rng, spp: int):
    """Box-filtered primary rays (unit-scene coordinates) for ``spp`` samples of every
    pixel; pixel (row 0 at the bottom, as Blender's images) for each ray."""
    w, h = scene.width, scene.height
    pixel = np.tile(np.arange(w * h), spp)
    x = (pixel % w + rng.random(len(pixel))) / w * 2.0 - 1.0
    y = (pixel // w + rng.random(len(pixel))) / h * 2.0 - 1.0
    aspect_x, aspect_y = w / max(w, h), h / max(w, h)
    m = scene.camera_to_world
    rotation, origin = m[:3, :3], m[:3, 3]
    if scene.camera_type == "ORTHO":
        half = 0.5 * scene.camera_size
        local_o = np.stack([x * half * aspect_x, y * half * aspect_y, np.zeros_like(x)], 1)
        o = origin + local_o @ rotation.T
        d = np.tile(-rotation[:, 2], (len(x), 1))
    else:
        tan_half = math.tan(0.5 * scene.camera_size)
        local_d = np.stack([x * tan_half * aspect_x, y * tan_half * aspect_y, -np.ones_like(x)], 1)
        o = np.tile(origin, (len(x), 1))
        d = normalise(local_d @ rotation.T)
    return geometry.to_unit(o), d, pixel


def sun_directions(scene: ReferenceScene, rng, n: int) -> np.ndarray:
    """Directions uniform over the sun's cone."""
    axis = np.asarray(scene.sun_direction, float)
    axis = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    cos_max = math.cos(scene.sun_angle)
    cos_t = 1.0 - rng.random(n) * (1.0 - cos_max)
    sin_t = np.sqrt(np.maximum(1.0 - cos_t**2, 0.0))
    phi = rng.random(n) * 2.0 * math.pi
    return (
        cos_t[:, None] * axis
        + (sin_t * np.cos(phi))[:, None] * e1
        + (sin_t * np.sin(phi))[:, None] * e2
    )


def _evaluate(tables, index, sin_l, sin_v, phi) -> np.ndarray:
    out = np.zeros((len(index), 3))
    for k, table in enumerate(tables):
        mask = index == k
        if mask.any():
            out[mask] = table.eval(sin_l[mask], sin_v[mask], phi[mask])
    return out


def _sample(tables, index, sin_known, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sin_w, phi_w, pdf = (np.zeros(len(index)) for _ in range(3))
    for k, table in enumerate(tables):
        mask = index == k
        if mask.any():
            sin_w[mask], phi_w[mask], pdf[mask] = table.sample(sin_known[mask], rng)
    return sin_w, phi_w, pdf


def trace_paths(scene, geometry, o, d, rng, max_depth: int) -> tuple[np.ndarray, np.ndarray]:
    """Radiance (N, 3) along rays o, d (unit scene) by path tracing the fibers with
    at most ``max_depth`` scattering events (Cycles' max_bounces + 1), and whether
    each ray hit a fiber first."""
    n = len(o)
    covered = np.zeros(n, bool)
    radiance = np.zeros((n, 3))
    throughput = np.ones((n, 3))
    alive = np.arange(n)
    background = np.asarray(scene.background, float)
    irradiance = np.asarray(scene.sun_irradiance, float)
    sun_on = bool(np.any(irradiance > 0.0))
    own_fiber = np.full(n, -1)
    for depth in range(max_depth + 1):  # the last ray only sees the world
        if len(alive) == 0:
            break
        hit, dist, segment = geometry.intersect(o, d)
        if depth > 0:
            inside, wall_segment, wall = geometry.containing(o, d, own_fiber)
            hit, dist = hit | inside, np.where(inside, wall, dist)
            segment = np.where(inside, wall_segment, segment)
        radiance[alive[~hit]] += throughput[~hit] * background
        if depth == 0:
            covered = hit
        alive, o, d, throughput = alive[hit], o[hit], d[hit], throughput[hit]
        dist, segment = dist[hit], segment[hit]
        if len(alive) == 0 or depth == max_depth:
            break
        t, nrm, r, p = geometry.surface(o + dist[:, None] * d, segment)
        table, here = geometry.table[segment], geometry.fiber[segment]
        w_view = -d
        if sun_on:
            w_sun = sun_directions(scene, rng, len(alive))
            sin_l, sin_v, phi = fiber_angles(t, w_sun, w_view)
            f = _evaluate(scene.tables, table, sin_l, sin_v, phi)
            cos_l = np.sqrt(np.maximum(1.0 - sin_l**2, 0.0))
            start = leave_fiber(p, t, nrm, r, w_sun)
            lit = ~geometry.occluded(start, w_sun) & ~geometry.containing(start, w_sun, here)[0]
            radiance[alive] += throughput * f * (cos_l * lit)[:, None] * irradiance
        sin_v = dot(w_view, t)
        sin_w, phi_w, pdf = _sample(scene.tables, table, sin_v, rng)
        w_next = direction_from_angles(t, w_view, sin_w, phi_w)
        sin_l, _, phi = fiber_angles(t, w_next, w_view)
        f = _evaluate(scene.tables, table, sin_l, sin_v, phi)
        cos_w = np.sqrt(np.maximum(1.0 - sin_l**2, 0.0))
        throughput = throughput * f * (cos_w / np.maximum(pdf, 1e-300))[:, None]
        keep = np.ones(len(alive), bool)
        if depth + 1 >= ROULETTE_DEPTH:
            survive = np.clip(throughput.max(axis=1), 0.0, 0.95)
            keep = rng.random(len(alive)) < survive
            throughput = throughput / np.maximum(survive, 1e-300)[:, None]
        keep &= throughput.max(axis=1) > 0.0
        alive, throughput = alive[keep], throughput[keep]
        own_fiber = here[keep]
        o = leave_fiber(p[keep], t[keep], nrm[keep], r[keep], w_next[keep])
        d = w_next[keep]
    return radiance, covered


def render(
    scene: ReferenceScene, samples: int = 64, max_depth: int = 64, seed: int = 0, progress=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean linear RGB (height, width, 3), row 0 at the bottom, its per-pixel
    standard error (from the spread of the samples) and the fraction of each pixel's
    samples that met a fiber first (height, width)."""
    if scene.camera_type not in ("PERSP", "ORTHO"):
        raise InputError(f"camera_type must be 'PERSP' or 'ORTHO', got {scene.camera_type!r}")
    geometry = CurveGeometry(scene)
    rng = np.random.default_rng(seed)
    pixels = scene.width * scene.height
    total, squares = np.zeros((pixels, 3)), np.zeros((pixels, 3))
    coverage = np.zeros(pixels)
    per_pass = max(1, min(samples, RAYS_PER_PASS // max(pixels, 1)))
    done = 0
    while done < samples:
        spp = min(per_pass, samples - done)
        o, d, pixel = camera_rays(scene, geometry, rng, spp)
        value, covered = trace_paths(scene, geometry, o, d, rng, max_depth)
        coverage += np.bincount(pixel, covered, pixels)
        for c in range(3):
            total[:, c] += np.bincount(pixel, value[:, c], pixels)
            squares[:, c] += np.bincount(pixel, value[:, c] ** 2, pixels)
        done += spp
        if progress:
            progress(done, samples)
    mean = total / samples
    variance = np.maximum(squares / samples - mean**2, 0.0) * samples / max(samples - 1, 1)
    shape = (scene.height, scene.width, 3)
    return (
        mean.reshape(shape),
        np.sqrt(variance / samples).reshape(shape),
        (coverage / samples).reshape(shape[:2]),
    )
