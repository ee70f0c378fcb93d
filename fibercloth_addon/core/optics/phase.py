"""Phase functions of a fiber volume, fitted to a baked table (no bpy).

A volume of randomly oriented fibers scatters light by the fibers' BCSDF averaged over
their orientation. For an isotropic orientation distribution that average depends only
on mu = cos(scattering angle) and equals the table's exit energy over all incidence
nodes (weighted, like ``volume_scattering.volume_scattering``, by the projected width times
cos(theta_i): how often light meets a fiber from there), binned in mu:
``table_phase``. Cycles (4.3+) offers Henyey-Greenstein, Draine, Fournier-Forand,
Rayleigh and Mie phases and sums of closures; the candidates fitted here are

    HG(mu; g)        = (1 - g^2) / (4 pi (1 + g^2 - 2 g mu)^(3/2))  (Henyey, Greenstein 1941)
    Draine(mu; g, a) = HG(mu; g) (1 + a mu^2) / (1 + a (1 + 2 g^2) / 3)  (Draine 2003, eq. 4)
    two-lobe HG      = w HG(mu; g1) + (1 - w) HG(mu; g2)  (two Volume Scatter closures)

each normalized to 1 over the sphere, and the one with the smallest error is used. The
error is the integrated absolute difference of the distributions over the sphere
(0: identical, 2: disjoint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.optimize import nelder_mead
from .volume_scattering import scattering_geometry

PHASE_BINS = 64  # uniform in mu over [-1, 1]


@dataclass(frozen=True)
class Phase:
    """A phase function: ``kind`` 'hg' (g), 'draine' (g, alpha) or 'hg2' (g, g2,
    weight of the first lobe); ``error`` against the table it was fitted to."""

    kind: str
    g: float
    alpha: float = 0.0
    g2: float = 0.0
    weight: float = 1.0
    error: float = 0.0

    def __call__(self, mu: np.ndarray) -> np.ndarray:
        """Density per steradian at ``mu`` = cos(scattering angle)."""
        if self.kind == "hg":
            return henyey_greenstein(mu, self.g)
        if self.kind == "draine":
            return draine(mu, self.g, self.alpha)
        return self.weight * henyey_greenstein(mu, self.g) + (
            1.0 - self.weight
        ) * henyey_greenstein(mu, self.g2)

    def mean_cosine(self) -> float:
        """<mu> of the phase function (exact for HG and two-lobe HG, quadrature for Draine)."""
        if self.kind == "hg":
            return self.g
        if self.kind == "hg2":
            return self.weight * self.g + (1.0 - self.weight) * self.g2
        mu, dmu = np.linspace(-1.0, 1.0, 20001, retstep=True)
        return float(np.trapz(mu * self(mu), dx=dmu) * 2.0 * math.pi)


def henyey_greenstein(mu: np.ndarray, g: float) -> np.ndarray:
    """HG phase function (1/sr)."""
    return (1.0 - g * g) / (4.0 * math.pi * (1.0 + g * g - 2.0 * g * np.asarray(mu)) ** 1.5)


def draine(mu: np.ndarray, g: float, alpha: float) -> np.ndarray:
    """Draine's phase function (1/sr); alpha = 0 is HG, alpha = 1 Cornette-Shanks."""
    mu = np.asarray(mu)
    return (
        henyey_greenstein(mu, g)
        * (1.0 + alpha * mu * mu)
        / (1.0 + alpha * (1.0 + 2.0 * g * g) / 3.0)
    )


def bin_edges(bins: int = PHASE_BINS) -> np.ndarray:
    """Edges of the mu bins, uniform over [-1, 1]."""
    return np.linspace(-1.0, 1.0, bins + 1)


def table_phase(table, bins: int = PHASE_BINS) -> np.ndarray:
    """The orientation-averaged phase function of ``table`` (a ``tables.Table``) as a
    density per steradian in each mu bin (``bin_edges``), normalized to 1 over the
    sphere. mu = -w_i . w_o, w_i pointing to the light (at phi_i = 0)."""
    mu, energy, weight = scattering_geometry(table)
    per_incidence = np.einsum("ij,ijtp->itp", weight, energy)  # (n_theta_i, n_t, n_p)
    mu_all = np.broadcast_to(mu, per_incidence.shape)
    index = np.clip(((mu_all + 1.0) * 0.5 * bins).astype(int), 0, bins - 1)
    histogram = np.bincount(index.ravel(), weights=per_incidence.ravel(), minlength=bins)
    total = histogram.sum()
    if not total > 0.0:
        return np.full(bins, 1.0 / (4.0 * math.pi))
    return histogram / total / (2.0 * math.pi * (2.0 / bins))


def phase_error(phase: Phase, density: np.ndarray) -> float:
    """Integrated |p - density| over the sphere, the phase averaged over each mu bin."""
    edges = bin_edges(len(density))
    fine = np.linspace(0.0, 1.0, 9)[:-1] + 1.0 / 16.0  # 8 points per bin
    mu = edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * fine[None, :]
    model = phase(mu).mean(axis=1)
    return float(np.sum(np.abs(model - density)) * 2.0 * math.pi * (edges[1] - edges[0]))


def _squash(x: float, low: float, high: float) -> float:
    return low + (high - low) / (1.0 + math.exp(-x))


def fit_phase(density: np.ndarray) -> tuple[Phase, dict[str, float]]:
    """The best of HG (moment-matched and fitted), Draine and two-lobe HG for a binned
    phase ``density``; returns it and every candidate's error."""
    edges = bin_edges(len(density))
    centres = 0.5 * (edges[1:] + edges[:-1])
    mean_cos = float(np.sum(centres * density) * 2.0 * math.pi * (edges[1] - edges[0]))
    g0 = float(np.clip(mean_cos, -0.95, 0.95))
    logit = math.log((1.0 + g0) / (1.0 - g0))

    def fitted(make, x0) -> Phase:
        x, _, _ = nelder_mead(
            lambda x: phase_error(make(x), density),
            np.array(x0),
            step=0.5,
            max_evaluations=300,
            tolerance=1e-7,
        )
        candidate = make(x)
        return Phase(**{**candidate.__dict__, "error": phase_error(candidate, density)})

    candidates = {
        "hg_moment": Phase("hg", g0, error=phase_error(Phase("hg", g0), density)),
        "hg": fitted(lambda x: Phase("hg", _squash(x[0], -0.98, 0.98)), [logit]),
        "draine": fitted(
            lambda x: Phase("draine", _squash(x[0], -0.98, 0.98), _squash(x[1], 0.0, 10.0)),
            [logit, -2.0],
        ),
        "hg2": fitted(
            lambda x: Phase(
                "hg2",
                _squash(x[0], -0.98, 0.98),
                0.0,
                _squash(x[1], -0.98, 0.98),
                _squash(x[2], 0.0, 1.0),
            ),
            [logit + 1.0, -logit, 0.0],
        ),
    }
    best = min(candidates.values(), key=lambda p: p.error)
    return best, {name: p.error for name, p in candidates.items()}


def volume_phase(table) -> Phase:
    """The best-fitting phase function of a fiber volume made of ``table``'s fiber."""
    return fit_phase(table_phase(table))[0]
