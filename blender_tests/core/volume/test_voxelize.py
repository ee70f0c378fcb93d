"""Voxelizer: conservation of projected width and fiber volume, statistics by hand,
orientation, sparsity, bad input; and the poster's experiment on one small yarn."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.textile.yarn import default_yarn, yarn_bundles
from fibercloth_addon.core.volume.transmittance import (
    explicit_transmittance,
    first_hits,
    grid_transmittance,
    void_origins,
)
from fibercloth_addon.core.volume.voxelize import (
    Segments,
    fiber_segments,
    finer_frame,
    subvoxels_for,
    voxelize,
)


def yarn_segments(fiber="silk", length=2e-3, seed=1):
    spec = default_yarn(fiber)
    path = np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]])
    return spec, fiber_segments(yarn_bundles(path, spec, FIBERS[fiber].radius_m, seed=seed))


def test_projected_width_and_fiber_volume_are_conserved():
    """sum(mean) h^3 = sum 2 r L |w x t| and sum(volume fraction) h^3 = sum pi r^2 L,
    for a real yarn, perpendicular and along a direction."""
    _, segs = yarn_segments()
    vec = segs.end - segs.start
    length = np.linalg.norm(vec, axis=1)
    for direction in (None, (0.0, 0.6, 0.8)):
        grid = voxelize(segs, resolution=24, subvoxels=3, direction=direction)
        cell = grid.voxel_size_m**3
        factor = (
            1.0
            if direction is None
            else np.linalg.norm(np.cross(vec / length[:, None], np.array(direction)), axis=1)
        )
        expected = np.sum(2 * segs.radius * length * factor)
        assert grid.sigma_mean.astype(np.float64).sum() * cell == pytest.approx(expected, rel=1e-5)
        assert grid.volume_fraction.astype(np.float64).sum() * cell == pytest.approx(
            np.sum(math.pi * segs.radius**2 * length), rel=1e-5
        )
    assert grid.occupied < np.prod(grid.shape)  # sparse: empty voxels are not stored


def test_a_grid_voxelized_in_chunks_is_the_grid_voxelized_at_once(monkeypatch):
    """A real yarn of three looks cut into pieces a few hundred at a time (sub-voxel
    and voxel sums merged across chunks) gives the grid of one pass: the same voxels
    and, to float32 rounding, the same statistics, orientation and shares."""
    from fibercloth_addon.core.volume import voxelize as module

    _, segs = yarn_segments(length=1e-3)
    segs = Segments(segs.start, segs.end, segs.radius, (np.arange(segs.count) % 3).astype(np.int32))
    whole = voxelize(segs, resolution=12, subvoxels=3, direction=(0.0, 0.6, 0.8))
    monkeypatch.setattr(module, "CHUNK_PIECES", 500)
    assert len(module._piece_chunks(np.full(segs.count, 4), 500)) > 10
    chunked = voxelize(segs, resolution=12, subvoxels=3, direction=(0.0, 0.6, 0.8))
    assert np.array_equal(whole.ijk, chunked.ijk)
    for field in ("sigma_mean", "sigma_var", "volume_fraction", "orientation", "look_share"):
        np.testing.assert_allclose(getattr(chunked, field), getattr(whole, field), rtol=1e-6)


def test_float32_segments_of_float32_fibers_voxelize_as_float64_ones():
    """A garment level's segments keep the bundles' float32 points as they are (half
    the memory): the grid equals the float64 segments' grid to float32 rounding."""
    spec = default_yarn("silk")
    path = np.array([[0.3, 0.2, 0.1], [0.301, 0.2005, 0.1]])  # metres from the origin
    bundles = yarn_bundles(path, spec, FIBERS["silk"].radius_m, seed=4)
    grids = [
        voxelize(fiber_segments(bundles, dtype), resolution=10, subvoxels=3)
        for dtype in (np.float64, np.float32)
    ]
    assert np.array_equal(grids[0].ijk, grids[1].ijk)
    for field in ("sigma_mean", "sigma_var", "volume_fraction", "orientation"):
        np.testing.assert_allclose(getattr(grids[1], field), getattr(grids[0], field), rtol=1e-5)


def test_a_grid_twice_as_fine_over_a_grids_frame_subdivides_its_voxels():
    """Voxelized in ``finer_frame`` of a grid, the same yarn's finer voxels lie in that
    grid's voxels (voxel 2 i + (0, 1) in voxel i), their looks' extinction and fiber
    volume summing to the coarse voxel's, and each look's share to its own extinction."""
    _, segs = yarn_segments(length=1e-3)
    segs = Segments(segs.start, segs.end, segs.radius, (np.arange(segs.count) % 2).astype(np.int32))
    coarse = voxelize(segs, resolution=8, subvoxels=2)
    fine = voxelize(
        segs, voxel_size_m=coarse.voxel_size_m / 2, subvoxels=1, frame=finer_frame(coarse, 2)
    )
    assert fine.shape == tuple(2 * n for n in coarse.shape)
    np.testing.assert_array_equal(fine.origin_m, coarse.origin_m)
    parents = fine.ijk // 2
    keys = np.ravel_multi_index(tuple(parents.T), coarse.shape)
    coarse_keys = np.ravel_multi_index(tuple(coarse.ijk.T), coarse.shape)
    assert np.isin(keys, coarse_keys).all()
    for field, scale in (("sigma_mean", 1 / 8), ("volume_fraction", 1 / 8)):
        summed = np.bincount(
            np.searchsorted(coarse_keys, keys), getattr(fine, field).astype(np.float64) * scale
        )
        np.testing.assert_allclose(summed, getattr(coarse, field), rtol=1e-5)
    width = fine.sigma_mean.astype(np.float64)[:, None] * fine.look_share
    per_look = [np.bincount(np.searchsorted(coarse_keys, keys), width[:, k]) / 8 for k in (0, 1)]
    np.testing.assert_allclose(
        np.stack(per_look, 1) / coarse.sigma_mean[:, None], coarse.look_share, rtol=1e-4, atol=1e-6
    )
    with pytest.raises(InputError, match="frame needs voxel_size_m"):
        voxelize(segs, resolution=8, frame=finer_frame(coarse, 2))


def test_statistics_of_one_segment_by_hand():
    """A segment along x inside sub-voxel (0, 0, 0) of a voxel split 2 x 2 x 2: the
    sub-voxel holds sigma = 2 r L / (h/2)^3, the other seven zero."""
    h, r = 1e-3, 1e-5
    segs = Segments(
        np.array([[0.1e-3, 0.25e-3, 0.25e-3]]),
        np.array([[0.4e-3, 0.25e-3, 0.25e-3]]),
        np.array([r]),
    )
    grid = voxelize(segs, voxel_size_m=h, subvoxels=2, padding_voxels=0)
    # The grid starts r below the segment, so it lies in the first sub-voxel.
    assert grid.occupied == 1
    sigma = 2 * r * 0.3e-3 / (h / 2) ** 3
    assert grid.sigma_mean[0] == pytest.approx(sigma / 8, rel=1e-6)
    assert grid.sigma_var[0] == pytest.approx(sigma**2 / 8 - (sigma / 8) ** 2, rel=1e-6)
    np.testing.assert_allclose(grid.orientation[0], [1, 0, 0, 0, 0, 0], atol=1e-7)
    assert grid.directional_factor((1, 0, 0))[0] == pytest.approx(0.0, abs=1e-6)
    assert grid.directional_factor((0, 1, 1))[0] == pytest.approx(1.0)
    np.testing.assert_allclose(np.abs(grid.mean_direction()[0]), [1, 0, 0], atol=1e-6)
    assert grid.volume_fraction[0] == pytest.approx(math.pi * r * r * 0.3e-3 / h**3, rel=1e-6)


def test_tensor_approximation_matches_exact_direction_for_aligned_fibers():
    """Parallel fibers: s(w) sigma_perp from the tensor equals the exact directional mean."""
    rng = np.random.default_rng(0)
    n = 500
    start = rng.uniform(0, 1e-3, (n, 3))
    t = np.array([0.6, 0.0, 0.8])
    segs = Segments(start, start + 2e-4 * t, np.full(n, 5e-6))
    w = np.array([1.0, 0.0, 0.0])
    approx_mean, approx_var = voxelize(segs, resolution=8).statistics_for(w)
    exact = voxelize(segs, resolution=8, direction=w)
    np.testing.assert_allclose(approx_mean, exact.sigma_mean, rtol=1e-4)
    np.testing.assert_allclose(
        approx_var, exact.sigma_var, rtol=1e-4, atol=1e-3 * exact.sigma_var.max()
    )


def test_subvoxel_scale_and_bad_input():
    assert subvoxels_for(40e-6, 10e-6) == 4
    assert subvoxels_for(5e-6, 10e-6) == 1
    _, segs = yarn_segments(length=0.5e-3)
    with pytest.raises(ValueError, match="exactly one"):
        voxelize(segs)
    with pytest.raises(ValueError, match="subvoxels"):
        voxelize(segs, resolution=8, subvoxels=0)
    with pytest.raises(ValueError, match="voxel_size_m"):
        voxelize(segs, voxel_size_m=float("nan"))
    bad = Segments(segs.start.copy(), segs.end, segs.radius)
    bad.start[3, 1] = np.inf
    with pytest.raises(ValueError, match="segments.start"):
        voxelize(bad, resolution=8)
    with pytest.raises(ValueError, match="direction"):
        voxelize(segs, resolution=8, direction=(0, 0, 0))


def test_gamma_law_beats_beer_lambert_on_a_real_yarn():
    """The poster's experiment at small size: silk yarn, rays from the void inside the
    yarn along y. Mean extinction comes from the geometry only. The gamma law's RMS
    error to the explicit rays is below half of Beer-Lambert's; the difference is far
    above the binomial noise of 1 500 rays (SE <= 0.013)."""
    spec, segs = yarn_segments(length=1.5e-3)
    radius = FIBERS["silk"].radius_m
    h = spec.yarn_radius_m(radius) / 4
    w = (0.0, 1.0, 0.0)
    grid = voxelize(segs, voxel_size_m=h, subvoxels=subvoxels_for(h, 2 * radius), direction=w)
    origins = void_origins(segs, grid, 1500, np.random.default_rng(3))
    d = np.linspace(0.0, 2 * spec.yarn_radius_m(radius), 17)
    truth = explicit_transmittance(first_hits(segs, origins, w, d.max()), d)
    model = grid_transmittance(grid.sigma_mean, grid.sigma_var, grid, origins, w, d)
    rms = {k: float(np.sqrt(np.mean((v - truth) ** 2))) for k, v in model.items()}
    assert rms["gamma"] <= 0.5 * rms["beer_lambert"], rms
    assert rms["beer_lambert"] > 5 * 0.013
