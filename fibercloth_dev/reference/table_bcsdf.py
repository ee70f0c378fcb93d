"""The baked table as the reference renderer's BCSDF: rotation-averaged, evaluated and
sampled on the bake's own grid (or a closure's values on it), constant over each
incidence bin as over each exit bin.

Constant, not interpolated between incidence nodes: a path samples its next direction
w from the exit distribution of the known direction v's node, and weights it by S(w ->
v), evaluated at w's node. On the reciprocal grid (``TableBCSDF.reciprocal``) the two
are the same value, so a sample's weight S cos / pdf is the node's albedo up to the
bin's colour and cosine spread (at most 1.8 per bounce on the bench's tables). Linear
interpolation over incidence made S(w -> v) and S(v -> w) differ wherever a sharp
lobe changes between neighbouring nodes: weights up to 23 per bounce, and in the
polyester swatch's reference (96^2, 64 spp) one pixel of 117 that moved the frame's
mean red by 10 % (CIEDE2000 of its fitted closure 1.51 against 0.41 without it)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.optics.quality import (
    exit_bin_solid_angle,
    exit_bins,
    phi_centres,
    sin_theta_centres,
)
from fibercloth_addon.core.optics.tables import Table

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
        to, po = exit_bins(sin_o, phi, *self.exit_shape)
        return self.values[self._node(sin_i), to, po]

    def _node(self, sin_i: np.ndarray) -> np.ndarray:
        """The incidence node nearest each (folded) sin(theta_i): on a bake's grid, the
        one at the centre of its bin."""
        nodes = self.sin_theta_i
        if len(nodes) == 1:
            return np.zeros(np.shape(sin_i), np.int64)
        upper = np.clip(np.searchsorted(nodes, sin_i), 1, len(nodes) - 1)
        nearer_upper = np.abs(nodes[upper] - sin_i) < np.abs(sin_i - nodes[upper - 1])
        return np.where(nearer_upper, upper, upper - 1)

    @cached_property
    def _exit_cdf(self) -> np.ndarray:
        """Per incidence node, the CDF over flattened exit bins of S cos(theta_o) (NaN
        for a node that scatters nothing)."""
        n_t, _ = self.exit_shape
        cos_o = np.sqrt(1.0 - sin_theta_centres(n_t) ** 2)
        energy = self.values.mean(axis=-1) * cos_o[None, :, None]
        cdf = np.cumsum(np.maximum(energy.reshape(len(self.sin_theta_i), -1), 0.0), axis=1)
        totals = cdf[:, -1:]
        return np.where(totals > 0, cdf / np.where(totals > 0, totals, 1.0), np.nan)

    def _bin_probability(self, node: np.ndarray, flat_bin: np.ndarray) -> np.ndarray:
        cdf = self._exit_cdf
        upper = cdf[node, flat_bin]
        lower = np.where(flat_bin > 0, cdf[node, np.maximum(flat_bin - 1, 0)], 0.0)
        return np.nan_to_num(upper - lower, nan=0.0)

    def pdf(self, sin_known: np.ndarray, sin_w: np.ndarray, phi_w: np.ndarray) -> np.ndarray:
        """Solid-angle density (1/sr) with which ``sample`` draws (sin_w, phi_w) given
        the known direction's sin(theta); phi_w measured from the known direction."""
        n_t, n_p = self.exit_shape
        sin_k, sin_w = self._fold(sin_known, sin_w)
        node = self._node(sin_k)
        to, po = exit_bins(sin_w, phi_w, n_t, n_p)
        table = self._bin_probability(node, to * n_p + po)
        solid_angle = exit_bin_solid_angle(n_t, n_p)
        usable = np.isfinite(self._exit_cdf[node, -1])
        table_share = np.where(usable, 1.0 - UNIFORM_FRACTION, 0.0)
        return table_share * table / solid_angle + (1.0 - table_share) / (4.0 * math.pi)

    def sample(self, sin_known: np.ndarray, rng: np.random.Generator) -> tuple:
        """Draw exit directions (sin_w, phi_w from the known direction's azimuth) from
        the exit distribution of the known direction's incidence node, with 10 %
        uniform."""
        n = len(sin_known)
        n_t, n_p = self.exit_shape
        flip = (sin_known < 0.0) & self.z_symmetric
        node = self._node(np.where(flip, -sin_known, sin_known))
        cdf = self._exit_cdf
        u = rng.random(n)
        flat = np.zeros(n, np.int64)
        for k in np.unique(node):
            chosen = node == k
            flat[chosen] = np.searchsorted(np.nan_to_num(cdf[k], nan=1.0), u[chosen], "right")
        flat = np.minimum(flat, n_t * n_p - 1)
        to, po = np.divmod(flat, n_p)
        sin_w = -1.0 + (to + rng.random(n)) * 2.0 / n_t
        phi_w = -math.pi + (po + rng.random(n)) * 2.0 * math.pi / n_p
        sin_w = np.where(flip, -sin_w, sin_w)
        uniform = (rng.random(n) < UNIFORM_FRACTION) | ~np.isfinite(cdf[node, -1])
        sin_w = np.where(uniform, rng.uniform(-1.0, 1.0, n), sin_w)
        phi_w = np.where(uniform, rng.uniform(-math.pi, math.pi, n), phi_w)
        return sin_w, phi_w, self.pdf(sin_known, sin_w, phi_w)
