"""A UV-mapped triangle mesh as a cloth surface (no bpy): flat fabric coordinates
(x along U, y along V, z along the normal, in metres) mapped onto the mesh.

The UV map sets directions and the surface scale: metres per UV unit along U and V
are the medians over the triangles of |dP/du| and |dP/dv| (each triangle's affine map
solved from its corners), so a fabric laid at ``n`` ends per metre gets UV spacing
1 / (n s_v). Where the map stretches, a triangle's own |dP/dv| / s_v is the factor by
which the density measured along the surface departs from the request
(``UVSurface.stretch`` reports the spread). A point maps through the triangle whose UV
image holds it (barycentric interpolation of positions and of the vertex normals);
points outside every UV triangle (across a seam, between islands) are invalid, so
yarns end there instead of spanning the gap.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from ..base.boxgrid import BoxGrid
from ..base.errors import InputError
from ..base.memory import check_memory
from .fabric import set_paths
from .swatch import NO_DESIGN, Designs, fabric_set_bundles, fabric_yarn
from .yarn import estimated_points
from .yarn_sets import MAX_BUILD_POINTS

PATH_SAMPLES = 16  # centreline samples per crossing (fabric_paths' default)
# Centreline points one layout may make: a garment streams them (each made, cut at the
# chart and dropped unless a built level keeps it), the scarf at 64x its area 2.3e9.
MAX_PATH_POINTS = 5_000_000_000
# Peak bytes per centreline point when a build holds them all (every fiber, no level
# of detail: float64 x, y, z and the copies cutting them into runs makes; the scarf x16
# held 14 GB for 5.8e8 points in bench_garment before garments streamed them).
PATH_POINT_BYTES = 24
SMALLER = "weave a smaller mesh or a lower density"  # the advice a refused size gets
LOCATE_BATCH = 2_000_000  # points located at once when cutting yarns at the chart's edges
LOCATE_CHUNK = 131_072  # points whose candidate triangles ``locate`` tests at once (~60 MB)
MAP_BATCH_POINTS = 1 << 20  # flat points ``bundles_on_surface`` maps in one batch (~100 MB)
LOCATE_CELL = 0.25  # the locate grid's cell over the median triangle's UV box (``locate_cell``)
LOCATE_ENTRIES = 16  # the most cells a triangle is listed in on average (an upper bound)
MIN_AREA_RATIO = 1e-12  # a triangle this much smaller than the mesh's mean is degenerate
# A face whose UV area is this much smaller, for its 3D area, than the mesh's median
# (100x the median stretch along a side) has degenerate UVs: yarns would bunch there.
MAX_AREA_STRETCH = 1e4
UV_TOLERANCE = 1e-6  # of the chart's span: float32 fiber points on its edge stay on it
# A bound point's UV is kept this far inside the chart's bounds (of its span; 10 nm on
# a 10 cm sheet): Blender's Sample UV Surface finds no face for a UV past them.
BOUND_INSET = 1e-7


def locate_cell(low: np.ndarray, high: np.ndarray, least: np.ndarray) -> np.ndarray:
    """The cell (per UV axis) of the grid ``UVSurface.locate`` looks triangles up in,
    for triangles' UV boxes ``low``..``high`` (T, 2): ``LOCATE_CELL`` of the median
    box, each axis at least ``least``, grown by half while the triangles would be
    listed in more than ``LOCATE_ENTRIES`` cells each on average (a mesh of a few
    large faces among many small ones; the count is bounded above by each box's
    cells). On the x16 scarf's 153 600 triangles: cells 0.375 of the median box, 13.4
    per triangle, a million points located in 0.65 s against 1.11 s with cells of
    the median box (4 a triangle), the same triangles and weights; the grid's peak
    while built 149 MB against 49 MB."""
    median = np.median(high - low, axis=0)
    cell = np.maximum(LOCATE_CELL * median, least)
    while cell[0] < median[0] or cell[1] < median[1]:
        listed = np.prod(np.floor((high - low) / cell) + 2.0, axis=1).sum()
        if listed <= LOCATE_ENTRIES * len(low):
            break
        cell = np.minimum(1.5 * cell, np.maximum(median, least))  # never under least
    return cell


@dataclass
class UVSurface:
    """``positions`` (V, 3) m, ``triangles`` (T, 3) vertex indices, ``uv`` (T, 3, 2) the
    UV of each triangle corner (UVs live on face corners, so seams are allowed);
    ``faces`` (T,) the mesh face each triangle belongs to (named in errors)."""

    positions: np.ndarray
    triangles: np.ndarray
    uv: np.ndarray
    faces: "np.ndarray | None" = None
    normals: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=np.float64)
        self.triangles = np.asarray(self.triangles, dtype=np.int64)
        self.uv = np.asarray(self.uv, dtype=np.float64)
        if self.triangles.ndim != 2 or self.triangles.shape[1:] != (3,) or not len(self.triangles):
            raise InputError("the mesh has no faces: nothing to weave onto")
        if self.uv.shape != (len(self.triangles), 3, 2):
            raise InputError("the mesh has no UV map: unwrap it (UV > Unwrap) first")
        for name, array in (("positions", self.positions), ("uv", self.uv)):
            if not np.all(np.isfinite(array)):
                raise InputError(f"the mesh's {name} hold NaN or infinite values")
        if self.triangles.min() < 0 or self.triangles.max() >= len(self.positions):
            raise InputError("the mesh's faces name vertices it does not have")
        corners = self.positions[self.triangles]
        cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        area = 0.5 * np.linalg.norm(cross, axis=1)
        uv_area = 0.5 * np.abs(
            _cross2(self.uv[:, 1] - self.uv[:, 0], self.uv[:, 2] - self.uv[:, 0])
        )
        bad_area = area <= MIN_AREA_RATIO * max(float(area.mean()), 1e-300)
        self._refuse_faces(bad_area, "zero-area faces", "merge by distance")
        stretch = area / np.maximum(uv_area, 1e-300)
        typical = float(np.median(stretch[~bad_area])) if (~bad_area).any() else 1.0
        bad_uv = (uv_area <= MIN_AREA_RATIO * max(float(uv_area.mean()), 1e-300)) | (
            stretch > MAX_AREA_STRETCH * typical
        )
        self._refuse_faces(
            bad_uv,
            f"faces with degenerate UVs (UV area under 1/{MAX_AREA_STRETCH:g} of their share)",
            "re-unwrap them",
        )
        self._normals()
        self._jacobians()
        self._grid()

    def moved(self, positions: np.ndarray) -> "UVSurface":
        """The same mesh (triangles, UVs, chart grid) with its vertices at ``positions``
        (V, 3) m - a frame of its deformation - keeping this surface's metres per UV
        unit, so a fabric laid on it lies at the same UVs (its yarns follow the surface:
        where the mesh stretches, their spacing stretches with it; ``spacing_factors``).
        Refuses positions of another vertex count or with NaN or infinite values."""
        positions = np.asarray(positions, dtype=np.float64)
        if positions.shape != self.positions.shape:
            raise InputError(
                f"the mesh has {len(positions)} vertices at this frame against "
                f"{len(self.positions)} as woven: a deformation must keep its vertices"
            )
        if not np.all(np.isfinite(positions)):
            raise InputError("the mesh's positions hold NaN or infinite values at this frame")
        frame = copy.copy(self)
        frame.positions = positions
        frame._normals()
        frame._jacobians()
        frame.scale_u, frame.scale_v = self.scale_u, self.scale_v
        return frame

    def spacing_factors(
        self, metres_per_uv: "tuple[float, float] | None" = None
    ) -> dict[str, tuple[float, float]]:
        """How far a fabric laid at ``metres_per_uv`` (s_u, s_v; default this surface's
        scale, as on a ``moved`` surface) is stretched where it lies: the range over
        the triangles of |dP/du| / s_u (the weft's spacing along the warp, 'along_u'),
        of |dP/dv| / s_v ('along_v'), and of the angle between the surface's U and V
        directions in degrees ('uv_angle_deg', 90 unsheared) - for a frame of a
        deforming mesh, the stretch it gives the cloth as woven."""
        scale_u, scale_v = metres_per_uv or (self.scale_u, self.scale_v)
        along_u = np.linalg.norm(self.dp_du, axis=1) / scale_u
        along_v = np.linalg.norm(self.dp_dv, axis=1) / scale_v
        cosine = np.einsum("ij,ij->i", self.dp_du, self.dp_dv) / np.maximum(
            np.linalg.norm(self.dp_du, axis=1) * np.linalg.norm(self.dp_dv, axis=1), 1e-300
        )
        angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
        named = {"along_u": along_u, "along_v": along_v, "uv_angle_deg": angle}
        return {name: (float(v.min()), float(v.max())) for name, v in named.items()}

    def _normals(self) -> None:
        """Vertex normals: each vertex's face normals weighted by area."""
        corners = self.positions[self.triangles]
        cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        vertex_normals = np.zeros_like(self.positions)
        np.add.at(vertex_normals, self.triangles.ravel(), np.repeat(cross, 3, axis=0))
        self.normals = vertex_normals / np.maximum(
            np.linalg.norm(vertex_normals, axis=1, keepdims=True), 1e-300
        )

    def _refuse_faces(self, bad: np.ndarray, what: str, fix: str) -> None:
        """Refuse the mesh when any triangle is ``bad``, naming how many faces of how
        many and the first few (mesh face indices when ``faces`` is given)."""
        if not bad.any():
            return
        faces = self.faces if self.faces is not None else np.arange(len(bad))
        named = np.unique(np.asarray(faces)[bad])
        total = len(np.unique(faces))
        listed = ", ".join(map(str, named[:5])) + (", ..." if len(named) > 5 else "")
        raise InputError(
            f"the mesh has {len(named)} {what} of {total} (faces {listed}): {fix} before weaving"
        )

    def _jacobians(self) -> None:
        """Per triangle dP/du and dP/dv (m per UV unit) from its corners."""
        p = self.positions[self.triangles]
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        d1, d2 = self.uv[:, 1] - self.uv[:, 0], self.uv[:, 2] - self.uv[:, 0]
        det = _cross2(d1, d2)
        self.dp_du = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / det[:, None]
        self.dp_dv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) / det[:, None]
        self.scale_u = float(np.median(np.linalg.norm(self.dp_du, axis=1)))
        self.scale_v = float(np.median(np.linalg.norm(self.dp_dv, axis=1)))

    @property
    def stretch(self) -> tuple[float, float]:
        """Smallest and largest ratio of a triangle's metres per UV unit (along U and V)
        to the surface's: 1, 1 for a map without stretch."""
        factors = self.spacing_factors()
        low, high = zip(factors["along_u"], factors["along_v"], strict=True)
        return min(low), max(high)

    def _grid(self) -> None:
        """The triangles' UV boxes on a grid of cells (``locate_cell``), and each
        triangle's inverse UV edge matrix (for barycentric coordinates)."""
        low, high = self.uv.min(axis=1), self.uv.max(axis=1)
        self.uv_low, self.uv_high = low.min(axis=0), high.max(axis=0)
        span = np.maximum(self.uv_high - self.uv_low, 1e-12)
        self.grid = BoxGrid(low, high, locate_cell(low, high, 1e-6 * span))
        edges = np.stack([self.uv[:, 1] - self.uv[:, 0], self.uv[:, 2] - self.uv[:, 0]], axis=2)
        inverse = np.linalg.inv(edges)  # (T, 2, 2): uv offset -> (w1, w2)
        # w_k = c_k0 + c_k1 u + c_k2 v for corners k = 1, 2: one row of 6 per triangle
        offset = -np.einsum("tij,tj->ti", inverse, self.uv[:, 0])
        self._barycentric = np.concatenate(
            [offset[:, :1], inverse[:, 0], offset[:, 1:], inverse[:, 1]], axis=1
        )

    def locate(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For UV points (N, 2): the triangle holding each (-1 outside every one) and
        its barycentric coordinates (N, 3). Points within ``UV_TOLERANCE`` of the
        chart's bounds (float32 fibers on its edge) count as on them."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        low, high = self.uv_low, self.uv_low + self.uv_span
        edge = UV_TOLERANCE * np.maximum(self.uv_span, 1e-12)
        uv = np.where((uv >= low - edge) & (uv <= high + edge), np.clip(uv, low, high), uv)
        found = np.full(len(uv), -1)
        weights = np.zeros((len(uv), 3))
        for start in range(0, len(uv), LOCATE_CHUNK):  # a point has ~8 candidates
            part = uv[start : start + LOCATE_CHUNK]
            point, tri = self.grid.candidates(part)
            c = self._barycentric[tri]
            u, v = part[point, 0], part[point, 1]
            w1 = c[:, 0] + c[:, 1] * u + c[:, 2] * v
            w2 = c[:, 3] + c[:, 4] * u + c[:, 5] * v
            w0 = 1.0 - w1 - w2
            hit = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
            at = start + point[hit]
            found[at] = tri[hit]
            weights[at] = np.stack([w0[hit], w1[hit], w2[hit]], axis=1)
        return found, weights

    def bound_uv(self, uv: np.ndarray) -> np.ndarray:
        """The UV a fiber point (..., 2) is bound to for following the mesh: its own,
        clipped ``BOUND_INSET`` inside the chart's bounds - a fiber sticking past the
        chart's edge (a yarn radius at most, where a yarn is cut there) follows the
        edge."""
        span = np.maximum(self.uv_span, 1e-12)
        return np.clip(uv, self.uv_low + BOUND_INSET * span, self.uv_low + (1 - BOUND_INSET) * span)

    @property
    def uv_span(self) -> np.ndarray:
        """Width and height of the UV chart's bounds (UV units; found once, every
        ``locate`` asks)."""
        return self.uv_high - self.uv_low

    @property
    def metres_per_uv(self) -> np.ndarray:
        """The surface's median scale along U and V (m per UV unit)."""
        return np.array([self.scale_u, self.scale_v])

    def uv_of_flat(self, xy_m: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """UV of flat fabric coordinates (x along U, y along V; m) laid from ``origin``."""
        return origin + np.asarray(xy_m) / self.metres_per_uv

    def scale_summary(self) -> dict:
        """Metres per UV unit and stretch, as built objects record them."""
        return {"metres_per_uv": self.metres_per_uv.tolist(), "stretch": list(self.stretch)}

    def map_flat(self, points: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat fabric points (N, 3: x along U, y along V, z up; m) placed from UV
        ``origin`` at the surface's scale (``map``)."""
        uv = self.uv_of_flat(points[:, :2], origin)
        return self.map(uv[:, 0], uv[:, 1], points[:, 2])

    def map_yarn(self, points: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat fibers (F, S, 3) sharing S axis samples (one yarn's), mapped by the
        surface's first-order map at each sample's fiber centroid c: S(c) + J (p - c),
        J = [dP/du / s_u, dP/dv / s_v, normal] of c's triangle. It differs from ``map``
        by at most about offset x the angle the normal turns across one face (faceting)
        plus offset^2 / R on a surface bent to radius R: 2 um for a wool yarn on a 5 mm
        cylinder of 1.4 degree facets (``test_lod``).
        Samples whose centroid lies off the chart only at the yarn's ends (a cut yarn's
        last fraction of a yarn width) are mapped about the nearest sample on it.
        Returns the points and whether each sample is mapped."""
        return next(self.map_yarns([points], origin))

    def map_yarns(self, yarns: "list[np.ndarray]", origin: np.ndarray) -> Iterator:
        """``map_yarn`` of each of ``yarns`` (each (F, S, 3)) in turn, their centroids
        located in one batch."""
        if not yarns:
            return
        centres = [points.mean(axis=0).astype(np.float64) for points in yarns]
        found, weights = self.locate(self.uv_of_flat(np.concatenate(centres)[:, :2], origin))
        cuts = np.cumsum([len(c) for c in centres])[:-1]
        parts = zip(yarns, centres, np.split(found, cuts), np.split(weights, cuts), strict=True)
        for part in parts:  # one at a time: a yarn's float64 map is freed before the next
            yield self._map_about(*part)

    def _map_about(
        self, points: np.ndarray, centre: np.ndarray, found: np.ndarray, weights: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``map_yarn``'s first-order map of ``points`` about their samples' centroids
        ``centre`` (S, 3), located in triangles ``found`` at barycentrics ``weights``."""
        valid = found >= 0
        inside = np.flatnonzero(valid)
        if len(inside) and np.all(valid[inside[0] : inside[-1] + 1]):
            anchor = np.clip(np.arange(len(valid)), inside[0], inside[-1])
            valid = np.ones_like(valid)
        else:
            anchor = np.arange(len(valid))
        tri = np.maximum(found[anchor], 0)
        position, normal = self._interpolate(tri, weights[anchor])
        base = position + centre[anchor, 2:3] * normal
        offset = points - centre[anchor][None].astype(points.dtype)
        mapped = (
            base[None]
            + offset[..., 0:1] * (self.dp_du[tri] / self.scale_u)[None]
            + offset[..., 1:2] * (self.dp_dv[tri] / self.scale_v)[None]
            + offset[..., 2:3] * normal[None]
        )
        return np.where(valid[None, :, None], mapped, 0.0), valid

    def _interpolate(self, tri: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (N, 3) and unit interpolated normal at barycentric ``weights`` (N, 3)
        of triangles ``tri`` (N,)."""
        corners = self.triangles[tri]
        position = np.einsum("nk,nkc->nc", weights, self.positions[corners])
        normal = np.einsum("nk,nkc->nc", weights, self.normals[corners])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        return position, normal

    def map(
        self, u: np.ndarray, v: np.ndarray, height: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Points at UV (u, v), ``height`` m along the interpolated normal: (N, 3) and
        whether each landed on the mesh (invalid points are NaN-free zeros)."""
        found, weights = self.locate(np.stack([np.ravel(u), np.ravel(v)], axis=1))
        valid = found >= 0
        position, normal = self._interpolate(np.maximum(found, 0), weights)
        points = position + np.ravel(height)[:, None] * normal
        return np.where(valid[:, None], points, 0.0), valid


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def surface_paths(
    surface: UVSurface, paths: list[np.ndarray], origin_uv: tuple[float, float] = (0.0, 0.0)
) -> list[np.ndarray]:
    """Flat fabric polylines (x along U, y along V, z up; m) laid on the surface from
    ``origin_uv``: u = u0 + x / s_u, v = v0 + y / s_v, z along the normal. A polyline
    leaving the UV chart is cut there: each run of at least two points on the mesh is
    one yarn."""
    origin = np.asarray(origin_uv, dtype=np.float64)
    return [surface.map_flat(run, origin)[0] for run in runs_on_surface(surface, paths, origin)]


@dataclass
class SurfaceLayout:
    """A fabric laid over a surface's whole UV chart: yarn counts, the UV origin of flat
    (0, 0), the chart's size in metres, and the flat centrelines (``set_paths``, made
    when asked; ``check_size`` refuses, before all of them are held at once, more than
    ``MAX_PATH_POINTS`` or the memory a build may use)."""

    warps: int
    wefts: int
    origin: np.ndarray
    width_m: float
    height_m: float
    fabric: object = field(repr=False)
    fiber: object = field(repr=False)

    def check_size(self) -> None:
        """Refuse a layout whose flat centrelines would pass ``MAX_PATH_POINTS``, before
        anything is generated."""
        points = self.path_points()
        if points > MAX_PATH_POINTS:
            raise InputError(
                f"{self.description()} need {points:.3g} centreline points, over the limit of "
                f"{MAX_PATH_POINTS:.3g} (surface.MAX_PATH_POINTS, ~24 bytes each): {SMALLER}"
            )

    def check_memory_to_hold(self) -> None:
        """Refuse, before anything is generated, to hold every flat centreline at once
        (a build without level of detail) past the memory a build may use
        (``base.memory``); a garment streams them and needs no such check."""
        needed = self.path_points() * PATH_POINT_BYTES
        check_memory(f"{self.description()} (their centrelines)", needed, SMALLER)

    def path_points(self) -> int:
        return 2 * self.warps * self.wefts * PATH_SAMPLES

    def description(self) -> str:
        size = f"{self.width_m:.3g} x {self.height_m:.3g} m"
        return f"{self.warps} x {self.wefts} yarns over a {size} mesh"

    def set_paths(self, which: int, samples_of=None) -> Iterator[np.ndarray]:
        """The flat centrelines of the warp (``which`` 0) or the weft (1), made one at a
        time and kept by no one but the caller (``fabric.set_paths``, ``PATH_SAMPLES``
        per crossing); with ``samples_of`` (a yarn's index -> its samples per crossing,
        0: not made), only those yarns, as (index, centreline) pairs."""
        paths = set_paths(
            self.fabric, self.fiber, self.warps, self.wefts, which, PATH_SAMPLES, samples_of
        )
        return paths if samples_of is not None else (path for _, path in paths)

    @property
    def warp_paths(self) -> list:
        """Every warp centreline (made anew on each use: a garment streams them)."""
        return list(self.set_paths(0))

    @property
    def weft_paths(self) -> list:
        return list(self.set_paths(1))

    def summary(self, surface: UVSurface) -> dict:
        """Yarn counts, metres per UV unit and stretch (recorded on built objects)."""
        return {"warps": self.warps, "wefts": self.wefts, **surface.scale_summary()}


def surface_layout(surface: UVSurface, fabric, fiber) -> SurfaceLayout:
    """Warps (along U) and wefts (along V) covering the UV chart at the fabric's ends
    and picks per cm measured along the surface (at the median scale)."""
    width_m, height_m = surface.uv_span * surface.metres_per_uv
    warps = int(height_m * fabric.ends_per_cm * 100.0)
    wefts = int(width_m * fabric.picks_per_cm * 100.0)
    if warps < 1 or wefts < 1:
        raise InputError(
            f"the mesh is smaller than one thread spacing ({width_m:.3g} x {height_m:.3g} m "
            f"at {fabric.ends_per_cm:g} x {fabric.picks_per_cm:g} /cm)"
        )
    half = np.array([0.5 / (fabric.picks_per_cm * 100.0), 0.5 / (fabric.ends_per_cm * 100.0)])
    origin = surface.uv_of_flat(half, surface.uv_low)
    layout = SurfaceLayout(warps, wefts, origin, float(width_m), float(height_m), fabric, fiber)
    layout.check_size()
    return layout


def fabric_on_surface(
    surface: UVSurface, fabric, fiber, yarn, progress=None, designs: Designs = NO_DESIGN
) -> tuple[list, list, dict]:
    """Warp (along U) and weft (along V) fiber bundles of ``fabric`` covering the
    surface's UV chart (``surface_layout``), generated flat
    (``swatch.fabric_set_bundles``, each yarn of the look its set's design lays at its
    index across the chart) and mapped point by point; a yarn is cut where its
    centreline leaves the chart, and fibers of a cut yarn that run off the mesh are
    dropped. Returns the bundles and a summary (yarn counts, scales, stretch)."""
    layout = surface_layout(surface, fabric, fiber)
    layout.check_memory_to_hold()
    _check_size(fabric, fiber, yarn, layout)
    flat, indices = [], []
    for which in (0, 1):
        runs = list(runs_on_surface(surface, layout.set_paths(which), layout.origin, True))
        flat.append([run for _, run in runs])
        indices.append([index for index, _ in runs])
    sets = fabric_set_bundles(
        fabric, fiber, yarn, *flat, progress, designs=designs, indices=(indices[0], indices[1])
    )
    warp, weft = (bundles_on_surface(surface, bundles, layout.origin) for bundles in sets)
    return warp, weft, layout.summary(surface)


def bundles_on_surface(
    surface: UVSurface, bundles: list, origin: np.ndarray, bind: bool = True
) -> list:
    """Flat bundles mapped onto the surface, the emptied ones dropped: a yarn's fibers by
    ``UVSurface.map_yarn`` while all its axis samples are on the mesh (every yarn's
    samples located in one batch, ``map_yarns``), hairs and yarns at the chart's edge
    point by point (``map_flat``, in batches), less the fibers with a point off the
    mesh; with ``bind`` (fibers built as curves; not a volume's proxies) each point's UV
    and height kept as ``surface_uvh``."""
    yarn = [b.points.shape[0] > 1 and not np.all(b.flyaway == 2) for b in bundles]
    yarn_maps = surface.map_yarns(
        [b.points for b, y in zip(bundles, yarn, strict=True) if y], origin
    )
    mapped: list = [None] * len(bundles)
    pending = []  # bundles mapped point by point
    for k, (bundle, is_yarn) in enumerate(zip(bundles, yarn, strict=True)):
        if is_yarn:
            points, on_mesh = next(yarn_maps)
            if on_mesh.all():
                uvh = _bound_uvh(surface, bundle, origin) if bind else None
                mapped[k] = replace(bundle, points=points.astype(np.float32), surface_uvh=uvh)
                continue
        pending.append(k)
    pointwise = _points_on_surface(surface, [bundles[k] for k in pending], origin)
    for k, (points, keep) in zip(pending, pointwise, strict=True):
        if keep.any():
            uvh = _bound_uvh(surface, bundles[k], origin)[keep] if bind else None
            mapped[k] = replace(
                bundles[k].select(keep), points=points[keep].astype(np.float32), surface_uvh=uvh
            )
    return [m for m in mapped if m is not None]


def _bound_uvh(surface: UVSurface, bundle, origin: np.ndarray) -> np.ndarray:
    """Each of the flat bundle's points' bound UV and height (F, S, 3) float32."""
    uv = surface.bound_uv(surface.uv_of_flat(bundle.points[..., :2], origin))
    return np.concatenate([uv, bundle.points[..., 2:]], axis=-1).astype(np.float32)


def _points_on_surface(surface: UVSurface, bundles: list, origin: np.ndarray) -> Iterator:
    """Per bundle, its points mapped one by one (``map_flat``; bundles in batches of up
    to ``MAP_BATCH_POINTS`` points) (F, S, 3) and which of its fibers lie wholly on the
    mesh (F,)."""
    batch: list = []
    sizes: list[int] = []
    total = 0  # points in the batch
    for k, bundle in enumerate(bundles):
        batch.append(bundle)
        sizes.append(bundle.points.shape[0] * bundle.points.shape[1])
        total += sizes[-1]
        if total < MAP_BATCH_POINTS and k < len(bundles) - 1:
            continue
        flat = np.concatenate([b.points.reshape(-1, 3) for b in batch]).astype(np.float64)
        points, valid = surface.map_flat(flat, origin)
        cuts = np.cumsum(sizes)[:-1]
        for b, mapped, on in zip(batch, np.split(points, cuts), np.split(valid, cuts), strict=True):
            yield mapped.reshape(b.points.shape), on.reshape(b.points.shape[:2]).all(axis=1)
        batch, sizes, total = [], [], 0


def _stretches(valid: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of each run of at least two consecutive True values of ``valid``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], valid.astype(np.int8), [0]])))
    return [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= 2]


def polylines_on_surface(
    surface: UVSurface, polylines: list[np.ndarray], origin: np.ndarray
) -> list[np.ndarray]:
    """Flat polylines (each (N, 3)) mapped onto the surface point by point
    (``map_flat``), all in one batch; a polyline with points off the mesh is split
    there into its stretches of at least two points on it."""
    return [piece for _, piece in numbered_polylines_on_surface(surface, polylines, origin)]


def numbered_polylines_on_surface(
    surface: UVSurface, polylines: list[np.ndarray], origin: np.ndarray
) -> list[tuple[int, np.ndarray]]:
    """``polylines_on_surface``, each stretch with the index of its flat polyline."""
    if not polylines:
        return []
    points, valid = surface.map_flat(np.concatenate(polylines).astype(np.float64), origin)
    cuts = np.cumsum([len(p) for p in polylines])[:-1]
    out = []
    pairs = zip(np.split(points, cuts), np.split(valid, cuts), strict=True)
    for i, (mapped, on) in enumerate(pairs):
        out += [(i, mapped)] if on.all() else [(i, mapped[a:b]) for a, b in _stretches(on)]
    return out


def _check_size(fabric, fiber, yarn, layout: SurfaceLayout):
    """Refuse, before any fiber exists, a fabric whose fibers would pass
    ``yarn_sets.MAX_BUILD_POINTS`` on the layout's chart (every yarn spanning it;
    ``yarn_set_bundles`` checks the cut yarns again)."""
    warps, wefts, width_m, height_m = layout.warps, layout.wefts, layout.width_m, layout.height_m
    total = 0
    for count, length, tex in (
        (warps, width_m, fabric.warp_tex),
        (wefts, height_m, fabric.weft_tex),
    ):
        straight = np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]])
        total += count * estimated_points(straight, fabric_yarn(fabric, fiber, yarn, tex))
    if total > MAX_BUILD_POINTS:
        raise InputError(
            f"{warps} x {wefts} yarns over a {width_m:.3g} x {height_m:.3g} m mesh need about "
            f"{total:.3g} fiber points, over the limit of {MAX_BUILD_POINTS:.3g}: weave a "
            "smaller mesh or a lower density, or build with level of detail (representation "
            "'auto')"
        )


def runs_on_surface(
    surface: UVSurface, paths: Iterable[np.ndarray], origin: np.ndarray, with_index: bool = False
) -> Iterator:
    """Each run of at least two points of the flat polylines whose centreline lies on
    the UV chart (located in batches of about ``LOCATE_BATCH`` points, see
    ``on_chart``), as the polylines arrive; with ``with_index``, (index of its
    polyline, run) pairs. A run is a view into its polyline."""
    numbered = numbered_runs_on_surface(surface, enumerate(paths), origin)
    return numbered if with_index else (run for _, run in numbered)


def numbered_runs_on_surface(
    surface: UVSurface, numbered: Iterable[tuple[int, np.ndarray]], origin: np.ndarray
) -> Iterator[tuple[int, np.ndarray]]:
    """``runs_on_surface`` of (number, polyline) pairs: (number, run) pairs."""
    batch, size = [], 0
    for number, path in numbered:
        batch.append((number, path))
        size += len(path)
        if size >= LOCATE_BATCH:
            yield from _runs_of_batch(surface, batch, origin)
            batch, size = [], 0
    if batch:
        yield from _runs_of_batch(surface, batch, origin)


def _runs_of_batch(surface, batch: list, origin) -> Iterator[tuple[int, np.ndarray]]:
    paths = [path for _, path in batch]
    flat = np.concatenate(paths)
    cuts = np.cumsum([len(p) for p in paths])[:-1]
    uv = surface.uv_of_flat(flat[:, :2], origin)
    on = on_chart(surface, uv, cuts)
    for (number, part), valid in zip(batch, np.split(on, cuts), strict=True):
        for a, b in _stretches(valid):
            yield number, part[a:b]


def on_chart(surface: UVSurface, uv: np.ndarray, starts: np.ndarray, stride: int = 8) -> np.ndarray:
    """Whether each UV point (N, 2) of polylines (concatenated; each after the first
    begins at an index in ``starts``) lies on the chart: every ``stride``-th point and
    each polyline's ends are located, and the points between two that agree take
    their answer (the rest are located one by one), so a chart edge is found exactly
    and a gap in the chart narrower than ``stride`` samples may be missed. The first
    point after a step that jumps in 3D (``steps_that_jump``: two panels whose UV
    islands touch) is off the chart too, so the yarn is cut there."""
    ends = np.r_[np.arange(0, len(uv), stride), starts, np.asarray(starts) - 1, len(uv) - 1]
    probe = np.unique(ends.astype(np.int64))
    probe_tri, probe_weights = surface.locate(uv[probe])
    inside = probe_tri >= 0
    valid = np.repeat(inside[:-1], np.diff(probe))
    valid = np.r_[valid, inside[-1]]
    differ = np.flatnonzero(inside[:-1] != inside[1:])
    if len(differ):
        starts_at, counts = probe[differ], np.diff(probe)[differ]
        between = np.concatenate(
            [np.arange(a, a + c + 1) for a, c in zip(starts_at, counts, strict=True)]
        )
        valid[between] = surface.locate(uv[between])[0] >= 0
    first = np.zeros(len(uv), dtype=bool)
    first[np.asarray(starts, dtype=np.int64)] = True
    pair = np.flatnonzero(inside[:-1] & inside[1:] & ~first[probe[1:]])
    # Between probes a jump adds to up to ``stride`` honest steps: screen them finer.
    screen = 1.0 + (JUMP_RATIO - 1.0) / stride
    located = (
        (probe_tri[pair], probe_weights[pair]),
        (probe_tri[pair + 1], probe_weights[pair + 1]),
    )
    suspect = pair[steps_that_jump(surface, uv[probe[pair]], uv[probe[pair + 1]], screen, located)]
    if len(suspect):
        step = np.concatenate([np.arange(probe[k], probe[k + 1]) for k in suspect])
        step = step[~first[step + 1]]
        jumps = step[steps_that_jump(surface, uv[step], uv[step + 1])]
        valid[jumps + 1] = False
    return valid


JUMP_RATIO = 2.0  # a step this many times what the UV map predicts crosses a 3D gap


def steps_that_jump(
    surface: UVSurface,
    uv_from: np.ndarray,
    uv_to: np.ndarray,
    ratio: float = JUMP_RATIO,
    located: "tuple | None" = None,
) -> np.ndarray:
    """Whether each step between UV points (both on the chart) goes further in 3D than
    ``ratio`` times what either end's triangle maps the UV step to: the surface
    is not continuous there (UV islands that touch while their panels are apart, a
    seam's two sides). Steps with an end off the chart are False. ``located``: both
    ends' ``UVSurface.locate`` when the caller has them."""
    (tri_a, w_a), (tri_b, w_b) = located or (surface.locate(uv_from), surface.locate(uv_to))
    both = (tri_a >= 0) & (tri_b >= 0)
    tri_a, tri_b = np.maximum(tri_a, 0), np.maximum(tri_b, 0)
    moved = np.linalg.norm(
        surface._interpolate(tri_b, w_b)[0] - surface._interpolate(tri_a, w_a)[0], axis=1
    )
    d = np.asarray(uv_to, np.float64) - np.asarray(uv_from, np.float64)
    predicted = np.maximum(
        *(
            np.linalg.norm(surface.dp_du[t] * d[:, :1] + surface.dp_dv[t] * d[:, 1:], axis=1)
            for t in (tri_a, tri_b)
        )
    )
    return both & (moved > ratio * predicted + 1e-12)
