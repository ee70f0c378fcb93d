"""Woven swatch layouts: warp and weft yarn centerlines from a weave matrix.

A weave matrix W (rows: weft yarns, columns: warp yarns, repeating) holds 1 where the
warp passes over the weft. Warp yarn j runs along x at y = j * spacing, weft yarn i
along y at x = i * spacing. At crossing (i, j) the warp sits at z = +A if W[i, j] else
-A and the weft at the opposite height, so the two centerlines are 2A apart there;
between crossings each yarn moves between its crossing heights along a smootherstep
6f^5 - 15f^4 + 10f^3 (zero slope and curvature at the crossings, so floats stay flat).
A half cosine would bring the yarns closer than 2A just beside each crossing (to
1.93 r at A = 1.05 r, spacing 3.5 r); the smootherstep keeps them >= 2.002 r there.

Patterns (textbook definitions, e.g. Hearle & Morton 2008 / any weaving handbook):
plain 1/1; twills 2/1, 2/2, 3/1 (the float advances by one yarn per pick); 5-harness
satin (warp-faced: each warp floats over four wefts, interlacing points step 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..base.validation import check_int, check_real, lookup


def twill(over: int, under: int) -> np.ndarray:
    """Weave matrix of an over/under twill: row i is the base row shifted by i."""
    base = np.array([1] * over + [0] * under, dtype=bool)
    return np.stack([np.roll(base, i) for i in range(over + under)])


def satin(harness: int, step: int) -> np.ndarray:
    """Weave matrix of a warp-faced satin: in row i only the warp at (i * step) mod
    harness goes under the weft, so every warp floats over harness - 1 wefts."""
    matrix = np.ones((harness, harness), dtype=bool)
    matrix[np.arange(harness), (np.arange(harness) * step) % harness] = False
    return matrix


WEAVE_PATTERNS: dict[str, np.ndarray] = {
    "plain": twill(1, 1),
    "twill_2_1": twill(2, 1),
    "twill_2_2": twill(2, 2),
    "twill_3_1": twill(3, 1),
    "satin_5": satin(5, 2),
}
WEAVE_LABELS = {
    "plain": "Plain",
    "twill_2_1": "Twill 2/1",
    "twill_2_2": "Twill 2/2",
    "twill_3_1": "Twill 3/1",
    "satin_5": "Satin (5-harness)",
}


@dataclass(frozen=True)
class Weave:
    """A swatch of ``warps`` x ``wefts`` yarns in ``pattern``, ``spacing_m`` apart, with
    crossing heights +-``crimp_m`` (m)."""

    pattern: str = "plain"
    warps: int = 4
    wefts: int = 4
    spacing_m: float = 0.6e-3
    crimp_m: float = 0.15e-3
    samples_per_crossing: int = 16
    matrix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "matrix", lookup("weave pattern", WEAVE_PATTERNS, self.pattern))
        check_int("warps", self.warps, 1, 1000)
        check_int("wefts", self.wefts, 1, 1000)
        check_real("spacing_m", self.spacing_m, 0.0, 1.0, low_open=True)
        check_real("crimp_m", self.crimp_m, 0.0, 1.0)
        check_int("samples_per_crossing", self.samples_per_crossing, 2, 256)

    def warp_over(self, weft: int, warp: int) -> bool:
        """Whether warp ``warp`` passes over weft ``weft``."""
        rows, cols = self.matrix.shape
        return bool(self.matrix[weft % rows, warp % cols])

    def _heights(self, signs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions along a yarn and its heights, from crossing signs (+1 over)."""
        count = len(signs)
        n = count * self.samples_per_crossing + 1
        s = np.linspace(-0.5, count - 0.5, n)  # in units of the spacing
        # Heights at the crossings, held flat half a spacing beyond the ends.
        knots = np.concatenate([[signs[0]], signs, [signs[-1]]]).astype(np.float64)
        position = s + 1.0  # knot k sits at s = k - 1
        k = np.clip(np.floor(position).astype(int), 0, count)
        f = position - k
        blend = f * f * f * (f * (6.0 * f - 15.0) + 10.0)  # smootherstep: flat to 2nd order
        z = self.crimp_m * (knots[k] + (knots[np.minimum(k + 1, count + 1)] - knots[k]) * blend)
        return s * self.spacing_m, z

    def centre_m(self) -> tuple[float, float, float]:
        """Centre of the bounds of all yarn paths (m)."""
        points = np.concatenate(self.warp_paths() + self.weft_paths())
        return tuple(float(x) for x in 0.5 * (points.min(axis=0) + points.max(axis=0)))

    def warp_paths(self) -> list[np.ndarray]:
        """Warp centerlines, each (n, 3), running along +x."""
        paths = []
        for j in range(self.warps):
            signs = np.array([1.0 if self.warp_over(i, j) else -1.0 for i in range(self.wefts)])
            x, z = self._heights(signs)
            paths.append(np.stack([x, np.full_like(x, j * self.spacing_m), z], axis=1))
        return paths

    def weft_paths(self) -> list[np.ndarray]:
        """Weft centerlines, each (n, 3), running along +y."""
        paths = []
        for i in range(self.wefts):
            signs = np.array([-1.0 if self.warp_over(i, j) else 1.0 for j in range(self.warps)])
            y, z = self._heights(signs)
            paths.append(np.stack([np.full_like(y, i * self.spacing_m), y, z], axis=1))
        return paths
