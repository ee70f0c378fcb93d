"""A designed cloth's looks voxel by voxel (no bpy): each voxel's albedo and phase
from its looks' shares of its extinction, as the grids a volume shader reads.

Looks are laid yarn by yarn, so within a voxel that holds two (a stripe's edge, or a
blue warp over a white weft in a volume voxel wider than a yarn) their fibers lie side
by side, not intimately mixed: each look's yarns reflect with their own albedo and the
voxel's colour is their reflectances' average, not the reflectance of their averaged
albedo (multiple scattering makes reflectance convex in the albedo, so the averaged
albedo reflects less than the looks do side by side). So a voxel's albedo, per RGB
channel, is the one whose reflectance is the share-weighted mean of the looks'
reflectances, with the diffusive reflectance of a semi-infinite medium of isotropic
scatterers in the two-stream approximation, R(a) = (1 - g) / (1 + g), g = sqrt(1 - a)
(Hapke 1981, "Bidirectional reflectance spectroscopy 1. Theory", J. Geophys. Res. 86,
3039), inverted by a = 4 R / (1 + R)^2. A voxel of one look keeps that look's albedo
exactly. The HG mean cosine mixes linearly by share (the mean cosine of a mixture of
scatterers).

Side by side is a limit: a cloth is a few transport lengths thick and its yarns about
as wide, so some of the light entering one look's yarn leaves through the other's, as
in an intimate mixture (Hapke's other limit: the albedo itself averaged by share). The
fibers of the gingham's blue x white checks reflect 0.81 of their pure checks' mean,
where side-by-side mixing keeps the mean. So a cloth's ``intimacy`` t in [0, 1]
(``look_mixing``: fitted, as its looks are, to its fibers' render) takes the voxel's
reflectance that far from the side-by-side mean towards the reflectance of the
share-averaged albedo: R = (1 - t) sum s_k R(a_k) + t R(sum s_k a_k); a voxel of one
look keeps its albedo at any t.

Cycles reads a grid by interpolating between voxel centres (trilinear, or one
stochastic tap in 5.0), so at the cloth's surface a point between a fiber voxel and an
empty one would read a value pulled towards the empty voxel's 0 while the extinction
there is still the fibers': the look grids are written over the occupied voxels and
their face neighbours, each neighbour taking the extinction-weighted mean share of the
occupied voxels beside it. Everything is precomputed in float64, so the shader only
reads: no nonlinear maths on stochastic reads."""

from __future__ import annotations

import numpy as np

from ..base.errors import InputError
from .voxelize import VoxelGrid

SHARES_VERSION = 5  # part of a designed cloth's VDB keys: bump when the look grids change
# The six face neighbours: on a sheet of voxels, even one stepping through a fold, every
# empty voxel a point inside an occupied one interpolates from faces some occupied voxel
# (all 26 neighbours took four times as long and add only voxels beside the cloth's
# outer edges and corners).
NEIGHBOURS = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])


def reflectance(albedo: np.ndarray) -> np.ndarray:
    """Two-stream diffusive reflectance of a semi-infinite medium of isotropic
    scatterers of single-scattering ``albedo`` in [0, 1]."""
    root = np.sqrt(np.clip(1.0 - np.asarray(albedo, np.float64), 0.0, 1.0))
    return (1.0 - root) / (1.0 + root)


def albedo_of_reflectance(r: np.ndarray) -> np.ndarray:
    """The albedo whose ``reflectance`` is ``r`` in [0, 1]."""
    r = np.clip(np.asarray(r, np.float64), 0.0, 1.0)
    return 4.0 * r / (1.0 + r) ** 2


def voxel_looks(
    shares: np.ndarray, albedos: np.ndarray, anisotropies: np.ndarray, intimacy: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Per voxel (shares (n, L), summing to 1) its albedo (n, 3), the looks' albedos
    ((L, 3)) mixed in reflectance side by side, or ``intimacy`` of the way to the
    reflectance of their share-averaged albedo, and its HG mean cosine (n,), the looks'
    (L,) mixed by share."""
    if not 0.0 <= intimacy <= 1.0:
        raise InputError(f"intimacy must be in [0, 1], got {intimacy}")
    weights = np.asarray(shares, np.float64)
    looks = np.asarray(albedos, np.float64)
    side_by_side = weights @ reflectance(looks)
    intimate = reflectance(weights @ looks)
    mixed = albedo_of_reflectance((1.0 - intimacy) * side_by_side + intimacy * intimate)
    return mixed, weights @ np.asarray(anisotropies, np.float64)


def dilated_shares(grid: VoxelGrid, looks: int) -> tuple[np.ndarray, np.ndarray]:
    """The voxels (ijk, (m, 3) int32) the look grids are written over and each one's
    share per look ((m, looks) float64; zeros where the grid has no fiber of a look):
    the occupied voxels with their own, and their neighbours inside the grid's bounds
    with the extinction-weighted mean of the occupied ones beside them."""
    shares = np.zeros((grid.occupied, looks), np.float64)
    if grid.look_share is None:
        shares[:, 0] = 1.0
    else:
        shares[:, : grid.look_share.shape[1]] = grid.look_share
    # Keys in the grid's index box padded by one voxel each side, so a neighbour's key
    # is its voxel's key plus a constant (no wrapping) and the keys stay sorted.
    padded = np.array(grid.shape, np.int64) + 2
    ijk = grid.ijk.astype(np.int64) + 1
    keys_all = (ijk[:, 0] * padded[1] + ijk[:, 1]) * padded[2] + ijk[:, 2]
    order = np.argsort(keys_all)
    occupied = keys_all[order]
    weight = grid.sigma_mean.astype(np.float64)[order]
    weighted = shares[order] * weight[:, None]
    # The ring is merged offset by offset into sorted arrays (a neighbour list of all
    # offsets at once held 26 entries per voxel of a coarse level one voxel thick:
    # 4.8 GB for 3 M voxels; merged, 1.3 GB).
    ring_keys = np.empty(0, np.int64)
    total = np.empty(0)
    summed = np.empty((0, looks))
    for offset in NEIGHBOURS:  # the neighbours that are not occupied themselves
        around = occupied + int((offset[0] * padded[1] + offset[1]) * padded[2] + offset[2])
        at = np.minimum(np.searchsorted(occupied, around), len(occupied) - 1)
        new = occupied[at] != around
        found, w, ws = around[new], weight[new], weighted[new]  # sorted, unique
        where = np.searchsorted(ring_keys, found)
        hit = where < len(ring_keys)
        hit[hit] = ring_keys[where[hit]] == found[hit]
        total[where[hit]] += w[hit]
        summed[where[hit]] += ws[hit]
        miss = ~hit
        ring_keys = np.insert(ring_keys, where[miss], found[miss])
        total = np.insert(total, where[miss], w[miss])
        summed = np.insert(summed, where[miss], ws[miss], axis=0)
    ring = np.stack(np.unravel_index(ring_keys, tuple(padded)), axis=1) - 1
    inside = np.all((ring >= 0) & (ring < padded - 2), axis=1)
    mean = (summed / np.maximum(total, 1e-300)[:, None])[inside]
    ring = ring[inside].astype(np.int32)
    return np.concatenate([grid.ijk, ring]), np.concatenate([shares, mean])
