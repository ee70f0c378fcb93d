"""A coarse level's statistics on finer voxels where its yarns lie (no bpy): each
coarse voxel keeps its extinction and fiber volume, each fine voxel the gamma law's
alpha and the looks of its yarns; a coarse voxel the fine grid misses keeps its values."""

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.volume.refine import refined_grid
from fibercloth_addon.core.volume.voxelize import VoxelGrid


def grid(ijk, mean, shape, h, shares=None, var=None):
    n = len(ijk)
    rng = np.random.default_rng(n)
    return VoxelGrid(
        origin_m=np.array([0.1, 0.2, 0.3]),
        voxel_size_m=h,
        shape=shape,
        subvoxels=4,
        ijk=np.array(ijk, np.int32),
        sigma_mean=np.array(mean, np.float32),
        sigma_var=np.array(var if var is not None else np.square(mean) * 0.5, np.float32),
        volume_fraction=np.array(mean, np.float32) * 1e-4,
        orientation=rng.uniform(0, 1, (n, 6)).astype(np.float32),
        look_share=None if shares is None else np.array(shares, np.float32),
    )


def test_each_coarse_voxel_keeps_its_sums_and_each_fine_voxel_its_alpha():
    coarse = grid([(0, 0, 0), (1, 0, 0)], [8.0, 4.0], (2, 1, 1), 2.0, [(0.5, 0.5), (1.0, 0.0)])
    # The yarns fill two children of the first voxel, 3:1; none of the second's.
    fine = grid([(0, 0, 0), (1, 1, 1)], [3.0, 1.0], (4, 2, 2), 1.0, [(1.0, 0.0), (0.0, 1.0)])
    out = refined_grid(coarse, fine)
    assert out.voxel_size_m == 1.0 and out.shape == (4, 2, 2)
    np.testing.assert_array_equal(out.origin_m, coarse.origin_m)
    found = {tuple(v): i for i, v in enumerate(out.ijk.tolist())}
    assert len(found) == 2 + 8  # the first's two yarn children, the second's eight
    first = [found[(0, 0, 0)], found[(1, 1, 1)]]
    # w = fine / mean of the 8 children = 3 / 0.5 and 1 / 0.5
    np.testing.assert_allclose(out.sigma_mean[first], [8.0 * 6.0, 8.0 * 2.0])
    for i in range(2):  # each coarse voxel's mean and fiber volume over its children
        children = [k for v, k in found.items() if v[0] // 2 == i]
        assert out.sigma_mean[children].sum() / 8 == pytest.approx(coarse.sigma_mean[i])
        assert out.volume_fraction[children].sum() / 8 == pytest.approx(coarse.volume_fraction[i])
        own = coarse.orientation[[i] * len(children)]
        np.testing.assert_allclose(out.orientation[children], own)
    alpha = out.sigma_mean.astype(float) ** 2 / out.sigma_var
    np.testing.assert_allclose(alpha, 2.0, rtol=1e-6)  # mean^2 / var = 1 / 0.5 everywhere
    np.testing.assert_allclose(out.look_share[first], [(1.0, 0.0), (0.0, 1.0)])
    second = [k for v, k in found.items() if v[0] >= 2]
    np.testing.assert_allclose(out.look_share[second], [(1.0, 0.0)] * 8)  # the coarse share
    keys = np.ravel_multi_index(tuple(out.ijk.T), out.shape)
    assert np.all(np.diff(keys) > 0)  # sorted, as voxelize's


def test_a_fine_grid_not_over_the_coarse_frame_is_refused():
    coarse = grid([(0, 0, 0)], [1.0], (2, 1, 1), 2.0)
    with pytest.raises(InputError, match="finer grid over coarse"):
        refined_grid(coarse, grid([(0, 0, 0)], [1.0], (3, 2, 2), 1.0))
