"""Tabulated far-field BCSDF of a fiber, baked by the Monte-Carlo tracer.

Convention (d'Eon et al. 2011; Marschner et al. 2003): outgoing radiance
L_o(w_o) = integral S(w_i, w_o) L_i(w_i) cos(theta_i) dw_i, with directions in the
fiber frame (axis z; theta the longitudinal angle from the normal plane, phi the
azimuth) pointing away from the fiber. Light arrives from azimuth phi_i = 0; the fiber
is rotated by psi about its axis. Integrated over the offset, with W(w_i) the
profile's projected width and D its (equivalent) diameter:

    S(w_i, w_o) = W(w_i) p(w_o | w_i) / (D cos theta_o),

p the fraction of the intercepted power scattered per steradian. This form is
reciprocal, S(w_i, w_o) = S(w_o, w_i), because W cos(theta_i) p is the differential
scattering cross-section per unit length. The albedo (energy) per incidence is
integral p dw_o = fraction of the intercepted light that leaves; 1 without absorption.

Tables bin the exit direction uniformly in sin(theta_o) in [-1, 1] and phi_o in
[-pi, pi), and hold nodes in incidence: theta_i at the exit grid's bin centres (so
reciprocity can be checked node to node) and psi over the range the profile's symmetry
leaves (none for a circle; [0, pi/k] for a k-fold mirror-symmetric profile).
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import sys
import time
import warnings
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from . import storage
from .crosssection import CrossSection, get_cross_section
from .dyes import Dye, absorption_coefficient, dye_name
from .errors import InputError, WorkError
from .fibers import FiberSpec, get_fiber, own_cross_section
from .storage import atomic_write, content_key
from .tracer import ORDERS, Optics, TraceStats, trace_incidence
from .validation import check_int, lookup

TRACER_VERSION = 1


@dataclass(frozen=True)
class Quality:
    """Resolution and ray budget of a bake."""

    n_theta_o: int
    n_phi_o: int
    n_psi: int  # psi nodes over [0, pi] (fewer for higher symmetry)
    rays_per_incidence: int

    def __post_init__(self) -> None:
        for name, low, high in (
            ("n_theta_o", 2, 512),
            ("n_phi_o", 2, 1024),
            ("n_psi", 1, 64),
            ("rays_per_incidence", 100, MAX_RAYS_PER_INCIDENCE),
        ):
            check_int(f"Quality.{name}", getattr(self, name), low, high)
        if self.n_theta_o % 2:
            raise InputError(
                f"Quality.n_theta_o must be even (bins symmetric about theta_o = 0), "
                f"got {self.n_theta_o}"
            )


# A bake traces n_theta_i x n_psi x rays paths; 2e7 per node is ~20x the 'high' level.
MAX_RAYS_PER_INCIDENCE = 20_000_000


@dataclass(frozen=True)
class QualityLevel:
    """One named bake quality: its resolution and budget, and how the UI names it."""

    quality: Quality
    label: str
    description: str
    estimate: str  # wall time of a first bake on two cores


QUALITY_LEVELS = {
    "draft": QualityLevel(
        Quality(n_theta_o=16, n_phi_o=32, n_psi=4, rays_per_incidence=20_000),
        "Draft",
        "Seconds per bake; noisy tables",
        "~5 s",
    ),
    "default": QualityLevel(
        Quality(n_theta_o=24, n_phi_o=48, n_psi=7, rays_per_incidence=220_000),
        "Default",
        "Tens of seconds per bake; ~3 % table error",
        "10-50 s",
    ),
    "high": QualityLevel(
        Quality(n_theta_o=48, n_phi_o=96, n_psi=13, rays_per_incidence=1_000_000),
        "High",
        "Minutes per bake",
        "minutes",
    ),
}
QUALITIES = {name: level.quality for name, level in QUALITY_LEVELS.items()}
# Rough fibers (mean facet angle >= 10 deg: cotton) scatter into lobes at least 20 deg
# wide; exit bins a third coarser still resolve them and halve the noise per bin.
ROUGH_FIBER_DEG = 10.0


def quality_for(name: str, fiber: FiberSpec) -> Quality:
    """The named quality preset, with exit bins matched to the fiber's lobe width."""
    q = lookup("quality", QUALITIES, name)
    if fiber.microfacet_angle_deg < ROUGH_FIBER_DEG:
        return q
    coarser = max(8, 2 * round(q.n_theta_o / 3))
    return Quality(coarser, 2 * coarser, q.n_psi, q.rays_per_incidence)


def sin_theta_centres(n_theta_o: int) -> np.ndarray:
    """sin(theta_o) at the centres of ``n_theta_o`` bins uniform in [-1, 1]."""
    return -1.0 + (np.arange(n_theta_o) + 0.5) * 2.0 / n_theta_o


def phi_centres(n_phi_o: int) -> np.ndarray:
    """phi_o (rad) at the centres of ``n_phi_o`` bins uniform in [-pi, pi)."""
    return -math.pi + (np.arange(n_phi_o) + 0.5) * 2.0 * math.pi / n_phi_o


def exit_bin_solid_angle(n_theta_o: int, n_phi_o: int) -> float:
    """Solid angle of one exit bin (sr); bins are equal-area."""
    return (2.0 / n_theta_o) * (2.0 * math.pi / n_phi_o)


def exit_bins(
    sin_theta: np.ndarray, phi: np.ndarray, n_theta_o: int, n_phi_o: int
) -> tuple[np.ndarray, np.ndarray]:
    """Exit bin indices: uniform in sin(theta_o) over [-1, 1], phi_o over [-pi, pi)."""
    bt = np.clip(((sin_theta + 1.0) * 0.5 * n_theta_o).astype(np.int64), 0, n_theta_o - 1)
    wrapped = np.mod(phi + math.pi, 2.0 * math.pi)
    bp = np.clip((wrapped / (2.0 * math.pi) * n_phi_o).astype(np.int64), 0, n_phi_o - 1)
    return bt, bp


def incidence_nodes(section: CrossSection, quality: Quality) -> tuple[np.ndarray, np.ndarray]:
    """theta_i nodes (rad) and psi nodes (rad) a table of this profile needs."""
    centres = np.arcsin(sin_theta_centres(quality.n_theta_o))
    z_symmetric = section.cuticle_tilt_deg == 0.0
    theta = centres[centres > 0.0] if z_symmetric else centres
    k = section.rotation_order
    if k == 0:
        psi = np.zeros(1)
    elif section.mirror:
        n = max(2, int(math.ceil((quality.n_psi - 1) / k)) + 1)
        psi = np.linspace(0.0, math.pi / k, n)
    else:
        n = max(2, int(math.ceil(2 * (quality.n_psi - 1) / k)))
        psi = np.arange(n) * (2.0 * math.pi / k) / n
    return theta, psi


@dataclass
class Table:
    """A baked BCSDF: ``values`` (n_theta_i, n_psi, n_theta_o, n_phi_o, 3) in 1/sr,
    ``orders`` (4, ...) the same split by scattering order, ``stderr`` the Monte-Carlo
    standard error of ``values``, ``albedo`` (n_theta_i, n_psi, 3) and its split
    ``albedo_orders`` (4, n_theta_i, n_psi, 3), ``width`` (n_theta_i, n_psi) the
    projected width W / D; ``meta`` records every input. ``guided`` (n_theta_i, n_psi)
    is the energy per hit that leaves the far field guided along the fiber (wool's
    cuticle ratchet, ``tracer.GUIDED_SIGMAS``; mean of RGB): not absorbed, but carried
    down the fiber - what a volume of such fibers still scatters (zeros if none)."""

    theta_i: np.ndarray
    psi: np.ndarray
    values: np.ndarray
    orders: np.ndarray
    stderr: np.ndarray
    albedo: np.ndarray
    albedo_orders: np.ndarray
    width: np.ndarray
    meta: dict
    guided: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        if self.guided is None:
            self.guided = np.zeros(np.shape(self.width), dtype=np.float32)

    @property
    def n_theta_o(self) -> int:
        return self.values.shape[2]

    @property
    def n_phi_o(self) -> int:
        return self.values.shape[3]

    def exit_bin_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """theta_o and phi_o at the exit bin centres (rad)."""
        return np.arcsin(sin_theta_centres(self.n_theta_o)), phi_centres(self.n_phi_o)

    def bin_solid_angle(self) -> float:
        """Solid angle of one exit bin (sr); bins are equal-area."""
        return exit_bin_solid_angle(self.n_theta_o, self.n_phi_o)

    def eval(self, theta_i, psi, theta_o, phi_o) -> np.ndarray:
        """S(w_i, w_o) in 1/sr (RGB, shape (..., 3)) for broadcastable angle arrays (rad).

        Symmetry folds any psi and negative theta_i onto the stored nodes; incidence is
        interpolated linearly (in sin theta_i and psi), exit directions are binned.
        NaN or infinite angles are refused (``InputError`` naming the argument).
        """
        named = {"theta_i": theta_i, "psi": psi, "theta_o": theta_o, "phi_o": phi_o}
        arrays = {k: np.asarray(v, dtype=np.float64) for k, v in named.items()}
        for name, array in arrays.items():
            if not np.all(np.isfinite(array)):
                raise InputError(f"Table.eval: {name} has NaN or infinite angles")
        theta_i, psi, theta_o, phi_o = np.broadcast_arrays(*arrays.values())
        if self.meta["z_symmetric"]:
            flip = theta_i < 0.0
            theta_i, theta_o = np.abs(theta_i), np.where(flip, -theta_o, theta_o)
        psi, mirrored = fold_psi(psi, self.meta["rotation_order"], self.meta["mirror"])
        phi_o = np.where(mirrored, -phi_o, phi_o)
        to, po = exit_bins(np.sin(theta_o), phi_o, self.n_theta_o, self.n_phi_o)
        ti0, ti1, fti = bracket(np.sin(self.theta_i), np.sin(theta_i))
        if len(self.psi) == 1:
            pj0 = pj1 = np.zeros_like(ti0)
            fpj = np.zeros(theta_i.shape)
        else:
            pj0, pj1, fpj = bracket(self.psi, psi)
        v = self.values
        out = (
            ((1 - fti) * (1 - fpj))[..., None] * v[ti0, pj0, to, po]
            + ((1 - fti) * fpj)[..., None] * v[ti0, pj1, to, po]
            + (fti * (1 - fpj))[..., None] * v[ti1, pj0, to, po]
            + (fti * fpj)[..., None] * v[ti1, pj1, to, po]
        )
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        """The table's arrays by name (what ``save`` stores and the checksum covers)."""
        return {k: getattr(self, k) for k in TABLE_ARRAYS}

    def checksum(self) -> str:
        """SHA-256 of the arrays' shapes, dtypes and bytes, and of the metadata."""
        digest = hashlib.sha256()
        for name, array in self.arrays().items():
            digest.update(f"{name}{array.shape}{array.dtype}".encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(
            json.dumps(
                {k: v for k, v in self.meta.items() if k != "cache"}, sort_keys=True
            ).encode()
        )
        return digest.hexdigest()

    def save(self, path: "str | Path") -> Path:
        """Write the table as .npz atomically (a crash never leaves a partial file),
        with its checksum; only finite tables are written."""
        self.check_finite()
        meta = {k: v for k, v in self.meta.items() if k != "cache"}
        table = Table(meta=meta, **self.arrays())
        return atomic_write(
            path,
            lambda handle: np.savez_compressed(
                handle,
                **table.arrays(),
                meta=np.array(json.dumps(meta)),
                checksum=np.array(table.checksum()),
            ),
        )

    def check_finite(self) -> None:
        """Raise ``WorkError`` if any array holds NaN or inf (nothing non-finite is cached)."""
        for name, array in self.arrays().items():
            if not np.all(np.isfinite(array)):
                raise WorkError(f"non-finite value in the table's {name}")

    @staticmethod
    def load(path: "str | Path", key: Optional[str] = None) -> "Table":
        """Read a table written by ``save`` and verify it: its checksum, that its
        arrays are finite and consistently shaped, and (``key``) that it is the entry
        asked for. Raises ``CorruptEntry`` naming what is wrong."""
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in TABLE_ARRAYS}
                meta = json.loads(str(data["meta"]))
                stored = str(data["checksum"])
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            raise CorruptEntry(
                f"{Path(path).name}: unreadable ({type(error).__name__}: {error})"
            ) from None
        table = Table(meta=meta, **arrays)
        if table.checksum() != stored:
            raise CorruptEntry(f"{Path(path).name}: checksum mismatch")
        if key is not None and meta.get("key") != key:
            raise CorruptEntry(
                f"{Path(path).name}: holds the entry {meta.get('key')!r}, not {key!r}"
            )
        n_ti, n_psi = len(table.theta_i), len(table.psi)
        if (
            table.values.ndim != 5
            or table.values.shape[:2] != (n_ti, n_psi)
            or table.orders.shape[1:] != table.values.shape
            or table.width.shape != (n_ti, n_psi)
            or table.guided.shape != (n_ti, n_psi)
        ):
            raise CorruptEntry(f"{Path(path).name}: inconsistent array shapes")
        try:
            table.check_finite()
        except WorkError as error:
            raise CorruptEntry(f"{Path(path).name}: {error}") from None
        return table


TABLE_ARRAYS = (
    "theta_i",
    "psi",
    "values",
    "orders",
    "stderr",
    "albedo",
    "albedo_orders",
    "width",
    "guided",
)
TABLE_FORMAT = 2  # part of bake keys (not of trace seeds): 2 added ``guided``


class CorruptEntry(Exception):
    """A cache entry that exists but must not be used (unreadable, altered, foreign)."""


def fold_psi(psi: np.ndarray, rotation_order: int, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """Map psi onto the stored range by the profile's symmetry; returns (psi, mirrored)
    where ``mirrored`` means phi_o must be negated (mirror image y -> -y)."""
    if rotation_order == 0:
        return np.zeros_like(psi), np.zeros(psi.shape, dtype=bool)
    period = 2.0 * math.pi / rotation_order
    folded = np.mod(psi, period)
    if not mirror:
        return folded, np.zeros(psi.shape, dtype=bool)
    mirrored = folded > period / 2.0
    return np.where(mirrored, period - folded, folded), mirrored


def bracket(nodes: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices i0, i1 and weight f for linear interpolation on sorted ``nodes`` (clamped)."""
    x = np.clip(x, nodes[0], nodes[-1])
    i1 = (
        np.clip(np.searchsorted(nodes, x), 1, len(nodes) - 1)
        if len(nodes) > 1
        else np.zeros(x.shape, int)
    )
    i0 = np.maximum(i1 - 1, 0)
    span = np.where(nodes[i1] > nodes[i0], nodes[i1] - nodes[i0], 1.0)
    return i0, i1, np.clip((x - nodes[i0]) / span, 0.0, 1.0)


# -------------------------------------------------------------------------- baking


@dataclass(frozen=True)
class _Job:
    section: CrossSection
    optics: Optics
    quality: Quality
    theta_i: float
    psi: float
    seed: tuple[int, ...]


def _run_job(job: _Job) -> tuple[np.ndarray, np.ndarray, TraceStats]:
    """Trace one incidence and bin it: (orders histogram (4, nt, np, 3), sum of squared
    total weights per bin (nt, np, 3), stats)."""
    rng = np.random.default_rng(np.random.SeedSequence(job.seed))
    records, stats = trace_incidence(
        job.section, job.optics, job.theta_i, job.psi, job.quality.rays_per_incidence, rng
    )
    direction, weight, order = records.arrays()
    nt, npo = job.quality.n_theta_o, job.quality.n_phi_o
    bt, bp = exit_bins(
        np.clip(direction[:, 2], -1.0, 1.0), np.arctan2(direction[:, 1], direction[:, 0]), nt, npo
    )
    cell = bt * npo + bp
    hist = np.zeros((ORDERS, nt * npo, 3))
    squares = np.zeros((nt * npo, 3))
    w64 = weight.astype(np.float64)
    for ch in range(3):
        flat = order * (nt * npo) + cell
        hist[:, :, ch] = np.bincount(flat, weights=w64[:, ch], minlength=ORDERS * nt * npo).reshape(
            ORDERS, -1
        )
        squares[:, ch] = np.bincount(cell, weights=w64[:, ch] ** 2, minlength=nt * npo)
    return hist.reshape(ORDERS, nt, npo, 3), squares.reshape(nt, npo, 3), stats


def default_workers() -> int:
    """Processes for a bake: both cores where fork is available (Linux), else one."""
    if sys.platform.startswith("linux"):
        return max(1, min(os.cpu_count() or 1, 2))
    return 1


def _map_jobs(jobs: list[_Job], workers: int, progress) -> list:
    if workers <= 1 or len(jobs) == 1:
        results = []
        for k, job in enumerate(jobs):
            results.append(_run_job(job))
            if progress:
                progress((k + 1) / len(jobs))
        return results
    with multiprocessing.get_context("fork").Pool(workers) as pool:
        results = []
        for k, result in enumerate(pool.imap(_run_job, jobs)):
            results.append(result)
            if progress:
                progress((k + 1) / len(jobs))
        return results


def trace_table(
    section: CrossSection,
    optics: Optics,
    quality: Quality,
    seed: int = 0,
    workers: Optional[int] = None,
    progress=None,
    meta: Optional[dict] = None,
) -> Table:
    """Trace every incidence node of ``section`` and assemble the table (no caching)."""
    theta, psi = incidence_nodes(section, quality)
    return trace_incidences(section, optics, quality, theta, psi, seed, workers, progress, meta)


def trace_incidences(
    section: CrossSection,
    optics: Optics,
    quality: Quality,
    theta: np.ndarray,
    psi: np.ndarray,
    seed: int = 0,
    workers: Optional[int] = None,
    progress=None,
    meta: Optional[dict] = None,
) -> Table:
    """A table over chosen incidence nodes (theta x psi, rad), e.g. for figures."""
    theta, psi = np.asarray(theta, dtype=np.float64), np.asarray(psi, dtype=np.float64)
    jobs = _incidence_jobs(section, optics, quality, theta, psi, seed)
    start = time.perf_counter()
    results = _map_jobs(jobs, workers or default_workers(), progress)
    return assemble_table(
        section, optics, quality, theta, psi, results, time.perf_counter() - start, seed, meta
    )


def _incidence_jobs(
    section: CrossSection,
    optics: Optics,
    quality: Quality,
    theta: np.ndarray,
    psi: np.ndarray,
    seed: int,
) -> list[_Job]:
    """One job per incidence node, row-major over theta x psi, each with its own seed."""
    return [
        _Job(section, optics, quality, float(t), float(p), (seed, TRACER_VERSION, i, j))
        for i, t in enumerate(theta)
        for j, p in enumerate(psi)
    ]


def assemble_table(
    section: CrossSection,
    optics: Optics,
    quality: Quality,
    theta: np.ndarray,
    psi: np.ndarray,
    results: list,
    elapsed: float,
    seed: int,
    meta: Optional[dict] = None,
) -> Table:
    """Normalize binned results (row-major over theta x psi) into a ``Table``."""
    nt, npo = quality.n_theta_o, quality.n_phi_o
    cos_o = np.sqrt(1.0 - sin_theta_centres(nt) ** 2)[:, None, None]
    omega = (2.0 / nt) * (2.0 * math.pi / npo)
    orders = np.zeros((ORDERS, len(theta), len(psi), nt, npo, 3))
    stderr = np.zeros((len(theta), len(psi), nt, npo, 3))
    albedo_orders = np.zeros((ORDERS, len(theta), len(psi), 3))
    width = np.zeros((len(theta), len(psi)))
    guided = np.zeros((len(theta), len(psi)))
    total = TraceStats()
    for job_index, (hist, squares, stats) in enumerate(results):
        i, j = divmod(job_index, len(psi))
        n = stats.rays
        scale = stats.extent / (n * omega * cos_o)  # W p / (D cos theta_o), D = 1
        orders[:, i, j] = hist * scale
        # Per-bin variance of the mean of n i.i.d. path contributions.
        mean = hist.sum(axis=0) / n
        var = np.maximum(squares / n - mean**2, 0.0) / n
        stderr[i, j] = np.sqrt(var) * n * scale
        albedo_orders[:, i, j] = hist.sum(axis=(1, 2)) / max(stats.hits, 1)
        width[i, j] = stats.extent * stats.hits / n
        guided[i, j] = stats.guided_energy / max(stats.hits, 1)
        total.add(stats)
    meta = dict(meta or {})
    meta.update(
        {
            "tracer_version": TRACER_VERSION,
            "section": section.name,
            "rotation_order": section.rotation_order,
            "mirror": section.mirror,
            "z_symmetric": section.cuticle_tilt_deg == 0.0,
            "quality": asdict(quality),
            "optics": asdict(optics),
            "seed": seed,
            "bake_seconds": elapsed,
            "stats": asdict(total),
        }
    )
    values = orders.sum(axis=0)
    table = Table(
        theta,
        psi,
        values.astype(np.float32),
        orders.astype(np.float32),
        stderr.astype(np.float32),
        albedo_orders.sum(axis=0).astype(np.float32),
        albedo_orders.astype(np.float32),
        width,
        meta,
        guided.astype(np.float32),
    )
    table.check_finite()
    return table


def optics_for(
    fiber: FiberSpec, dye: "str | Dye | None", depth_of_shade: float, section: CrossSection
) -> Optics:
    """Tracer inputs for a dyed fiber: IORs, Beckmann slope tan(beta), and RGB mu_a per
    unit equivalent diameter (mu_a [1/m] * diameter [m])."""
    if dye is None:
        mu = (0.0, 0.0, 0.0)
    else:
        rgb = absorption_coefficient(dye, depth_of_shade, fiber).rgb * fiber.diameter_um * 1e-6
        mu = tuple(float(x) for x in rgb)
    return Optics(fiber.ior_parallel, fiber.ior_perpendicular, fiber.beckmann_roughness, mu)


def bake_key(section: CrossSection, optics: Optics, quality: Quality, seed: int) -> str:
    """Content hash of everything that changes a bake's result."""
    return content_key(
        {
            "v": TRACER_VERSION,
            "format": TABLE_FORMAT,
            "section": section.digest(),
            "optics": asdict(optics),
            "quality": asdict(quality),
            "seed": seed,
        }
    )


@dataclass(frozen=True)
class TableLocation:
    """A bake's validated inputs, its content key and its cache file."""

    spec: FiberSpec
    dye: Optional[str]
    depth_of_shade: float
    section: CrossSection
    optics: Optics
    quality: Quality
    seed: int
    key: str
    path: Path


def table_location(
    fiber: "str | FiberSpec",
    dye: "str | Dye | None" = None,
    depth_of_shade: float = 0.0,
    cross_section: "str | CrossSection | None" = None,
    quality: "str | Quality" = "default",
    seed: int = 0,
    cache_dir: "str | Path | None" = None,
) -> TableLocation:
    """Validate a bake's inputs (the arguments of ``bake``) and say where its table is
    cached; the file may not exist yet (a cheap check for UIs)."""
    spec = get_fiber(fiber)
    section = get_cross_section(cross_section or own_cross_section(spec))
    q = quality if isinstance(quality, Quality) else quality_for(quality, spec)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    optics = optics_for(spec, dye, depth_of_shade, section)
    key = bake_key(section, optics, q, seed)
    path = storage.cache_dir(cache_dir) / f"bcsdf-{key}.npz"
    return TableLocation(spec, dye_name(dye), depth_of_shade, section, optics, q, seed, key, path)


def bake(*inputs, workers: Optional[int] = None, progress=None, **named) -> Table:
    """Bake (or load from the content-hash cache) the BCSDF table of a dyed fiber;
    ``inputs``/``named`` are those of ``table_location`` (fiber, dye, depth_of_shade,
    cross_section, quality, seed, cache_dir).

    ``quality``: "draft" (seconds), "default", "high", or a ``Quality``. The default
    cross-section is the fiber's own (``fibers.own_cross_section``). A second call
    with the same inputs reads the cached file; ``table.meta["cache"]`` says which.
    """
    where = table_location(*inputs, **named)
    cached = _load_cached(where.path, where.key)
    if cached is not None:
        return cached
    table = trace_table(
        where.section,
        where.optics,
        where.quality,
        where.seed,
        workers,
        progress,
        meta=_bake_meta(where),
    )
    table.save(where.path)  # atomic, and only once the whole table exists
    table.meta["cache"] = "miss"
    return table


def bake_steps(*inputs, **named):
    """``bake`` one incidence at a time, for a cancellable UI: a generator yielding the
    fraction done; its return value (``StopIteration.value``) is the cached Table.
    Closing it early leaves no cache entry. Same inputs (those of ``table_location``),
    same table as ``bake`` with any number of workers."""
    where = table_location(*inputs, **named)
    cached = _load_cached(where.path, where.key)
    if cached is not None:
        return cached
    theta, psi = incidence_nodes(where.section, where.quality)
    jobs = _incidence_jobs(where.section, where.optics, where.quality, theta, psi, where.seed)
    start = time.perf_counter()
    results = []
    for k, job in enumerate(jobs):
        results.append(_run_job(job))
        yield (k + 1) / len(jobs)
    table = assemble_table(
        where.section,
        where.optics,
        where.quality,
        theta,
        psi,
        results,
        time.perf_counter() - start,
        where.seed,
        _bake_meta(where),
    )
    table.save(where.path)
    table.meta["cache"] = "miss"
    return table


def _bake_meta(where: TableLocation) -> dict:
    return {
        "fiber": where.spec.name,
        "dye": where.dye,
        "depth_of_shade": where.depth_of_shade,
        "key": where.key,
        "diameter_um": where.spec.diameter_um,
    }


def cached_table(*inputs, **named) -> Optional[Table]:
    """The table ``bake`` would return for the same inputs if it is already in the
    cache, else None (never traces)."""
    where = table_location(*inputs, **named)
    return _load_cached(where.path, where.key)


def _load_cached(path: Path, key: str) -> Optional[Table]:
    """The verified table cached at ``path`` marked as a hit, or None. A corrupt or
    foreign entry is reported (a warning naming the file and the reason), removed so
    the caller rebuilds it, and never used."""
    if not path.exists():
        return None
    try:
        table = Table.load(path, key)
    except CorruptEntry as error:
        discard_entry(path, str(error))
        return None
    table.meta["cache"] = "hit"
    return table


def discard_entry(path: Path, reason: str) -> None:
    """Report a cache entry that cannot be used and remove it (it will be rebuilt)."""
    warnings.warn(f"FiberCloth cache: {reason}; rebuilding it", CacheWarning, stacklevel=3)
    try:
        path.unlink()
    except OSError:
        pass


class CacheWarning(UserWarning):
    """A cache entry was corrupt or foreign and is being rebuilt."""


def volume_scattering(table: Table) -> tuple[tuple[float, float, float], float]:
    """Single-scattering albedo (RGB) and Henyey-Greenstein mean cosine g of a fiber
    volume from a baked table.

    Each incidence node is weighted by how often light meets a fiber from it: the
    projected width (``table.width``) times cos(theta_i) (the |w x t| of the fiber's
    extinction); nodes are uniform in sin(theta_i), i.e. uniform over the sphere. The
    energy leaving through an exit bin is S cos(theta_o) dw; g is its mean of
    cos(scattering angle) = -w_i . w_o (w_i points to the light, at phi_i = 0). The
    albedo counts the light guided along the fiber (``Table.guided``) as scattered: in
    a cloth it leaves the fiber further along, it is not absorbed (undyed wool's table
    keeps 0.90 of the light in its far field, all of it with what it guides; as absorption,
    the lost tenth made a wool volume in a white furnace return 0.73 of the light
    against its fibers' 0.99); its direction is taken as the far field's (g).
    """
    cos_scatter, energy, weight = scattering_geometry(table)
    total = energy.sum(axis=(2, 3))
    forward = (energy * cos_scatter[:, None]).sum(axis=(2, 3))
    g = float(np.sum(weight * forward) / max(np.sum(weight * total), 1e-300))
    kept = table.albedo + table.guided[..., None]  # guided light is carried, not absorbed
    albedo = np.sum(weight[..., None] * kept, axis=(0, 1)) / np.sum(weight)
    albedo = np.clip(albedo, 0.0, 1.0)
    return (float(albedo[0]), float(albedo[1]), float(albedo[2])), float(np.clip(g, -0.999, 0.999))


def scattering_geometry(table: Table) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What a volume of the table's fibers sees: cos(scattering angle) -w_i . w_o for
    every (theta_i, theta_o, phi_o) (w_i points to the light, at phi_i = 0), the energy
    S cos(theta_o) leaving each exit bin (n_theta_i, n_psi, n_theta_o, n_phi_o; mean of
    RGB), and each incidence node's weight, how often light meets a fiber from there:
    the projected width times cos(theta_i) (n_theta_i, n_psi)."""
    theta_o, phi_o = table.exit_bin_centres()
    ct_i, st_i = np.cos(table.theta_i), np.sin(table.theta_i)
    cos_scatter = -(
        ct_i[:, None, None] * np.cos(theta_o)[None, :, None] * np.cos(phi_o)[None, None, :]
        + st_i[:, None, None] * np.sin(theta_o)[None, :, None]
    )
    energy = table.values.astype(np.float64).mean(axis=-1) * np.cos(theta_o)[None, None, :, None]
    return cos_scatter, energy, table.width * ct_i[:, None]
