"""FiberCloth's own OpenVDB writer (core.vdb_format), read back by an independent
reader - Blender's bundled OpenVDB module where the build has one - and by Blender's
volume loader; and by its own reader, exactly."""

from pathlib import Path

import numpy as np
import pytest

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.volume.vdb_format import (
    FloatGrid,
    read_vdb_grid,
    read_vdb_metadata,
    write_vdb_file,
)


def sparse_grids() -> list[FloatGrid]:
    """Voxels scattered over +-5000 (several 4096^3 root children, negative indices)
    and a dense 40^3 corner; metadata of every supported type; a grid sharing those
    voxels with every value 0 (written empty)."""
    rng = np.random.default_rng(0)
    ijk = np.unique(
        np.concatenate([rng.integers(-5000, 5000, (3000, 3)), rng.integers(0, 40, (2000, 3))]),
        axis=0,
    )
    values = rng.uniform(0.1, 5.0, len(ijk)).astype(np.float32)
    meta = {"voxel_size_m": 1.25e-6, "units": "1/m", "subvoxels": 3, "flag": True}
    return [
        FloatGrid("sigma_mean", ijk, values, meta),
        FloatGrid("few", ijk[:7], values[:7], {}),
        FloatGrid("zero", ijk, np.zeros_like(values), {}),
    ]


def sorted_voxels(ijk, values):
    order = np.lexsort(np.asarray(ijk).T[::-1])
    return np.asarray(ijk)[order], np.asarray(values)[order]


def test_own_reader_reads_back_every_voxel_and_value(tmp_path):
    path = write_vdb_file(tmp_path / "grids.vdb", sparse_grids())
    for grid in sparse_grids():
        back = read_vdb_grid(path, grid.name)
        active = grid.values != 0
        for got, want in zip(
            sorted_voxels(back.ijk, back.values),
            sorted_voxels(grid.ijk[active], grid.values[active]),
            strict=True,
        ):
            np.testing.assert_array_equal(got, want)
        assert back.metadata == {"class": "fog volume", "name": grid.name, **grid.metadata}
    meta = read_vdb_metadata(path)
    assert meta["sigma_mean"]["voxel_size_m"] == 1.25e-6  # a double, exactly
    with pytest.raises(InputError, match="no grid named"):
        read_vdb_grid(path, "absent")
    (tmp_path / "short.vdb").write_bytes(path.read_bytes()[:200])
    with pytest.raises(InputError, match="truncated"):
        read_vdb_metadata(tmp_path / "short.vdb")


def test_own_reader_reads_the_dense_leaves_of_earlier_files():
    """support/dense_leaves.vdb, written by this writer before leaves kept only their
    active values (every leaf's 512 values zipped, grid compression ZIP alone; 200
    voxels of seed 0 in [0, 40)^3): a VDB cached by that version reads back exactly."""
    rng = np.random.default_rng(0)
    ijk = np.unique(rng.integers(0, 40, (200, 3)), axis=0)
    values = rng.uniform(0.1, 5.0, len(ijk)).astype(np.float32)
    back = read_vdb_grid(Path(__file__).parents[1] / "support" / "dense_leaves.vdb", "sigma_mean")
    for got, want in zip(
        sorted_voxels(back.ijk, back.values), sorted_voxels(ijk, values), strict=True
    ):
        np.testing.assert_array_equal(got, want)


def test_blenders_openvdb_reads_the_same_voxels(blender, tmp_path):
    """The library's reader (an independent implementation of the format) finds every
    voxel active with its value, the metadata at its type, the fog-volume class."""
    from fibercloth_addon.blender.osl import expose_bundled_modules

    expose_bundled_modules()
    openvdb = pytest.importorskip("openvdb", reason="this Blender build bundles no OpenVDB module")
    path = write_vdb_file(tmp_path / "grids.vdb", sparse_grids())
    for grid in sparse_grids():
        vdb = openvdb.read(str(path), grid.name)
        assert vdb.activeVoxelCount() == np.count_nonzero(grid.values)
        assert vdb.gridClass == openvdb.GridClass.FOG_VOLUME
        accessor = vdb.getConstAccessor()
        got = [accessor.getValue(tuple(int(c) for c in p)) for p in grid.ijk]
        np.testing.assert_array_equal(np.array(got, np.float32), grid.values)
        for key, value in grid.metadata.items():
            assert vdb[key] == value


def test_blenders_volume_loader_reads_the_grids(blender, tmp_path):
    bpy = blender
    path = write_vdb_file(tmp_path / "grids.vdb", sparse_grids())
    volume = bpy.data.volumes.new("check")
    volume.filepath = str(path)
    assert volume.grids.load()
    assert sorted(g.name for g in volume.grids) == ["few", "sigma_mean", "zero"]
    assert {g.data_type for g in volume.grids} == {"FLOAT"}
