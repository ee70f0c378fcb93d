"""A coarse volume level's statistics on finer voxels, placed where its cloth lies
(no bpy).

A volume level's voxel may be taller than the cloth is thick (the gingham scarf's
whole view: 1.8 mm voxels over a 0.35 mm cloth). Its extinction then fills the voxel,
light runs sideways through that slab about its height before it leaves, and a
check's colour bleeds into its neighbours' however finely the looks are resolved
(``bench_design.py``: a check's median CIEDE2000 from its fibers 2.05 with look grids
twice as fine over such voxels, 1.52 with voxels of half the size). Every yarn's
centreline capsules (``lod.sampling.look_capsules``), voxelized twice as fine, say
where in each coarse voxel the yarns lie and which looks they are: each fine voxel
takes its coarse voxel's statistics in proportion to its capsules' extinction, so the
cloth keeps its thickness, each coarse voxel its extinction and fiber volume and each
fine voxel the looks of the yarns in it.
"""

from __future__ import annotations

import numpy as np

from ..base.errors import InputError
from .voxelize import Segments, VoxelGrid, finer_frame, voxelize


def refined_by(grid: VoxelGrid, capsules: Segments, voxel_m: float) -> VoxelGrid:
    """``grid`` refined to voxels of ``voxel_m`` (``grid``'s over a power of 2) where
    the yarn ``capsules`` lie, with their looks (``refined_grid``)."""
    factor = round(grid.voxel_size_m / voxel_m)
    frame = finer_frame(grid, factor)
    fine = voxelize(capsules, voxel_size_m=grid.voxel_size_m / factor, subvoxels=1, frame=frame)
    return refined_grid(grid, fine)


def refined_grid(coarse: VoxelGrid, fine: VoxelGrid) -> VoxelGrid:
    """``coarse``'s statistics on ``fine``'s voxels - a grid a power of 2 finer over
    its frame (``voxelize.finer_frame``) whose extinction says where in each coarse
    voxel the fibers lie - with ``fine``'s look shares. A fine voxel inside an occupied
    coarse voxel takes its mean extinction and fiber volume times w, its fine
    extinction over the mean of the coarse voxel's children (so the coarse voxel keeps
    its sums), its variance times w^2 (the gamma law's alpha = mean^2 / var kept) and
    its orientation. A coarse voxel that ``fine`` leaves empty keeps its values in all
    its children, with its own look shares (or the first look's)."""
    factor = round(coarse.voxel_size_m / fine.voxel_size_m)
    if factor < 2 or tuple(n * factor for n in coarse.shape) != fine.shape:
        raise InputError("fine must be a finer grid over coarse's frame (voxelize.finer_frame)")
    keys = np.ravel_multi_index(tuple(coarse.ijk.T), coarse.shape)  # sorted (np.unique)
    parents = np.ravel_multi_index(tuple((fine.ijk // factor).T), coarse.shape)
    at = np.minimum(np.searchsorted(keys, parents), len(keys) - 1)
    inside = keys[at] == parents
    at, fine_sigma = at[inside], fine.sigma_mean[inside].astype(np.float64)
    mean = np.bincount(at, fine_sigma, minlength=coarse.occupied) / factor**3
    w = fine_sigma / mean[at]
    # Coarse voxels the fine grid leaves empty: every child, at the coarse values.
    empty = np.flatnonzero(mean == 0.0)
    steps = np.arange(factor)
    children = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), -1).reshape(-1, 3)
    filled = (coarse.ijk[empty].astype(np.int64)[:, None] * factor + children[None]).reshape(-1, 3)
    at = np.concatenate([at, np.repeat(empty, len(children))])
    w = np.concatenate([w, np.ones(len(filled))])
    looks = max(_looks(coarse), _looks(fine))
    shares = np.zeros((len(at), looks), np.float32)
    shares[: inside.sum(), : _looks(fine)] = _shares(fine)[inside]
    shares[inside.sum() :, : _looks(coarse)] = _shares(coarse)[np.repeat(empty, len(children))]
    ijk = np.concatenate([fine.ijk[inside].astype(np.int64), filled])
    order = np.argsort(np.ravel_multi_index(tuple(ijk.T), fine.shape))
    ijk, at, w, shares = ijk[order], at[order], w[order], shares[order]
    return VoxelGrid(
        origin_m=coarse.origin_m,
        voxel_size_m=fine.voxel_size_m,
        shape=fine.shape,
        subvoxels=max(1, round(coarse.subvoxels / factor)),
        ijk=ijk.astype(np.int32),
        sigma_mean=(coarse.sigma_mean[at] * w).astype(np.float32),
        sigma_var=(coarse.sigma_var[at] * w * w).astype(np.float32),
        volume_fraction=(coarse.volume_fraction[at] * w).astype(np.float32),
        orientation=coarse.orientation[at],
        direction=coarse.direction,
        look_share=shares if looks > 1 else None,
    )


def _looks(grid: VoxelGrid) -> int:
    return 1 if grid.look_share is None else grid.look_share.shape[1]


def _shares(grid: VoxelGrid) -> np.ndarray:
    """Each voxel's look shares (the first look's alone where the grid has none)."""
    if grid.look_share is not None:
        return grid.look_share
    return np.ones((grid.occupied, 1), np.float32)
