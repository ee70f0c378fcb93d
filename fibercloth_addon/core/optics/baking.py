"""Baking a dyed fiber's BCSDF table through the content-hash cache (no bpy): the
tracer's inputs from fiber, dye and depth of shade, the bake key, the cache file, and
the bake itself (all at once, or one incidence at a time for a cancellable UI)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional

from ..base import storage
from ..base.cache_entries import CorruptEntry, discard_entry
from ..base.errors import InputError
from ..base.storage import content_key
from ..fiber.crosssection import CrossSection, get_cross_section
from ..fiber.dyes import Dye, absorption_coefficient, dye_name
from ..fiber.fibers import FiberSpec, get_fiber, own_cross_section
from .quality import Quality, incidence_nodes, quality_for
from .table_trace import TRACER_VERSION, _incidence_jobs, _run_job, assemble_table, trace_table
from .tables import TABLE_FORMAT, Table
from .tracer import Optics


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
class BakeInputs:
    """What a bake depends on, by name: the fiber (a registry name or a ``FiberSpec``),
    its dye (None: undyed) and depth of shade (a fraction, 0.01 = 1 %), the
    cross-section (None: the fiber's own, ``fibers.own_cross_section``), the quality
    ("draft" (seconds), "default", "high", or a ``Quality``), the trace's seed, and the
    cache folder (None: ``$FIBERCLOTH_CACHE`` or the user cache)."""

    fiber: "str | FiberSpec"
    dye: "str | Dye | None" = None
    depth_of_shade: float = 0.0
    cross_section: "str | CrossSection | None" = None
    quality: "str | Quality" = "default"
    seed: int = 0
    cache_dir: "str | Path | None" = None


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


def table_location(inputs: BakeInputs) -> TableLocation:
    """Validate a bake's inputs and say where its table is cached; the file may not
    exist yet (a cheap check for UIs)."""
    spec = get_fiber(inputs.fiber)
    section = get_cross_section(inputs.cross_section or own_cross_section(spec))
    quality = inputs.quality
    q = quality if isinstance(quality, Quality) else quality_for(quality, spec)
    seed = inputs.seed
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    dye, depth_of_shade = inputs.dye, inputs.depth_of_shade
    optics = optics_for(spec, dye, depth_of_shade, section)
    key = bake_key(section, optics, q, seed)
    path = storage.cache_dir(inputs.cache_dir) / f"bcsdf-{key}.npz"
    return TableLocation(spec, dye_name(dye), depth_of_shade, section, optics, q, seed, key, path)


def bake(inputs: BakeInputs, workers: Optional[int] = None, progress=None) -> Table:
    """Bake (or load from the content-hash cache) the BCSDF table of a dyed fiber on
    ``workers`` processes (``base.processes.default_workers``), calling ``progress`` with the
    fraction done. A second call with the same inputs reads the cached file;
    ``table.meta["cache"]`` says which."""
    where = table_location(inputs)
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


def bake_steps(inputs: BakeInputs):
    """``bake`` one incidence at a time, for a cancellable UI: a generator yielding the
    fraction done; its return value (``StopIteration.value``) is the cached Table.
    Closing it early leaves no cache entry. Same inputs, same table as ``bake`` with
    any number of workers."""
    where = table_location(inputs)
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


def cached_table(inputs: BakeInputs) -> Optional[Table]:
    """The table ``bake`` would return for the same inputs if it is already in the
    cache, else None (never traces)."""
    where = table_location(inputs)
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
