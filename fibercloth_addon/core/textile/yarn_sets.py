"""Fiber bundles for a set of yarn paths (no bpy), bounded by the points one build may
create."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Optional

import numpy as np

from ..base.errors import InputError
from ..base.processes import fork_map
from ..base.progress import Progress
from ..base.spread import log_uniform_factor
from ..fiber.fibers import FiberSpec
from .design.sets import BlendFibers
from .paths import as_polyline
from .yarn import FiberBundle, YarnSpec, estimated_points, yarn_bundles

# Points one build may create: 5e7 is ~0.8 GB in Blender (position and radius).
MAX_BUILD_POINTS = 50_000_000
# A set of at least this many yarns or points is made on forked workers
# (``base.processes``; a yarn is ~3 ms whatever its points): below both, starting them
# costs more than it saves.
FORK_YARNS, FORK_POINTS = 200, 2_000_000


def yarn_set_bundles(
    paths: Sequence[object],
    fiber: FiberSpec,
    yarn: YarnSpec,
    seed: int,
    progress: Progress = None,
    names: Optional[Sequence[str]] = None,
    section: Optional[tuple] = None,
    every: int = 1,
    looks: "Optional[Sequence[tuple[FiberSpec, YarnSpec, int | BlendFibers]]]" = None,
    uniforms: Optional[Sequence[float]] = None,
) -> list[FiberBundle]:
    """Fiber bundles of a yarn along each polyline (seed + i for the i-th), flattened to
    ``section`` (width, height in m; in place of the width a function of the axis
    points giving their reaches, ``yarn.yarn_fibers``) when given, every ``every``-th fiber only
    (``yarn.yarn_bundles``); ``looks`` gives each path its own fiber, yarn and look
    slot (``FiberBundle.look``; a blend's ``BlendFibers`` draws each fiber's) in place
    of ``fiber`` and ``yarn``. A yarn with a ``diameter_spread`` is made g times as
    thick - g^2 times its fibers per ply, its section g times as wide and high - with
    g = ``diameter_factor`` of the path's ``uniforms`` entry (each yarn's own, fixed
    draw). Validates every
    path first, naming the bad one (by ``names`` when given, e.g. the Blender objects
    they came from)."""
    labels = list(names) if names is not None else [f"paths[{i}]" for i in range(len(paths))]
    polylines = [as_polyline(p, label) for p, label in zip(paths, labels, strict=True)]
    if not polylines:
        raise InputError("paths is empty: give at least one polyline")
    looks = looks if looks is not None else [(fiber, yarn, 0)] * len(polylines)
    pairs = zip(polylines, looks, strict=True)
    total = sum(estimated_points(p, own) for p, (_, own, _) in pairs) // every
    if total > MAX_BUILD_POINTS:
        raise InputError(
            f"{len(polylines)} yarn(s) of {yarn.plies} x {yarn.fibers_per_ply} fibers need "
            f"{total:.3g} points, over the limit of {MAX_BUILD_POINTS:.3g} "
            f"(yarn_sets.MAX_BUILD_POINTS, ~16 bytes each in Blender); use fewer yarns or fibers"
        )

    def made(i: int) -> list[FiberBundle]:
        polyline, (spec, own, slot) = polylines[i], looks[i]
        own_section = section
        if own.diameter_spread and uniforms is not None:
            g = float(diameter_factor(uniforms[i], own.diameter_spread))
            own = replace(own, fibers_per_ply=max(1, round(own.fibers_per_ply * g * g)))
            own_section = None if section is None else scaled_section(section, g)
        yarn_made = yarn_bundles(polyline, own, spec.radius_m, seed + i, own_section, every)
        if isinstance(slot, BlendFibers):
            return [slot.apply(b, seed + i) for b in yarn_made]
        return [b.with_look(slot) for b in yarn_made] if slot else yarn_made

    # Each yarn is a few ms of small-array work: many of them go to forked workers.
    workers = None if len(polylines) >= FORK_YARNS or total >= FORK_POINTS else 1
    per_yarn = fork_map(made, range(len(polylines)), progress, workers)
    return [bundle for bundles in per_yarn for bundle in bundles]


def scaled_section(section: tuple, factor: float) -> tuple:
    """A yarn section (width, height) ``factor`` times as wide and high (reaches given
    as a function of the axis points scaled with it)."""
    width, height = section
    if callable(width):
        return (lambda points: factor * width(points)), factor * height
    return width * factor, height * factor


def diameter_factor(u: object, spread: float) -> np.ndarray:
    """A yarn's diameter factor for its uniform ``u`` and the yarn's ``diameter_spread``:
    log-uniform of that standard deviation, its square (the tex) of mean 1
    (``base.spread.log_uniform_factor``, moment 2)."""
    return log_uniform_factor(u, spread, moment=2)


def split_by_look(bundles: Sequence[FiberBundle]) -> dict[int, list[FiberBundle]]:
    """The bundles' fibers by look slot (``FiberBundle.look``), slots in order; each
    bundle's fibers of a slot stay one bundle."""
    slots: dict[int, list[FiberBundle]] = {}
    for bundle in bundles:
        for slot in np.unique(bundle.look).tolist():
            mask = bundle.look == slot
            slots.setdefault(slot, []).append(bundle if mask.all() else bundle.select(mask))
    return dict(sorted(slots.items()))
