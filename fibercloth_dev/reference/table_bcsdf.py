"""The baked table as the reference renderer's BCSDF: rotation-averaged, evaluated and
sampled on the bake's own grid (or a closure's values on it).

A path at a fiber knows the direction it leaves towards (v, the view) and draws the
one light arrives from (w), weighted by S(w -> v) cos / pdf. S(w -> v) is linear in
sin(theta_w) between the incidence nodes and constant over v's exit bin and the
azimuth's, so ``sample`` draws w from exactly that: the column of the table at v's
exit bin, piecewise linear in sin(theta_w), constant in each azimuth bin (with 10 %
uniform directions). A bounce then weighs the column's integral times cos(theta_w), up
to the colour's spread. Drawing w from the row of v's incidence instead (the exit
distribution of light arriving from v, S(v -> w), which only reciprocity makes the
same) weighed a bounce up to 23 on the polyester bench table, where a sharp lobe
changes between neighbouring nodes, and put one pixel of 117 in the polyester
swatch's reference (96^2, 64 spp) that moved the frame's mean red by 10 %."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.optics.quality import exit_bins, phi_centres, sin_theta_centres
from fibercloth_addon.core.optics.tables import Table, bracket

UNIFORM_FRACTION = 0.1  # share of exit directions drawn uniformly over the sphere


@dataclass(frozen=True)
class TableBCSDF:
    """A rotation-averaged BCSDF on the bake's grid: ``values`` (n_i, n_t, n_p, 3) in
    1/sr for light from the incidence nodes ``sin_theta_i`` (n_i, increasing) into exit
    bins uniform in sin(theta_o) over [-1, 1] and phi_o over [-pi, pi) (phi_o measured
    from the light's azimuth about the fiber axis); ``z_symmetric``: only theta_i >= 0
    is stored and S(-theta_i, -theta_o) = S(theta_i, theta_o); ``width``: the fiber's
    mean projected width over its nominal diameter, by which the renderer widens the
    curves that use it (``values`` are per unit of that width)."""

    sin_theta_i: np.ndarray
    values: np.ndarray
    z_symmetric: bool
    width: float = 1.0

    @classmethod
    def from_table(cls, table: Table, reciprocal: bool = True) -> "TableBCSDF":
        """The table averaged over psi as a rotation-independent closure should see it;
        with ``reciprocal`` also averaged with S(w_o -> w_i) (``TableBCSDF.reciprocal``).

        A bake's S is per unit nominal diameter D, and a non-round profile intercepts
        its projected width W(theta_i, psi): S integrates to W / D x albedo, over 1 for
        a wide profile, so curves of diameter D would create light at every bounce
        (the cotton swatch's blue, albedo 0.99, rendered 5x too bright with pixels of
        500). The BCSDF is therefore S D / W (psi-averaged W, at each incidence), and
        the curves are widened to the mean W (``width``)."""
        from fibercloth_addon.core.optics.fit import psi_average, psi_weights

        weights, _ = psi_weights(table)
        width = table.width @ weights  # (n_ti,) W / D averaged over psi
        values = psi_average(table)[:, 0] / width[:, None, None, None]
        mean_width = float(np.sum(width * np.cos(table.theta_i)) / np.sum(np.cos(table.theta_i)))
        z_symmetric = bool(table.meta["z_symmetric"])
        averaged = cls(np.sin(table.theta_i), values, z_symmetric, mean_width)
        return averaged.reciprocal() if reciprocal else averaged

    def reciprocal(self) -> "TableBCSDF":
        """0.5 (S(w_i -> w_o) + S(w_o -> w_i)) on the full grid of incidences (both signs
        of theta_i): a BCSDF is reciprocal, a traced table only up to its Monte-Carlo
        noise, and the asymmetric part turned into fireflies when exits are sampled
        from one ordering and weighted by the other (a reference of the cotton swatch at
        96 spp had a pixel RMS 4.5 times its mean). Needs the incidence nodes at the
        exit-bin centres, as a bake puts them."""
        n_t, n_p = self.exit_shape
        centres = sin_theta_centres(n_t)
        folded = np.round(self._fold(centres, centres)[0], 9)
        if not set(folded) <= set(np.round(self.sin_theta_i, 9)):
            raise InputError("reciprocal: the incidence nodes are not the exit-bin centres")
        a, b, phi = np.meshgrid(centres, centres, phi_centres(n_p), indexing="ij")
        full = self.eval(a.ravel(), b.ravel(), phi.ravel())
        full = full.reshape(n_t, n_t, n_p, 3)  # S(centre a -> bin b, azimuth bin p)
        swapped = full.transpose(1, 0, 2, 3)[:, :, ::-1]  # S(b -> a) at azimuth -phi
        return TableBCSDF(centres, 0.5 * (full + swapped), False, self.width)

    @classmethod
    def from_closure(cls, params, n_theta: int = 48, n_phi: int = 96) -> "TableBCSDF":
        """A Chiang closure (``core.chiang.ChiangParams``, or a ``core.lobes.LobeMix``)
        on a table grid of its own: incidence at every exit-bin centre, values the mean
        over each azimuth bin."""
        from fibercloth_addon.core.optics.lobes import closure_far_field

        sin_nodes = sin_theta_centres(n_theta)
        theta = np.arcsin(sin_nodes)
        ti, to, po = np.meshgrid(theta, theta, phi_centres(n_phi), indexing="ij")
        values = closure_far_field(params, ti, to, po, phi_bin=2.0 * math.pi / n_phi)
        return cls(sin_nodes, values, False)

    @property
    def exit_shape(self) -> tuple[int, int]:
        return self.values.shape[1], self.values.shape[2]

    def _fold(self, sin_i: np.ndarray, sin_o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.z_symmetric:
            return sin_i, sin_o
        flip = sin_i < 0.0
        return np.abs(sin_i), np.where(flip, -sin_o, sin_o)

    def eval(self, sin_i: np.ndarray, sin_o: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """S (N, 3) in 1/sr for light at sin(theta_i), exit sin(theta_o), azimuth phi."""
        sin_i, sin_o = self._fold(sin_i, sin_o)
        i0, i1, f = bracket(self.sin_theta_i, sin_i)
        to, po = exit_bins(sin_o, phi, *self.exit_shape)
        return (1.0 - f)[:, None] * self.values[i0, to, po] + f[:, None] * self.values[i1, to, po]

    @cached_property
    def _columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """S(w -> v) as a function of w, per exit bin of v: breakpoints x (K + 1,) in
        sin(theta_w) over [-1, 1], the RGB-mean value at each piece's two ends, a and
        b (n_t, K, n_p: linear between them, a == b where ``eval`` holds a node's value
        - beyond the end nodes, and on each side of 0 for a z-symmetric table), the CDF
        over the pieces' masses (n_t, K n_p; NaN where a column is all zero) and each
        column's integral over w (n_t,, sr)."""
        nodes, values = self.sin_theta_i, self.values.mean(axis=-1)  # (n_i, n_t, n_p)
        if self.z_symmetric:  # S(-s -> o) = S(s -> -o)
            nodes = np.concatenate([-nodes[::-1], nodes])
            values = np.concatenate([values[::-1, ::-1], values])
        columns = values.transpose(1, 0, 2)  # (n_t, nodes, n_p)
        x, a, b = [-1.0], [columns[:, 0]], [columns[:, 0]]  # held below the first node
        for k in range(len(nodes)):
            x.append(nodes[k])
            if k + 1 == len(nodes):
                a.append(columns[:, k])
                b.append(columns[:, k])  # held above the last node
            elif self.z_symmetric and nodes[k] < 0.0 < nodes[k + 1]:  # held each side of 0
                x.append(0.0)
                a += [columns[:, k], columns[:, k + 1]]
                b += [columns[:, k], columns[:, k + 1]]
            else:
                a.append(columns[:, k])
                b.append(columns[:, k + 1])
        x.append(1.0)
        x, a, b = np.array(x), np.stack(a, axis=1), np.stack(b, axis=1)
        mass = 0.5 * (a + b) * np.diff(x)[None, :, None]  # per unit azimuth
        cdf = np.cumsum(np.maximum(mass, 0.0).reshape(len(columns), -1), axis=1)
        totals = cdf[:, -1:]
        integral = totals[:, 0] * (2.0 * math.pi / self.exit_shape[1])
        cdf = np.where(totals > 0, cdf / np.where(totals > 0, totals, 1.0), np.nan)
        return x, a, b, cdf, integral

    def _exit_bin(self, sin_v: np.ndarray) -> np.ndarray:
        """The exit theta bin of each sin(theta_v)."""
        return exit_bins(sin_v, np.zeros_like(sin_v), *self.exit_shape)[0]

    def column_integral(self, sin_v: np.ndarray) -> np.ndarray:
        """The RGB mean of S(w -> v) integrated over every w (sr), per v."""
        return self._columns[4][self._exit_bin(sin_v)]

    def pdf(self, sin_known: np.ndarray, sin_w: np.ndarray, phi_w: np.ndarray) -> np.ndarray:
        """Solid-angle density (1/sr) with which ``sample`` draws (sin_w, phi_w) given
        the known direction's sin(theta); phi_w measured from the known direction."""
        x, a, b, cdf, integral = self._columns
        to = self._exit_bin(sin_known)
        po = exit_bins(np.zeros_like(phi_w), phi_w, *self.exit_shape)[1]
        k = np.clip(np.searchsorted(x, sin_w, side="right") - 1, 0, len(x) - 2)
        f = np.clip((sin_w - x[k]) / (x[k + 1] - x[k]), 0.0, 1.0)
        value = (1.0 - f) * a[to, k, po] + f * b[to, k, po]
        total = integral[to]
        usable = np.isfinite(cdf[to, -1])
        table_share = np.where(usable, 1.0 - UNIFORM_FRACTION, 0.0)
        table = np.where(usable, value / np.where(usable, total, 1.0), 0.0)
        return table_share * table + (1.0 - table_share) / (4.0 * math.pi)

    def sample(self, sin_known: np.ndarray, rng: np.random.Generator) -> tuple:
        """Draw the directions light arrives from (sin_w, phi_w from the known
        direction's azimuth) in proportion to S(w -> known) (``_columns``), with 10 %
        uniform."""
        n = len(sin_known)
        n_p = self.exit_shape[1]
        x, a, b, cdf, _ = self._columns
        to = self._exit_bin(sin_known)
        u = rng.random(n)
        flat = np.zeros(n, np.int64)
        for t in np.unique(to):
            chosen = to == t
            flat[chosen] = np.searchsorted(np.nan_to_num(cdf[t], nan=1.0), u[chosen], "right")
        k, po = np.divmod(np.minimum(flat, cdf.shape[1] - 1), n_p)
        ends_a, ends_b = a[to, k, po], b[to, k, po]
        v = rng.random(n)  # within the piece: density a (1 - f) + b f over f in [0, 1]
        slope = ends_b - ends_a
        flat_piece = np.abs(slope) <= 1e-12 * np.maximum(ends_a + ends_b, 1e-300)
        root = np.sqrt(np.maximum(ends_a**2 + v * (ends_b**2 - ends_a**2), 0.0))
        f = np.where(flat_piece, v, (root - ends_a) / np.where(flat_piece, 1.0, slope))
        sin_w = x[k] + np.clip(f, 0.0, 1.0) * (x[k + 1] - x[k])
        phi_w = -math.pi + (po + rng.random(n)) * 2.0 * math.pi / n_p
        uniform = (rng.random(n) < UNIFORM_FRACTION) | ~np.isfinite(cdf[to, -1])
        sin_w = np.where(uniform, rng.uniform(-1.0, 1.0, n), sin_w)
        phi_w = np.where(uniform, rng.uniform(-math.pi, math.pi, n), phi_w)
        return sin_w, phi_w, self.pdf(sin_known, sin_w, phi_w)
