"""Seeded spreads of mean one (no bpy): a factor per fiber or per yarn, log-uniform
with a given standard deviation of its logarithm, and the fixed hash that gives each
yarn its uniform."""

from __future__ import annotations

import math

import numpy as np


def log_uniform_factor(v: object, spread: float, moment: int = 1) -> np.ndarray:
    """exp(a (2 v - 1)) c, a = sqrt(3) ``spread``, for uniforms ``v`` in [0, 1): a factor
    whose logarithm is uniform with standard deviation ``spread``, scaled by c so that
    its ``moment``-th power has mean exactly 1 (c^m = m a / sinh(m a)): moment 1 keeps
    a mean (a dye's absorption), 2 keeps a mean square (a yarn's tex, as diameter^2)."""
    v = np.asarray(v, dtype=np.float64)
    a = math.sqrt(3.0) * float(spread)
    if a == 0.0:
        return np.ones_like(v)
    return np.exp(a * (2.0 * v - 1.0)) * (moment * a / math.sinh(moment * a)) ** (1.0 / moment)


def yarn_hash(indices: "np.ndarray | list[int]", stream: int, salt: int = 0) -> np.ndarray:
    """A fixed 64-bit hash (splitmix64) of each yarn index and its set's ``stream``, a
    different ``salt`` per use: what a yarn draws keeps wherever it is built."""
    x = np.asarray(indices, np.uint64) * np.uint64(2) + np.uint64(stream)
    x = x + np.uint64((0x9E3779B97F4A7C15 * (salt + 1)) % (1 << 64))  # wraps as uint64
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def yarn_uniform(indices: "np.ndarray | list[int]", stream: int, salt: int) -> np.ndarray:
    """Each yarn's uniform in [0, 1) from ``yarn_hash`` (its top 53 bits)."""
    return (yarn_hash(indices, stream, salt) >> np.uint64(11)).astype(np.float64) / 2.0**53
