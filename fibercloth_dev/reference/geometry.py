"""The fiber curves in Mitsuba 3 (its ``linearcurve`` intersection) and leaving a fiber
through its tube."""

from __future__ import annotations

import glob
import os
import tempfile
from pathlib import Path

import numpy as np

from fibercloth_addon.core.base.boxgrid import BoxGrid
from fibercloth_addon.core.base.errors import WorkError

from .scene import ReferenceScene, catmull_rom_polylines


def use_llvm19() -> None:
    """Point Dr.Jit at LLVM 19 (Mitsuba 3.9 aborts on LLVM 15) unless already set."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return
    found = sorted(
        glob.glob("/usr/lib/*/libLLVM-19*.so*") + glob.glob("/usr/lib/llvm-19/lib/*.so*")
    )
    if not found:
        raise WorkError(
            "the reference renderer needs LLVM 19 (Debian: apt-get install libllvm19), "
            "or DRJIT_LIBLLVM_PATH naming a libLLVM shared object"
        )
    os.environ["DRJIT_LIBLLVM_PATH"] = found[0]


class CurveGeometry:
    """The polylines in Mitsuba (normalised to a unit-sized scene) and their segments."""

    def __init__(self, scene: ReferenceScene, subdivisions: int = 4) -> None:
        use_llvm19()
        import mitsuba as mi

        mi.set_variant("llvm_ad_rgb")
        self.mi = mi
        widths = np.array([table.width for table in scene.tables])  # the tables' W / D
        radius = scene.radius * np.repeat(widths[scene.curve_table], scene.curve_sizes)
        if scene.curve_basis == "catmull_rom":
            points, radius, sizes = catmull_rom_polylines(
                scene.points, radius, scene.curve_sizes, subdivisions
            )
        else:
            points, sizes = scene.points, scene.curve_sizes
        low, high = points.min(axis=0), points.max(axis=0)
        self.centre = 0.5 * (low + high)
        self.scale = float(np.max(high - low + 2 * radius.max())) or 1.0
        unit = (points - self.centre) / self.scale
        unit_r = radius / self.scale
        # Mitsuba numbers segments curve by curve: every point but a curve's last starts one
        starts = np.setdiff1d(np.arange(len(points)), np.cumsum(sizes) - 1)
        self.a, self.b = unit[starts], unit[starts + 1]
        self.ra, self.rb = unit_r[starts], unit_r[starts + 1]
        self.fiber = np.repeat(np.arange(len(sizes)), sizes - 1)
        self.table = scene.curve_table[self.fiber]
        self._build_grid()
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "curves.txt"
            with open(path, "w") as out:
                start = 0
                for size in sizes:
                    block = np.column_stack(
                        [unit[start : start + size], unit_r[start : start + size]]
                    )
                    np.savetxt(out, block, fmt="%.9g")
                    out.write("\n")
                    start += size
            self.scene = mi.load_dict(
                {"type": "scene", "curves": {"type": "linearcurve", "filename": str(path)}}
            )

    def _build_grid(self) -> None:
        """The segments' boxes on a grid (cell: the median box) for the
        inside-another-fiber queries."""
        r = np.maximum(self.ra, self.rb)[:, None]
        low, high = np.minimum(self.a, self.b) - r, np.maximum(self.a, self.b) + r
        self.grid = BoxGrid(low, high, float(np.median(np.max(high - low, axis=1))))

    def containing(self, o: np.ndarray, d: np.ndarray, fiber: np.ndarray) -> tuple:
        """For origins o (unit scene) inside a fiber other than ``fiber`` (where the
        yarn model lets fibers overlap): (inside, segment, distance along d to that
        fiber's wall). Cycles reports such a wall as a hit; Mitsuba's curves ignore
        hits from inside, so the reference finds them here."""
        ray, seg = self.grid.candidates(o)
        a, b = self.a[seg], self.b[seg]
        axis = b - a
        length2 = np.maximum(dot(axis, axis), 1e-30)
        s = np.clip(dot(o[ray] - a, axis) / length2, 0.0, 1.0)
        r = self.ra[seg] * (1 - s) + self.rb[seg] * s
        offset = o[ray] - a - s[:, None] * axis
        inside = (dot(offset, offset) < r * r) & (self.fiber[seg] != fiber[ray])
        ray, seg, r = ray[inside], seg[inside], r[inside]
        found = np.zeros(len(o), bool)
        segment = np.zeros(len(o), np.int64)
        distance = np.zeros(len(o))
        if len(ray):
            t = axis[inside] / np.sqrt(length2[inside])[:, None]
            q0 = o[ray] - self.a[seg]
            q0 -= dot(q0, t)[:, None] * t
            q1 = d[ray] - dot(d[ray], t)[:, None] * t
            a2 = np.maximum(dot(q1, q1), 1e-12)
            half_b = dot(q0, q1)
            root = np.sqrt(np.maximum(half_b**2 - a2 * (dot(q0, q0) - r * r), 0.0))
            wall = np.minimum((-half_b + root) / a2, 20.0 * r)
            found[ray], segment[ray], distance[ray] = True, seg, wall
        return found, segment, distance

    def to_unit(self, p: np.ndarray) -> np.ndarray:
        return (p - self.centre) / self.scale

    def _rays(self, o: np.ndarray, d: np.ndarray):
        mi = self.mi
        origin = mi.Point3f(*[mi.Float(o[:, k]) for k in range(3)])
        return mi.Ray3f(origin, mi.Vector3f(*[mi.Float(d[:, k]) for k in range(3)]))

    def intersect(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(hit, distance, segment) for rays (N, 3) in unit-scene coordinates."""
        si = self.scene.ray_intersect(self._rays(o, d))
        hit = np.array(si.is_valid(), dtype=bool)
        return hit, np.array(si.t, dtype=np.float64), np.array(si.prim_index, dtype=np.int64)

    def occluded(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Whether rays (N, 3) in unit-scene coordinates meet any fiber."""
        return np.array(self.scene.ray_test(self._rays(o, d)), dtype=bool)

    def surface(self, p: np.ndarray, segment: np.ndarray) -> tuple:
        """Tangent, outward normal, radius and the point moved onto the tube surface."""
        a, b = self.a[segment], self.b[segment]
        axis = b - a
        length = np.linalg.norm(axis, axis=1)
        t = axis / np.maximum(length, 1e-30)[:, None]
        s = np.clip(dot(p - a, t) / np.maximum(length, 1e-30), 0.0, 1.0)
        centre = a + s[:, None] * axis
        r = self.ra[segment] * (1 - s) + self.rb[segment] * s
        radial = p - centre
        radial -= dot(radial, t)[:, None] * t
        n = radial / np.maximum(np.linalg.norm(radial, axis=1), 1e-30)[:, None]
        return t, n, r, centre + n * r[:, None]


def dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def normalise(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=1), 1e-30)[:, None]


def leave_fiber(p: np.ndarray, t: np.ndarray, n: np.ndarray, r: np.ndarray, d: np.ndarray):
    """Ray origins for directions ``d`` leaving surface points ``p``: just outside the
    surface, or, for directions into the tube, just outside where they leave it (the
    chord through the segment's cylinder, capped at 20 radii for near-axial ones)."""
    into = dot(d, n) < 0.0
    across = d - dot(d, t)[:, None] * t
    chord = -2.0 * r * dot(n, d) / np.maximum(dot(across, across), 1e-12)
    chord = np.where(into, np.minimum(chord, 20.0 * r), 0.0)
    exit_point = p + chord[:, None] * d
    centre = p - n * r[:, None]
    radial = exit_point - centre
    radial -= dot(radial, t)[:, None] * t
    out = np.where(into[:, None], normalise(radial), n)
    return exit_point + out * (1e-3 * r)[:, None]
