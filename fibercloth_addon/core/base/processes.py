"""Work spread over forked processes (no bpy): pure-Python-bound numpy work (many small
arrays, e.g. one yarn's fibers at a time) holds the GIL, so threads do not share it out
(``threads``); forked workers do where fork is available (Linux), each reading the work
from the memory it inherits (nothing but indices is sent to it) and returning its
results pickled."""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Sequence
from typing import Optional, TypeVar

from .progress import Progress

T = TypeVar("T")
R = TypeVar("R")

# The work the forked workers of the running ``fork_map`` read: (function, items).
_WORK: Optional[tuple[Callable, Sequence]] = None


def default_workers() -> int:
    """Processes for forked work: both cores where fork is available (Linux), else one
    (each worker holds its pieces' working arrays, so more cores do not mean more)."""
    if sys.platform.startswith("linux"):
        return max(1, min(os.cpu_count() or 1, 2))
    return 1


def _run(index: int):
    function, items = _WORK
    return function(items[index])


def fork_map(
    function: Callable[[T], R],
    items: Sequence[T],
    progress: Progress = None,
    workers: Optional[int] = None,
) -> list[R]:
    """``[function(item) for item in items]``, in the items' order, on ``workers``
    forked processes (``default_workers`` when None; one, a single item, or a system
    without fork runs here),
    calling ``progress`` with the fraction done; ``function`` and ``items`` need not be
    picklable (the workers inherit them), the results must be. Inside a worker it runs
    here. The first exception raised is re-raised."""
    global _WORK
    items = list(items)
    workers = max(1, min(workers or default_workers(), len(items)))
    if multiprocessing.current_process().daemon or not sys.platform.startswith("linux"):
        workers = 1  # a worker's own work (a pool's may not start processes), or no fork
    results = []
    if workers == 1:
        for k, item in enumerate(items):
            results.append(function(item))
            if progress:
                progress((k + 1) / len(items))
        return results
    _WORK = (function, items)
    try:
        chunk = max(1, len(items) // (32 * workers))  # few long items go one by one
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            for k, result in enumerate(pool.imap(_run, range(len(items)), chunk)):
                results.append(result)
                if progress:
                    progress((k + 1) / len(items))
    finally:
        _WORK = None
    return results
