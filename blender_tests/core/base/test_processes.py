"""fork_map (core.base.processes): every item's result in the items' order from forked
workers that inherit an unpicklable function, progress in order, errors raised; a yarn
set made on them equal to the set made in one process."""

import os
import sys

import numpy as np
import pytest

from fibercloth_addon.core.base.processes import fork_map

FORKS = sys.platform.startswith("linux")


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_back_in_the_items_order_from_a_closure(workers):
    offset = np.arange(3.0)  # captured by the closure: the workers inherit it

    def work(n: int) -> tuple[int, np.ndarray]:
        return os.getpid(), np.full(n, float(n)) + offset[n % 3]

    done = []
    results = fork_map(work, range(40), done.append, workers)
    assert [r[1].tolist() for r in results] == [[n + offset[n % 3]] * n for n in range(40)]
    assert done == pytest.approx([(k + 1) / 40 for k in range(40)])
    pids = {pid for pid, _ in results}
    assert (os.getpid() not in pids) == (workers == 2 and FORKS)


def test_an_exception_in_a_worker_is_raised():
    def fail_on_three(k: int) -> int:
        if k == 3:
            raise ValueError("three")
        return k

    with pytest.raises(ValueError, match="three"):
        fork_map(fail_on_three, range(6), workers=2)
    assert fork_map(fail_on_three, [], workers=2) == []


def test_a_yarn_set_made_on_forked_workers_is_the_set_made_here(monkeypatch):
    """``yarn_set_bundles`` of FORK_YARNS short yarns (forked where fork is available)
    against the same call with the threshold out of reach (made in this process):
    every bundle equal, bit for bit, in the same order."""
    from fibercloth_addon.core.fiber.fibers import get_fiber
    from fibercloth_addon.core.textile import yarn_sets
    from fibercloth_addon.core.textile.yarn import default_yarn

    yarn = default_yarn("cotton", plies=2, fibers_per_ply=6)
    paths = [
        np.stack([np.linspace(0.0, 1e-3, 8), np.full(8, 3e-4 * i), np.zeros(8)], 1)
        for i in range(yarn_sets.FORK_YARNS)
    ]
    forked = yarn_sets.yarn_set_bundles(paths, get_fiber("cotton"), yarn, 5)
    monkeypatch.setattr(yarn_sets, "FORK_YARNS", 10**9)
    here = yarn_sets.yarn_set_bundles(paths, get_fiber("cotton"), yarn, 5)
    assert len(forked) == len(here) >= len(paths)
    for a, b in zip(forked, here, strict=True):
        for field in ("points", "radius_m", "ply", "random", "flyaway", "look"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
