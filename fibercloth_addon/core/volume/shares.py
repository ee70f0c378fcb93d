"""Each look's share of a designed cloth's extinction, as the grids a shader reads
(no bpy).

A volume shader mixes the looks' albedos by the shares it reads at a point, and Cycles
reads a grid by interpolating between voxel centres (trilinear, or one stochastic tap
in 5.0). At the cloth's surface a point between a fiber voxel and an empty one would
read a share pulled towards 0 - the first look's colour - while the extinction there
is still the fibers': a thin cloth is mostly surface, and a blue stripe over a white
ground rendered far too pale. So the shares are written over the occupied voxels and
their 26 neighbours, each neighbour taking the extinction-weighted mean share of the
occupied voxels around it; an occupied voxel keeps its own."""

from __future__ import annotations

import numpy as np

from .voxelize import VoxelGrid

SHARES_VERSION = 1  # part of a designed cloth's VDB keys: bump when the shares change
STEPS = (-1, 0, 1)
NEIGHBOURS = np.array([(i, j, k) for i in STEPS for j in STEPS for k in STEPS if i or j or k])


def dilated_shares(grid: VoxelGrid, looks: int) -> tuple[np.ndarray, np.ndarray]:
    """The voxels (ijk, (m, 3) int32) the share grids are written over and each
    one's share per look ((m, looks) float32; zeros where the grid has no fiber of a
    look): the occupied voxels with their own, and their neighbours inside the grid's
    bounds with the extinction-weighted mean of the occupied ones beside them."""
    shares = np.zeros((grid.occupied, looks), np.float32)
    if grid.look_share is None:
        shares[:, 0] = 1.0
    else:
        shares[:, : grid.look_share.shape[1]] = grid.look_share
    shape = np.array(grid.shape, np.int64)

    def key(ijk: np.ndarray) -> np.ndarray:
        return (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2]

    occupied = key(grid.ijk.astype(np.int64))
    weight = grid.sigma_mean.astype(np.float64)
    keys, sums, weights = [], [], []
    for offset in NEIGHBOURS:
        ijk = grid.ijk.astype(np.int64) + offset
        inside = np.all((ijk >= 0) & (ijk < shape), axis=1)
        keys.append(key(ijk[inside]))
        sums.append(shares[inside] * weight[inside, None])
        weights.append(weight[inside])
    around, slot = np.unique(np.concatenate(keys), return_inverse=True)
    total = np.bincount(slot, np.concatenate(weights), minlength=len(around))
    summed = np.stack(
        [np.bincount(slot, s, minlength=len(around)) for s in np.concatenate(sums).T], 1
    )
    new = ~np.isin(around, occupied)
    mean = summed[new] / np.maximum(total[new], 1e-300)[:, None]
    ring = np.stack(np.unravel_index(around[new], tuple(shape)), axis=1).astype(np.int32)
    return (np.concatenate([grid.ijk, ring]), np.concatenate([shares, mean.astype(np.float32)]))
