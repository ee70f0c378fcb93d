"""A designed cloth's looks per voxel (no bpy): each look's share of a voxel is its own
fibers' extinction over all fibers' (voxelizing each look alone is the reference); the
shares are dilated one voxel with occupied voxels unchanged; looks mix in reflectance
(a voxel of one look keeps its albedo exactly) and their mean cosines by share."""

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.volume.shares import (
    albedo_of_reflectance,
    dilated_shares,
    reflectance,
    voxel_looks,
)
from fibercloth_addon.core.volume.voxelize import Segments, VoxelGrid, voxelize


def test_each_looks_share_is_its_own_extinction_over_all():
    """The reference: the same segments voxelized with every other look's fibers made
    1e9 times thinner (same bounds, so the same voxels) give look k's own extinction."""
    rng = np.random.default_rng(3)
    n = 1200
    start = rng.uniform(0, 1e-3, (n, 3))
    end = start + rng.normal(0, 1e-4, (n, 3))
    look = np.repeat(np.arange(3, dtype=np.int32), n // 3)
    radius = np.full(n, 5e-6)
    grid = voxelize(Segments(start, end, radius, look), voxel_size_m=1e-4, subvoxels=4)
    assert grid.look_share.shape == (grid.occupied, 3)
    np.testing.assert_allclose(grid.look_share.sum(1), 1.0, rtol=1e-5)
    for k in range(3):
        thin = np.where(look == k, radius, radius * 1e-9)
        alone = voxelize(Segments(start, end, thin), voxel_size_m=1e-4, subvoxels=4)
        np.testing.assert_array_equal(alone.ijk, grid.ijk)
        expected = alone.sigma_mean.astype(np.float64) / grid.sigma_mean
        np.testing.assert_allclose(grid.look_share[:, k], expected, rtol=1e-4, atol=1e-6)
    plain = voxelize(Segments(start, end, radius), voxel_size_m=1e-4, subvoxels=4)
    assert plain.look_share is None  # one look: no shares


def grid_of(ijk, mean, shares, shape=(4, 4, 4)):
    n = len(ijk)
    return VoxelGrid(
        origin_m=np.zeros(3),
        voxel_size_m=1.0,
        shape=shape,
        subvoxels=1,
        ijk=np.array(ijk, np.int32),
        sigma_mean=np.array(mean, np.float32),
        sigma_var=np.zeros(n, np.float32),
        volume_fraction=np.zeros(n, np.float32),
        orientation=np.zeros((n, 6), np.float32),
        look_share=None if shares is None else np.array(shares, np.float32),
    )


def test_shares_spread_one_voxel_as_the_weighted_mean_of_their_neighbours():
    grid = grid_of([(1, 1, 1), (1, 3, 1)], [3.0, 1.0], [(1.0, 0.0), (0.0, 1.0)])
    ijk, shares = dilated_shares(grid, 2)
    found = dict(zip(map(tuple, ijk.tolist()), shares.tolist(), strict=True))
    assert found[(1, 1, 1)] == [1.0, 0.0] and found[(1, 3, 1)] == [0.0, 1.0]
    # (1, 2, 1) faces both: 3:1 weights; (0, 1, 1) only the first, (1, 3, 0) only the
    # second; a diagonal neighbour is not written, nor (1, 4, 1) outside the grid
    assert found[(1, 2, 1)] == pytest.approx([0.75, 0.25])
    assert found[(0, 1, 1)] == [1.0, 0.0] and found[(1, 3, 0)] == [0.0, 1.0]
    assert (2, 2, 2) not in found and (1, 4, 1) not in found
    assert len(found) == len(ijk) == 2 + 6 + 6 - 1 - 1  # (1, 4, 1) lies outside
    assert np.all(ijk >= 0) and np.all(ijk < 4)


def test_a_grid_of_one_look_shares_all_with_the_first_and_pads_the_rest():
    ijk, shares = dilated_shares(grid_of([(0, 0, 0)], [2.0], None, (2, 2, 2)), 3)
    assert len(ijk) == 4 and np.all(shares == [1.0, 0.0, 0.0])


def test_looks_mix_in_reflectance_and_pure_voxels_keep_their_own():
    a = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(albedo_of_reflectance(reflectance(a)), a, atol=1e-12)
    assert reflectance(0.0) == 0.0 and reflectance(1.0) == 1.0
    assert np.all(np.diff(reflectance(a)) > 0)
    albedos = np.array([[1.0, 1.0, 1.0], [0.22, 0.29, 0.92]])
    shares = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]])
    mixed, g = voxel_looks(shares, albedos, np.array([-0.2, 0.5]))
    np.testing.assert_allclose(mixed[:2], albedos, atol=1e-12)
    np.testing.assert_allclose(g, [-0.2, 0.5, 0.15])
    # side by side, the 50/50 voxel reflects the mean of the two reflectances - far
    # more than a medium of their mean albedo would (reflectance is convex)
    np.testing.assert_allclose(reflectance(mixed[2]), reflectance(albedos).mean(0))
    assert np.all(mixed[2] > albedos.mean(0))


def test_intimacy_runs_from_side_by_side_to_the_share_averaged_albedo():
    """At intimacy 0 the looks mix side by side, at 1 a voxel takes the share-averaged
    albedo itself (Hapke's intimate mixture); between, its reflectance falls linearly
    from one to the other; a voxel of one look keeps its albedo at every intimacy; an
    intimacy outside [0, 1] is refused by name."""
    albedos = np.array([[1.0, 1.0, 1.0], [0.22, 0.29, 0.92]])
    shares = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5], [0.25, 0.75]])
    anisotropies = np.array([0.0, 0.5])
    side, _ = voxel_looks(shares, albedos, anisotropies, 0.0)
    intimate, _ = voxel_looks(shares, albedos, anisotropies, 1.0)
    np.testing.assert_allclose(intimate, shares @ albedos, atol=1e-12)
    for t in (0.3, 0.7):
        mixed, _ = voxel_looks(shares, albedos, anisotropies, t)
        np.testing.assert_allclose(mixed[:2], albedos, atol=1e-12)
        expected = (1 - t) * reflectance(side) + t * reflectance(intimate)
        np.testing.assert_allclose(reflectance(mixed), expected, atol=1e-12)
    assert np.all(intimate[2:] < side[2:])  # the intimate mixture reflects less
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(InputError, match="intimacy"):
            voxel_looks(shares, albedos, anisotropies, bad)
