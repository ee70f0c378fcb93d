"""fork_map (core.base.processes): every item's result in the items' order from forked
workers that inherit an unpicklable function, progress in order, errors raised."""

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
