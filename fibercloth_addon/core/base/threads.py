"""numpy work spread over threads (no bpy): numpy's array loops, its sorts and zlib
release the GIL, so independent pieces of such work run on several cores at once."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")

# Threads at most: each holds its piece's working arrays (a fiber reference direction's
# ray-capsule pairs are a few hundred MB), so more cores do not mean more threads.
MAX_THREADS = 4


def thread_count(items: int) -> int:
    """Threads ``thread_map`` runs ``items`` pieces of work on: one per core, at most
    ``MAX_THREADS`` and the pieces (a caller sizes each piece's arrays by it)."""
    return max(1, min(items, os.cpu_count() or 1, MAX_THREADS))


def thread_map(function: Callable[[T], R], items: Iterable[T]) -> list[R]:
    """``[function(item) for item in items]`` on ``thread_count`` threads, in the
    items' order; the first exception raised is re-raised."""
    items = list(items)
    workers = thread_count(len(items))
    if workers == 1:
        return [function(item) for item in items]
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(function, items))
