"""thread_map (core.base.threads): the items' results in their order, errors raised."""

import numpy as np
import pytest

from fibercloth_addon.core.base.threads import thread_map


def test_results_come_back_in_the_items_order():
    sizes = [300_000, 10, 200_000, 1, 50_000]  # unequal work: threads finish out of order
    sums = thread_map(lambda n: float(np.arange(n, dtype=np.float64).sum()), sizes)
    assert sums == [n * (n - 1) / 2 for n in sizes]


def test_an_exception_in_a_thread_is_raised():
    def fail_on_three(k: int) -> int:
        if k == 3:
            raise ValueError("three")
        return k

    with pytest.raises(ValueError, match="three"):
        thread_map(fail_on_three, range(6))
    assert thread_map(fail_on_three, []) == []
