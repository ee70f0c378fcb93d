"""A fiber volume's single-scattering albedo and mean cosine from a baked table (no bpy)."""

from __future__ import annotations

import numpy as np

from .tables import Table


def volume_scattering(table: Table) -> tuple[tuple[float, float, float], float]:
    """Single-scattering albedo (RGB) and Henyey-Greenstein mean cosine g of a fiber
    volume from a baked table.

    Each incidence node is weighted by how often light meets a fiber from it: the
    projected width (``table.width``) times cos(theta_i) (the |w x t| of the fiber's
    extinction); nodes are uniform in sin(theta_i), i.e. uniform over the sphere. The
    energy leaving through an exit bin is S cos(theta_o) dw; g is its mean of
    cos(scattering angle) = -w_i . w_o (w_i points to the light, at phi_i = 0). The
    albedo counts the light guided along the fiber (``Table.guided``) as scattered: in
    a cloth it leaves the fiber further along, it is not absorbed (counted as absorption,
    it would darken a volume of wool in a white furnace far below its fibers); its
    direction is taken as the far field's (g).
    """
    cos_scatter, energy, weight = scattering_geometry(table)
    total = energy.sum(axis=(2, 3))
    forward = (energy * cos_scatter[:, None]).sum(axis=(2, 3))
    g = float(np.sum(weight * forward) / max(np.sum(weight * total), 1e-300))
    kept = table.albedo + table.guided[..., None]  # guided light is carried, not absorbed
    albedo = np.sum(weight[..., None] * kept, axis=(0, 1)) / np.sum(weight)
    albedo = np.clip(albedo, 0.0, 1.0)
    return (float(albedo[0]), float(albedo[1]), float(albedo[2])), float(np.clip(g, -0.999, 0.999))


def scattering_geometry(table: Table) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What a volume of the table's fibers sees: cos(scattering angle) -w_i . w_o for
    every (theta_i, theta_o, phi_o) (w_i points to the light, at phi_i = 0), the energy
    S cos(theta_o) leaving each exit bin (n_theta_i, n_psi, n_theta_o, n_phi_o; mean of
    RGB), and each incidence node's weight, how often light meets a fiber from there:
    the projected width times cos(theta_i) (n_theta_i, n_psi)."""
    theta_o, phi_o = table.exit_bin_centres()
    ct_i, st_i = np.cos(table.theta_i), np.sin(table.theta_i)
    cos_scatter = -(
        ct_i[:, None, None] * np.cos(theta_o)[None, :, None] * np.cos(phi_o)[None, None, :]
        + st_i[:, None, None] * np.sin(theta_o)[None, :, None]
    )
    energy = table.values.astype(np.float64).mean(axis=-1) * np.cos(theta_o)[None, None, :, None]
    return cos_scatter, energy, table.width * ct_i[:, None]
