"""Bake quality (no bpy): the named resolutions and ray budgets the UI offers, the exit
bins (uniform in sin theta_o and phi_o) and the incidence nodes a profile needs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.errors import InputError
from ..base.validation import check_int, lookup
from ..fiber.crosssection import CrossSection
from ..fiber.fibers import FiberSpec


@dataclass(frozen=True)
class Quality:
    """Resolution and ray budget of a bake."""

    n_theta_o: int
    n_phi_o: int
    n_psi: int  # psi nodes over [0, pi] (fewer for higher symmetry)
    rays_per_incidence: int

    def __post_init__(self) -> None:
        for name, low, high in (
            ("n_theta_o", 2, 512),
            ("n_phi_o", 2, 1024),
            ("n_psi", 1, 64),
            ("rays_per_incidence", 100, MAX_RAYS_PER_INCIDENCE),
        ):
            check_int(f"Quality.{name}", getattr(self, name), low, high)
        if self.n_theta_o % 2:
            raise InputError(
                f"Quality.n_theta_o must be even (bins symmetric about theta_o = 0), "
                f"got {self.n_theta_o}"
            )


# A bake traces n_theta_i x n_psi x rays paths; 2e7 per node is ~20x the 'high' level.
MAX_RAYS_PER_INCIDENCE = 20_000_000


@dataclass(frozen=True)
class QualityLevel:
    """One named bake quality: its resolution and budget, and how the UI names it."""

    quality: Quality
    label: str
    description: str
    estimate: str  # wall time of a first bake on two cores


QUALITY_LEVELS = {
    "draft": QualityLevel(
        Quality(n_theta_o=16, n_phi_o=32, n_psi=4, rays_per_incidence=20_000),
        "Draft",
        "Seconds per bake; noisy tables",
        "~5 s",
    ),
    "default": QualityLevel(
        Quality(n_theta_o=24, n_phi_o=48, n_psi=7, rays_per_incidence=220_000),
        "Default",
        "Tens of seconds per bake; ~3 % table error",
        "10-50 s",
    ),
    "high": QualityLevel(
        Quality(n_theta_o=48, n_phi_o=96, n_psi=13, rays_per_incidence=1_000_000),
        "High",
        "Minutes per bake",
        "minutes",
    ),
}
QUALITIES = {name: level.quality for name, level in QUALITY_LEVELS.items()}
# Rough fibers (mean facet angle >= 10 deg: cotton) scatter into lobes at least 20 deg
# wide; exit bins a third coarser still resolve them and halve the noise per bin.
ROUGH_FIBER_DEG = 10.0


def quality_for(name: str, fiber: FiberSpec) -> Quality:
    """The named quality preset, with exit bins matched to the fiber's lobe width."""
    q = lookup("quality", QUALITIES, name)
    if fiber.microfacet_angle_deg < ROUGH_FIBER_DEG:
        return q
    coarser = max(8, 2 * round(q.n_theta_o / 3))
    return Quality(coarser, 2 * coarser, q.n_psi, q.rays_per_incidence)


def sin_theta_centres(n_theta_o: int) -> np.ndarray:
    """sin(theta_o) at the centres of ``n_theta_o`` bins uniform in [-1, 1]."""
    return -1.0 + (np.arange(n_theta_o) + 0.5) * 2.0 / n_theta_o


def phi_centres(n_phi_o: int) -> np.ndarray:
    """phi_o (rad) at the centres of ``n_phi_o`` bins uniform in [-pi, pi)."""
    return -math.pi + (np.arange(n_phi_o) + 0.5) * 2.0 * math.pi / n_phi_o


def exit_bin_solid_angle(n_theta_o: int, n_phi_o: int) -> float:
    """Solid angle of one exit bin (sr); bins are equal-area."""
    return (2.0 / n_theta_o) * (2.0 * math.pi / n_phi_o)


def exit_bins(
    sin_theta: np.ndarray, phi: np.ndarray, n_theta_o: int, n_phi_o: int
) -> tuple[np.ndarray, np.ndarray]:
    """Exit bin indices: uniform in sin(theta_o) over [-1, 1], phi_o over [-pi, pi)."""
    bt = np.clip(((sin_theta + 1.0) * 0.5 * n_theta_o).astype(np.int64), 0, n_theta_o - 1)
    wrapped = np.mod(phi + math.pi, 2.0 * math.pi)
    bp = np.clip((wrapped / (2.0 * math.pi) * n_phi_o).astype(np.int64), 0, n_phi_o - 1)
    return bt, bp


def incidence_nodes(section: CrossSection, quality: Quality) -> tuple[np.ndarray, np.ndarray]:
    """theta_i nodes (rad) and psi nodes (rad) a table of this profile needs."""
    centres = np.arcsin(sin_theta_centres(quality.n_theta_o))
    z_symmetric = section.cuticle_tilt_deg == 0.0
    theta = centres[centres > 0.0] if z_symmetric else centres
    k = section.rotation_order
    if k == 0:
        psi = np.zeros(1)
    elif section.mirror:
        n = max(2, int(math.ceil((quality.n_psi - 1) / k)) + 1)
        psi = np.linspace(0.0, math.pi / k, n)
    else:
        n = max(2, int(math.ceil(2 * (quality.n_psi - 1) / k)))
        psi = np.arange(n) * (2.0 * math.pi / k) / n
    return theta, psi
