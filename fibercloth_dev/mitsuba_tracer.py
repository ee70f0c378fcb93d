"""The tracer's yardstick: the same fiber traced by Mitsuba 3 (a development tool).

A smooth, absorbing fiber extruded from a profile's outline (the profile's closed
polyline, ``per_segment`` straight edges per spline segment, as a prism 2e4 diameters
long) is traced by Mitsuba's ``llvm_ad_rgb`` variant: Embree-class BVH intersection
and one compiled loop per incidence (``dr.while_loop``), the Fresnel choice of
reflection or refraction at every hit, Beer-Lambert absorption on segments inside,
Russian roulette after ``rr_start`` events - the work the numpy tracer does for a
smooth fiber (``tracer.trace_incidence``), so path segments per second compare.
Only the outer outline is extruded (a profile with holes is refused by name).
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.crosssection import CrossSection, build_section
from fibercloth_addon.core.optics.tracer import Optics, projected_extent

from .reference.geometry import use_llvm19

PRISM_HALF_LENGTH = 1e4  # diameters: no path of the traced incidences reaches an end


@dataclass(frozen=True)
class MitsubaRun:
    """Path segments (intersection queries, exits' last query included) and seconds of
    one trace, the JIT compile excluded (a warm-up trace compiles the loop first)."""

    segments: int
    seconds: float
    threads: int

    @property
    def segments_per_s(self) -> float:
        return self.segments / self.seconds


def _prism_scene(mi, section: CrossSection, per_segment: int):
    if np.any(section.hole):
        raise InputError(f"section {section.name!r}: the Mitsuba prism has no holes")
    loop = section.polyline(per_segment)[0][:-1]
    n = len(loop)
    z = np.full(n, PRISM_HALF_LENGTH)
    vertices = np.concatenate([np.c_[loop, -z], np.c_[loop, z]]).astype(np.float32)
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.concatenate([np.c_[i, j, n + j], np.c_[i, n + j, n + i]]).astype(np.uint32)
    mesh = mi.Mesh("fiber", len(vertices), len(faces), has_vertex_normals=False)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(vertices.ravel())
    params["faces"] = mi.UInt32(faces.ravel())
    params.update()
    return mi.load_dict({"type": "scene", "fiber": mesh})


def fiber_tracer(section: CrossSection, optics: Optics, threads: int, per_segment: int = 4):
    """A function (theta_i, psi, rays, seed) -> path segments of that many paths of light
    from omega_i = (cos theta_i, 0, sin theta_i) at the fiber rotated by psi (rad), traced
    by Mitsuba on ``threads`` Dr.Jit threads. ``optics.roughness`` must be 0 and the two
    IORs equal (one smooth dielectric)."""
    if optics.roughness != 0.0 or optics.eta_parallel != optics.eta_perpendicular:
        raise InputError("the Mitsuba yardstick traces a smooth, isotropic fiber only")
    use_llvm19()
    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    dr.set_thread_count(threads)
    scene = _prism_scene(mi, section, per_segment)
    eta, mu = optics.eta_parallel, mi.Color3f(*optics.mu_a)
    start_radius = section.bounding_radius * 1.01 + 1.0

    def body(ray, weight, active, events, sampler):
        si = scene.ray_intersect(ray, active)
        events[active] += 1  # one query per segment, the exit's miss included
        active &= si.is_valid()
        cos_n = dr.dot(si.n, -ray.d)
        inside = cos_n < 0.0
        weight[active & inside] *= dr.exp(-mu * si.t)
        cos_i = dr.abs(cos_n)
        facing = dr.select(inside, -si.n, si.n)
        reflectance, cos_t, _, eta_ti = mi.fresnel(cos_i, dr.select(inside, 1.0 / eta, eta))
        reflected = ray.d + 2.0 * cos_i * facing
        refracted = ray.d * eta_ti + (cos_i * eta_ti + cos_t) * facing  # cos_t < 0
        d = dr.normalize(dr.select(sampler.next_float32() < reflectance, reflected, refracted))
        ray = mi.Ray3f(si.p + d * 1e-5, d)
        roulette = events > optics.rr_start
        survive = dr.minimum(dr.max(weight), 1.0)
        active &= ~(roulette & (sampler.next_float32() >= survive))
        active &= events < optics.max_events
        weight[roulette] /= survive
        return ray, weight, active, events, sampler

    def trace(theta_i: float, psi: float, rays: int, seed: int) -> int:
        travel = np.array([-math.cos(theta_i), 0.0, -math.sin(theta_i)])
        c, s = math.cos(-psi), math.sin(-psi)  # into the profile's frame, as the tracer
        travel = np.array([c * travel[0] - s * travel[1], s * travel[0] + c * travel[1], travel[2]])
        d2 = travel[:2] / math.hypot(travel[0], travel[1])
        normal2 = np.array([-d2[1], d2[0]])
        lo, hi = projected_extent(section, normal2)
        index = dr.arange(mi.UInt32, rays)
        sampler = mi.PCG32(rays, dr.opaque(mi.UInt64, 0x853C49E6748FEA9B + 7919 * seed))
        h = lo + (hi - lo) * (mi.Float(index) + sampler.next_float32()) / rays
        opaque = [dr.opaque(mi.Float, float(v)) for v in (*normal2, *d2, *travel)]
        origin = mi.Point3f(
            h * opaque[0] - opaque[2] * start_radius, h * opaque[1] - opaque[3] * start_radius, 0.0
        )
        ray = mi.Ray3f(origin, mi.Vector3f(opaque[4], opaque[5], opaque[6]))
        state = (ray, mi.Color3f(1.0), mi.Bool(True), mi.UInt32(0), sampler)
        state = dr.while_loop(state, lambda *s: s[2], body)
        return int(np.asarray(dr.sum(state[3]))[0])

    return trace


def trace_throughput(
    section: CrossSection,
    optics: Optics,
    incidences: list[tuple[float, float]],
    rays_per_incidence: int,
    threads: int,
    per_segment: int = 4,
) -> MitsubaRun:
    """Trace ``rays_per_incidence`` paths for every (theta_i, psi) in ``incidences``
    (rad) on ``threads`` threads, timed after a warm-up trace compiles the loop."""
    trace = fiber_tracer(section, optics, threads, per_segment)
    trace(*incidences[0], rays_per_incidence, 0)
    segments, start = 0, time.perf_counter()
    for k, (theta_i, psi) in enumerate(incidences):
        segments += trace(theta_i, psi, rays_per_incidence, k + 1)
    return MitsubaRun(segments, time.perf_counter() - start, threads)


def polygon_section(sides: int) -> CrossSection:
    """A regular polygon as a profile of straight segments (p1 the midpoint, w 1), so
    the numpy tracer and the Mitsuba prism (``per_segment`` 1) trace one geometry."""
    angle = 2.0 * np.pi * np.arange(sides + 1) / sides
    corners = np.c_[np.cos(angle), np.sin(angle)]
    p0, p2 = corners[:-1], corners[1:]
    edges = (p0, 0.5 * (p0 + p2), p2, np.ones(sides))
    return build_section(f"polygon_{sides}", edges, rotation_order=sides, mirror=True)


def main() -> None:
    """``python -m fibercloth_dev.mitsuba_tracer SIDES THETA PSI MU RAYS BATCHES``: the
    path segments of each batch of paths through a regular polygon of IOR 1.55 and
    absorption MU per diameter, as JSON (Mitsuba in its own process, away from a test
    worker's bpy)."""
    sides, theta_i, psi, mu, rays, batches = sys.argv[1:7]
    optics = Optics(1.55, 1.55, 0.0, (float(mu),) * 3)
    trace = fiber_tracer(polygon_section(int(sides)), optics, 1, per_segment=1)
    counts = [trace(float(theta_i), float(psi), int(rays), k) for k in range(int(batches))]
    print(json.dumps(counts))


if __name__ == "__main__":
    main()
