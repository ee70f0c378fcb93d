"""Tracing a table (no bpy): one job per incidence node, run on worker processes, binned
and normalized into a ``tables.Table``."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Optional

import numpy as np

from ..base.processes import fork_map
from ..fiber.crosssection import CrossSection
from .quality import Quality, exit_bins, incidence_nodes, sin_theta_centres
from .tables import Table
from .tracer import ORDERS, Optics, TraceStats, trace_incidence

TRACER_VERSION = 1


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
    results = fork_map(_run_job, jobs, progress, workers)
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
