"""The reference renderer (a development and test tool; not in the extension zip): the
add-on's fiber curves path-traced with the baked table itself as each fiber's BCSDF.

Mitsuba 3 (``llvm_ad_rgb``) intersects rays with the curves (its ``linearcurve``
shape, built from the Catmull-Rom curves Cycles renders, subdivided); the shading is
numpy, wavefront over all paths of a pass:

- the BCSDF is a table S(w_i -> w_o) in 1/sr averaged over the fiber's rotation psi
  (``fit.psi_average``), interpolated linearly in sin(theta_i) and binned in the exit
  direction exactly as ``tables.Table.eval`` does; or a closure's values on such a grid
  (``TableBCSDF.from_closure``), to check this renderer against Cycles' own closure;
- a fiber is a far-field scatterer, as the table is: radiance leaving any point of its
  width toward w_o is  integral S(w_i, w_o) L(w_i) cos(theta_i) dw_i  (the mean over
  the width that ``test_closure_render`` pins Cycles to); a direction into the fiber
  continues from where it leaves the tube (computed from the segment's axis), so a
  fiber never shadows its own transmission;
- next-event estimation to the sun (a uniform cone of its angular diameter), the
  uniform world reached by BCSDF-sampled directions; exit directions drawn from the
  table's own exit distribution at the known direction's incidence (reciprocity)
  mixed with 10 % uniform directions, so the estimator is unbiased for any table;
  Russian roulette after four bounces.

Not a Mitsuba ``BSDF`` plugin: Mitsuba's surface integrators would shadow a tube's
transmission with its own far wall and offset rays by ~5e-6 scene units, the size of
a fiber. Pixels use a box filter (set Cycles' ``pixel_filter_type`` to BOX, width 1).

Run as ``python scripts/reference_renderer.py SCENE.npz [MORE.npz ...]`` (each gets
SCENE.reference.npz), which ``render_in_subprocess`` does for a caller.
"""

from __future__ import annotations

import glob
import math
import os
import sys
import tempfile
from dataclasses import dataclass, fields
from functools import cached_property
from pathlib import Path

import numpy as np

from fibercloth_addon.core.base.boxgrid import BoxGrid
from fibercloth_addon.core.base.errors import InputError, WorkError
from fibercloth_addon.core.optics.quality import (
    exit_bin_solid_angle,
    exit_bins,
    phi_centres,
    sin_theta_centres,
)
from fibercloth_addon.core.optics.tables import Table, bracket

ENTRY_POINT = Path(__file__).resolve().parents[1] / "scripts" / "reference_renderer.py"
UNIFORM_FRACTION = 0.1  # share of exit directions drawn uniformly over the sphere
ROULETTE_DEPTH = 4
RAYS_PER_PASS = 1 << 20


@dataclass(frozen=True)
class TableBCSDF:
    """A rotation-averaged BCSDF on the bake's grid: ``values`` (n_i, n_t, n_p, 3) in
    1/sr for light from the incidence nodes ``sin_theta_i`` (n_i, increasing) into exit
    bins uniform in sin(theta_o) over [-1, 1] and phi_o over [-pi, pi) (phi_o measured
    from the light's azimuth about the fiber axis); ``z_symmetric``: only theta_i >= 0
    is stored and S(-theta_i, -theta_o) = S(theta_i, theta_o); ``width``: the fiber's
    mean projected width over its nominal diameter, by which the renderer widens the
    curves that use it (``values`` are per unit of that width)."""

    sin_theta_i: np.ndarray
    values: np.ndarray
    z_symmetric: bool
    width: float = 1.0

    @classmethod
    def from_table(cls, table: Table, reciprocal: bool = True) -> "TableBCSDF":
        """The table averaged over psi as a rotation-independent closure should see it;
        with ``reciprocal`` also averaged with S(w_o -> w_i) (``TableBCSDF.reciprocal``).

        A bake's S is per unit nominal diameter D, and a non-round profile intercepts
        its projected width W(theta_i, psi): S integrates to W / D x albedo, over 1 for
        a wide profile, so curves of diameter D would create light at every bounce
        (the cotton swatch's blue, albedo 0.99, rendered 5x too bright with pixels of
        500). The BCSDF is therefore S D / W (psi-averaged W, at each incidence), and
        the curves are widened to the mean W (``width``)."""
        from fibercloth_addon.core.optics.fit import psi_average, psi_weights

        weights, _ = psi_weights(table)
        width = table.width @ weights  # (n_ti,) W / D averaged over psi
        values = psi_average(table)[:, 0] / width[:, None, None, None]
        mean_width = float(np.sum(width * np.cos(table.theta_i)) / np.sum(np.cos(table.theta_i)))
        z_symmetric = bool(table.meta["z_symmetric"])
        averaged = cls(np.sin(table.theta_i), values, z_symmetric, mean_width)
        return averaged.reciprocal() if reciprocal else averaged

    def reciprocal(self) -> "TableBCSDF":
        """0.5 (S(w_i -> w_o) + S(w_o -> w_i)) on the full grid of incidences (both signs
        of theta_i): a BCSDF is reciprocal, a traced table only up to its Monte-Carlo
        noise, and the asymmetric part turned into fireflies when exits are sampled
        from one ordering and weighted by the other (a reference of the cotton swatch at
        96 spp had a pixel RMS 4.5 times its mean). Needs the incidence nodes at the
        exit-bin centres, as a bake puts them."""
        n_t, n_p = self.exit_shape
        centres = sin_theta_centres(n_t)
        folded = np.round(self._fold(centres, centres)[0], 9)
        if not set(folded) <= set(np.round(self.sin_theta_i, 9)):
            raise InputError("reciprocal: the incidence nodes are not the exit-bin centres")
        a, b, phi = np.meshgrid(centres, centres, phi_centres(n_p), indexing="ij")
        full = self.eval(a.ravel(), b.ravel(), phi.ravel())
        full = full.reshape(n_t, n_t, n_p, 3)  # S(centre a -> bin b, azimuth bin p)
        swapped = full.transpose(1, 0, 2, 3)[:, :, ::-1]  # S(b -> a) at azimuth -phi
        return TableBCSDF(centres, 0.5 * (full + swapped), False, self.width)

    @classmethod
    def from_closure(cls, params, n_theta: int = 48, n_phi: int = 96) -> "TableBCSDF":
        """A Chiang closure (``core.chiang.ChiangParams``) on a table grid of its own:
        incidence at every exit-bin centre, values the mean over each azimuth bin."""
        from fibercloth_addon.core.optics.chiang import far_field

        sin_nodes = sin_theta_centres(n_theta)
        theta = np.arcsin(sin_nodes)
        ti, to, po = np.meshgrid(theta, theta, phi_centres(n_phi), indexing="ij")
        values = far_field(params, ti, to, po, phi_bin=2.0 * math.pi / n_phi)
        return cls(sin_nodes, values, False)

    @property
    def exit_shape(self) -> tuple[int, int]:
        return self.values.shape[1], self.values.shape[2]

    def _fold(self, sin_i: np.ndarray, sin_o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.z_symmetric:
            return sin_i, sin_o
        flip = sin_i < 0.0
        return np.abs(sin_i), np.where(flip, -sin_o, sin_o)

    def eval(self, sin_i: np.ndarray, sin_o: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """S (N, 3) in 1/sr for light at sin(theta_i), exit sin(theta_o), azimuth phi."""
        sin_i, sin_o = self._fold(sin_i, sin_o)
        i0, i1, f = bracket(self.sin_theta_i, sin_i)
        to, po = exit_bins(sin_o, phi, *self.exit_shape)
        return (1.0 - f)[:, None] * self.values[i0, to, po] + f[:, None] * self.values[i1, to, po]

    @cached_property
    def _exit_cdf(self) -> np.ndarray:
        """Per incidence node, the CDF over flattened exit bins of S cos(theta_o) (NaN
        for a node that scatters nothing)."""
        n_t, _ = self.exit_shape
        cos_o = np.sqrt(1.0 - sin_theta_centres(n_t) ** 2)
        energy = self.values.mean(axis=-1) * cos_o[None, :, None]
        cdf = np.cumsum(np.maximum(energy.reshape(len(self.sin_theta_i), -1), 0.0), axis=1)
        totals = cdf[:, -1:]
        return np.where(totals > 0, cdf / np.where(totals > 0, totals, 1.0), np.nan)

    def _bin_probability(self, node: np.ndarray, flat_bin: np.ndarray) -> np.ndarray:
        cdf = self._exit_cdf
        upper = cdf[node, flat_bin]
        lower = np.where(flat_bin > 0, cdf[node, np.maximum(flat_bin - 1, 0)], 0.0)
        return np.nan_to_num(upper - lower, nan=0.0)

    def pdf(self, sin_known: np.ndarray, sin_w: np.ndarray, phi_w: np.ndarray) -> np.ndarray:
        """Solid-angle density (1/sr) with which ``sample`` draws (sin_w, phi_w) given
        the known direction's sin(theta); phi_w measured from the known direction."""
        n_t, n_p = self.exit_shape
        sin_k, sin_w = self._fold(sin_known, sin_w)
        i0, i1, f = bracket(self.sin_theta_i, sin_k)
        to, po = exit_bins(sin_w, phi_w, n_t, n_p)
        flat = to * n_p + po
        table = (1.0 - f) * self._bin_probability(i0, flat) + f * self._bin_probability(i1, flat)
        solid_angle = exit_bin_solid_angle(n_t, n_p)
        usable = self._usable(i0, i1, f)
        table_share = np.where(usable, 1.0 - UNIFORM_FRACTION, 0.0)
        return table_share * table / solid_angle + (1.0 - table_share) / (4.0 * math.pi)

    def _usable(self, i0: np.ndarray, i1: np.ndarray, f: np.ndarray) -> np.ndarray:
        ok = np.isfinite(self._exit_cdf[:, -1])
        return np.where(f > 0.0, ok[i1], True) & np.where(f < 1.0, ok[i0], True)

    def sample(self, sin_known: np.ndarray, rng: np.random.Generator) -> tuple:
        """Draw exit directions (sin_w, phi_w from the known direction's azimuth) from
        the exit distribution of the known direction's incidence, with 10 % uniform."""
        n = len(sin_known)
        n_t, n_p = self.exit_shape
        flip = (sin_known < 0.0) & self.z_symmetric
        i0, i1, f = bracket(self.sin_theta_i, np.where(flip, -sin_known, sin_known))
        node = np.where(rng.random(n) < f, i1, i0)
        cdf = self._exit_cdf
        u = rng.random(n)
        flat = np.zeros(n, np.int64)
        for k in np.unique(node):
            chosen = node == k
            flat[chosen] = np.searchsorted(np.nan_to_num(cdf[k], nan=1.0), u[chosen], "right")
        flat = np.minimum(flat, n_t * n_p - 1)
        to, po = np.divmod(flat, n_p)
        sin_w = -1.0 + (to + rng.random(n)) * 2.0 / n_t
        phi_w = -math.pi + (po + rng.random(n)) * 2.0 * math.pi / n_p
        sin_w = np.where(flip, -sin_w, sin_w)
        uniform = (rng.random(n) < UNIFORM_FRACTION) | ~self._usable(i0, i1, f)
        sin_w = np.where(uniform, rng.uniform(-1.0, 1.0, n), sin_w)
        phi_w = np.where(uniform, rng.uniform(-math.pi, math.pi, n), phi_w)
        return sin_w, phi_w, self.pdf(sin_known, sin_w, phi_w)


@dataclass
class ReferenceScene:
    """What the reference renders, in metres: curve control points (P, 3) and radii
    (P,), points per curve and each curve's index into ``tables``; a camera ('PERSP'
    with ``camera_size`` its field of view in rad across the larger image side, or
    'ORTHO' with it the view width in m) looking down its local -z with +y up; a sun
    (unit direction toward it, RGB irradiance on a surface facing it, angular radius
    in rad) and a uniform world of RGB radiance ``background``."""

    points: np.ndarray
    radius: np.ndarray
    curve_sizes: np.ndarray
    curve_table: np.ndarray
    tables: list
    camera_to_world: np.ndarray
    camera_type: str
    camera_size: float
    width: int
    height: int
    sun_direction: np.ndarray
    sun_irradiance: np.ndarray
    sun_angle: float
    background: np.ndarray
    curve_basis: str = "catmull_rom"
    samples: int = 64
    max_depth: int = 64
    seed: int = 0

    def save(self, path: "str | Path") -> Path:
        """Write the scene to an .npz (tables flattened by index)."""
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "tables"}
        for k, table in enumerate(self.tables):
            for f in fields(TableBCSDF):
                arrays[f"table{k}_{f.name}"] = getattr(table, f.name)
        arrays["table_count"] = len(self.tables)
        np.savez(path, **arrays)
        return Path(path)

    @classmethod
    def load(cls, path: "str | Path") -> "ReferenceScene":
        with np.load(path) as data:
            tables = [
                TableBCSDF(
                    data[f"table{k}_sin_theta_i"],
                    data[f"table{k}_values"],
                    bool(data[f"table{k}_z_symmetric"]),
                    float(data[f"table{k}_width"]),
                )
                for k in range(int(data["table_count"]))
            ]
            named = {f.name: data[f.name] for f in fields(cls) if f.name != "tables"}
        for key in ("camera_type", "curve_basis"):
            named[key] = str(named[key])
        for key in ("width", "height", "samples", "max_depth", "seed"):
            named[key] = int(named[key])
        for key in ("camera_size", "sun_angle"):
            named[key] = float(named[key])
        return cls(tables=tables, **named)


def catmull_rom_polylines(
    points: np.ndarray, radius: np.ndarray, sizes: np.ndarray, subdivisions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform Catmull-Rom curves through the control points (end points repeated, as
    Cycles does), each segment cut into ``subdivisions`` straight pieces; radius
    linear along each segment. Returns points, radii and sizes of the polylines."""
    out_p, out_r, out_n = [], [], []
    s = np.arange(subdivisions) / subdivisions
    basis = 0.5 * np.stack(
        [-(s**3) + 2 * s**2 - s, 3 * s**3 - 5 * s**2 + 2, -3 * s**3 + 4 * s**2 + s, s**3 - s**2],
        axis=1,
    )
    start = 0
    for size in sizes:
        p = points[start : start + size]
        r = radius[start : start + size]
        start += size
        padded = np.concatenate([p[:1], p, p[-1:]])
        windows = np.stack([padded[k : k + size - 1] for k in range(4)], axis=1)  # (seg, 4, 3)
        pieces = np.einsum("sk,gkc->gsc", basis, windows).reshape(-1, 3)
        rad = (r[:-1, None] * (1 - s) + r[1:, None] * s).reshape(-1)
        out_p.append(np.concatenate([pieces, p[-1:]]))
        out_r.append(np.concatenate([rad, r[-1:]]))
        out_n.append(len(out_p[-1]))
    return np.concatenate(out_p), np.concatenate(out_r), np.array(out_n)


def _llvm_library() -> None:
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


class _Geometry:
    """The polylines in Mitsuba (normalised to a unit-sized scene) and their segments."""

    def __init__(self, scene: ReferenceScene, subdivisions: int = 4) -> None:
        _llvm_library()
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
        length2 = np.maximum(_dot(axis, axis), 1e-30)
        s = np.clip(_dot(o[ray] - a, axis) / length2, 0.0, 1.0)
        r = self.ra[seg] * (1 - s) + self.rb[seg] * s
        offset = o[ray] - a - s[:, None] * axis
        inside = (_dot(offset, offset) < r * r) & (self.fiber[seg] != fiber[ray])
        ray, seg, r = ray[inside], seg[inside], r[inside]
        found = np.zeros(len(o), bool)
        segment = np.zeros(len(o), np.int64)
        distance = np.zeros(len(o))
        if len(ray):
            t = axis[inside] / np.sqrt(length2[inside])[:, None]
            q0 = o[ray] - self.a[seg]
            q0 -= _dot(q0, t)[:, None] * t
            q1 = d[ray] - _dot(d[ray], t)[:, None] * t
            a2 = np.maximum(_dot(q1, q1), 1e-12)
            half_b = _dot(q0, q1)
            root = np.sqrt(np.maximum(half_b**2 - a2 * (_dot(q0, q0) - r * r), 0.0))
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
        s = np.clip(_dot(p - a, t) / np.maximum(length, 1e-30), 0.0, 1.0)
        centre = a + s[:, None] * axis
        r = self.ra[segment] * (1 - s) + self.rb[segment] * s
        radial = p - centre
        radial -= _dot(radial, t)[:, None] * t
        n = radial / np.maximum(np.linalg.norm(radial, axis=1), 1e-30)[:, None]
        return t, n, r, centre + n * r[:, None]


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def _normalise(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=1), 1e-30)[:, None]


def fiber_angles(t: np.ndarray, w_light: np.ndarray, w_view: np.ndarray) -> tuple:
    """sin(theta) of both directions about the fiber axis t and the azimuth of
    ``w_view`` measured from ``w_light``'s (right-handed about t)."""
    sin_l, sin_v = _dot(w_light, t), _dot(w_view, t)
    u = _normalise(w_light - sin_l[:, None] * t)
    v = np.cross(t, u)
    return sin_l, sin_v, np.arctan2(_dot(w_view, v), _dot(w_view, u))


def direction_from_angles(t: np.ndarray, w_ref: np.ndarray, sin_w, phi_w) -> np.ndarray:
    """The direction at sin(theta) ``sin_w`` and azimuth ``phi_w`` from ``w_ref``'s."""
    u = _normalise(w_ref - _dot(w_ref, t)[:, None] * t)
    v = np.cross(t, u)
    cos_w = np.sqrt(np.maximum(1.0 - sin_w**2, 0.0))
    return _normalise(
        sin_w[:, None] * t
        + (cos_w * np.cos(phi_w))[:, None] * u
        + (cos_w * np.sin(phi_w))[:, None] * v
    )


def leave_fiber(p: np.ndarray, t: np.ndarray, n: np.ndarray, r: np.ndarray, d: np.ndarray):
    """Ray origins for directions ``d`` leaving surface points ``p``: just outside the
    surface, or, for directions into the tube, just outside where they leave it (the
    chord through the segment's cylinder, capped at 20 radii for near-axial ones)."""
    into = _dot(d, n) < 0.0
    across = d - _dot(d, t)[:, None] * t
    chord = -2.0 * r * _dot(n, d) / np.maximum(_dot(across, across), 1e-12)
    chord = np.where(into, np.minimum(chord, 20.0 * r), 0.0)
    exit_point = p + chord[:, None] * d
    centre = p - n * r[:, None]
    radial = exit_point - centre
    radial -= _dot(radial, t)[:, None] * t
    out = np.where(into[:, None], _normalise(radial), n)
    return exit_point + out * (1e-3 * r)[:, None]


def camera_rays(scene: ReferenceScene, geometry: _Geometry, rng, spp: int):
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
        d = _normalise(local_d @ rotation.T)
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
        sin_v = _dot(w_view, t)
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
    geometry = _Geometry(scene)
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


def result_path(scene_path: Path) -> Path:
    """Where the CLI writes a scene's result: beside it, ``NAME.reference.npz``."""
    return scene_path.with_name(scene_path.name.removesuffix(".npz") + ".reference.npz")


def same_scene(a: ReferenceScene, b: ReferenceScene) -> bool:
    """Whether two scenes hold the same values (tables included)."""
    for f in fields(ReferenceScene):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "tables":
            if len(x) != len(y) or not all(
                np.array_equal(getattr(p, g.name), getattr(q, g.name))
                for p, q in zip(x, y, strict=True)
                for g in fields(TableBCSDF)
            ):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def render_in_subprocess(
    scenes: "list[ReferenceScene]", folder: Path, reuse: bool = False
) -> list[dict]:
    """Render ``scenes`` (each with its own samples, depth and seed) in one separate
    Python process (one Mitsuba start; no LLVM beside Blender's in the caller) and
    return each one's {'mean', 'stderr', 'coverage'}. With ``reuse``, a scene whose
    file in ``folder`` holds the same values and has a result is not rendered again."""
    import subprocess

    folder.mkdir(parents=True, exist_ok=True)
    paths, todo = [], []
    for k, scene in enumerate(scenes):
        path = folder / f"scene{k}.npz"
        kept = reuse and path.exists() and result_path(path).exists()
        if not (kept and same_scene(ReferenceScene.load(path), scene)):
            scene.save(path)
            todo.append(path)
        paths.append(path)
    done = (
        subprocess.run(
            [sys.executable, str(ENTRY_POINT), *map(str, todo)], capture_output=True, text=True
        )
        if todo
        else subprocess.CompletedProcess([], 0, "", "")
    )
    if done.returncode != 0:
        raise WorkError(f"the reference renderer failed: {done.stderr.strip()[-2000:]}")
    results = []
    for path in paths:
        with np.load(result_path(path)) as data:
            results.append({k: data[k] for k in ("mean", "stderr", "coverage")})
    return results
