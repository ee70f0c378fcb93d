"""OpenVDB files of float grids, written and read without the OpenVDB library (no bpy).

Blender 4.4+ bundles the ``openvdb`` Python module (before that ``pyopenvdb``), but
the ``bpy`` 4.2 wheel ships neither, while its Cycles still loads .vdb files. This
module writes what FiberCloth needs - sparse ``Tree_float_5_4_3`` fog-volume grids in
index space with metadata - in the OpenVDB file format (version 224, zip-compressed),
and reads back the metadata and the voxels of such files.

The layout follows the format as the OpenVDB library writes it (io/Archive.cc,
tree/RootNode.h, InternalNode.h, LeafNode.h, io/Compression.h): a header (magic,
file and library versions, a has-offsets flag, a 36-character UUID), file metadata,
the grid count, then per grid a descriptor (unique name, type, instance parent, the
grid, block and end offsets), the compression flags, the grid's metadata, its
transform (a unit ``UniformScaleMap``), the topology (one buffer; the root's
background, tile and child counts, each 4096^3 internal node's child and value masks
and tile values, each 128^3 node's, each 8^3 leaf's value mask) and the leaf buffers
(mask, then 512 values), depth first in coordinate order. Every value array is
preceded by its per-node flag byte (6: all values stored, no mask compression) and
zipped on its own (zlib; an int64 byte count, negative where the raw bytes are kept
because zlib would not make them smaller).
"""

from __future__ import annotations

import functools
import os
import struct
import uuid
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.errors import InputError, WorkError
from ..base.storage import atomic_write_path
from ..base.threads import thread_map

MAGIC = 0x56444220
FILE_VERSION = 224
LIBRARY_VERSION = (11, 0)
GRID_TYPE = "Tree_float_5_4_3"
NO_MASK_OR_INACTIVE_VALS = 0  # a node's inactive values are all the background (0)
NO_MASK_AND_ALL_VALS = 6
COMPRESS_ZIP = 1
# Leaves store only their active values (OpenVDB's mask compression): an inactive
# voxel is the background 0, as every voxel this writer leaves out is.
COMPRESS_ACTIVE_MASK = 2
COMPRESSION = COMPRESS_ZIP | COMPRESS_ACTIVE_MASK
LOG2 = (5, 4, 3)  # root children (4096^3), internal (128^3), leaves (8^3)
SHIFTS = (12, 7, 3)  # log2 of each level's node width in voxels


@dataclass(frozen=True)
class FloatGrid:
    """One sparse float grid: ``ijk`` (n, 3) int voxel indices, ``values`` (n,) float32
    (0 is the background: zero voxels are inactive), ``name`` and ``metadata`` (str,
    int, float or bool values)."""

    name: str
    ijk: np.ndarray
    values: np.ndarray
    metadata: dict


def _string(text: str) -> bytes:
    data = text.encode("utf-8")
    return struct.pack("<I", len(data)) + data


# Metadata type names of the format and their binary layout (strings are their bytes).
META_FORMATS = {"bool": "<?", "int32": "<i", "int64": "<q", "float": "<f", "double": "<d"}


def _meta_value(value) -> tuple[str, bytes]:
    if isinstance(value, bool):
        return "bool", struct.pack(META_FORMATS["bool"], value)
    if isinstance(value, (int, np.integer)):
        return "int64", struct.pack(META_FORMATS["int64"], int(value))
    if isinstance(value, (float, np.floating)):
        return "double", struct.pack(META_FORMATS["double"], float(value))
    if isinstance(value, str):
        return "string", value.encode("utf-8")
    raise InputError(f"VDB metadata: {type(value).__name__} values are not supported")


def _meta_map(metadata: dict) -> bytes:
    out = [struct.pack("<I", len(metadata))]
    for name in sorted(metadata):
        kind, data = _meta_value(metadata[name])
        out += [_string(name), _string(kind), struct.pack("<I", len(data)), data]
    return b"".join(out)


def _unit_transform() -> bytes:
    """``UniformScaleMap`` of scale 1: scale, voxel size, inverse scale, inverse
    square, inverse twice scale (Vec3d each)."""
    vectors = [(1.0,) * 3, (1.0,) * 3, (1.0,) * 3, (1.0,) * 3, (0.5,) * 3]
    return _string("UniformScaleMap") + b"".join(struct.pack("<3d", *v) for v in vectors)


def _offsets(local: np.ndarray, log2: int) -> np.ndarray:
    """Bit index in a node of 2^log2 children per axis: x major, z fastest."""
    return (local[:, 0] << (2 * log2)) | (local[:, 1] << log2) | local[:, 2]


# zlib's fastest level: a designed scarf's 12 grids (21 MB) wrote in 2.30 s at the
# default level 6, in 1.62 s at 1 for 9 % more bytes (float data compresses little more).
ZLIB_LEVEL = 1


def _values(values: np.ndarray, flag: int = NO_MASK_AND_ALL_VALS) -> bytes:
    """A node's value array: its ``flag`` byte (every value, or with
    ``NO_MASK_OR_INACTIVE_VALS`` the active ones only), then zlib's bytes (or the raw
    ones)."""
    raw = np.ascontiguousarray(values, dtype="<f4").tobytes()
    zipped = zlib.compress(raw, ZLIB_LEVEL)
    if len(zipped) < len(raw):
        return bytes([flag]) + struct.pack("<q", len(zipped)) + zipped
    return bytes([flag]) + struct.pack("<q", -len(raw)) + raw


def _mask(bits: np.ndarray, size: int) -> bytes:
    """A node mask of ``size`` bits as little-endian uint64 words."""
    mask = np.zeros(size, dtype=bool)
    mask[bits] = True
    return np.packbits(mask.reshape(-1, 8), axis=1, bitorder="little").tobytes()


def _node_starts(keys: np.ndarray) -> np.ndarray:
    """Row indices where a run of equal node keys (rows of a sorted (n, 3)) begins."""
    if not len(keys):
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.r_[True, np.any(keys[1:] != keys[:-1], axis=1)])


def _internal(children: np.ndarray, log2: int) -> list[bytes]:
    """An internal node's topology: child mask, (empty) value mask, zero tile values."""
    size = (1 << log2) ** 3
    local = _offsets(children & ((1 << log2) - 1), log2)
    return [_mask(local, size), _mask([], size), _zero_values(size)]


@functools.cache
def _zero_values(size: int) -> bytes:
    """``_values`` of ``size`` zeros (every internal node's tile values)."""
    return _values(np.zeros(size))


def _leaves(ijk: np.ndarray, values: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, list]:
    """Value masks (L, 64) uint8 and value buffers (the active values alone, in voxel
    order: ``_depth_first`` sorts a leaf's voxels by their offset in it) of the 8^3
    leaves beginning at rows ``starts`` of the sorted voxels."""
    first = np.zeros(len(ijk), dtype=bool)
    first[starts] = True
    leaf = np.cumsum(first) - 1
    active = np.zeros((len(starts), 512), bool)
    active[leaf, _offsets(ijk & 7, 3)] = True
    masks = np.packbits(active.reshape(-1, 64, 8), axis=2, bitorder="little").reshape(-1, 64)
    ends = np.r_[starts[1:], len(ijk)][: len(starts)]  # none for a grid of no voxels
    return masks, [
        _values(values[a:b], NO_MASK_OR_INACTIVE_VALS) for a, b in zip(starts, ends, strict=True)
    ]


def _depth_first(ijk: np.ndarray) -> np.ndarray:
    """The order of voxels (n, 3) int64 in a tree's depth-first coordinate order: by
    root child, internal child, leaf, voxel."""
    keys = [ijk >> s for s in SHIFTS]
    return np.lexsort(
        [
            _offsets(ijk & 7, 3),
            _offsets(keys[2] & 15, 4),
            _offsets(keys[1] & 31, 5),
            keys[0][:, 2],
            keys[0][:, 1],
            keys[0][:, 0],
        ]
    )


def _voxels(grid: FloatGrid) -> np.ndarray:
    """A grid's voxel indices as (n, 3) int64, refused unless they fit in int32."""
    ijk = np.asarray(grid.ijk, dtype=np.int64).reshape(-1, 3)
    if np.any(np.abs(ijk) >= 2**31 - 4096):
        raise InputError("VDB voxel indices must fit in int32")
    return ijk


def _tree(grid: FloatGrid, ordered: tuple[np.ndarray, np.ndarray]) -> tuple[bytes, bytes]:
    """(topology, leaf buffers) of a grid's non-zero voxels; ``ordered``: its voxels in
    their ``_depth_first`` order and that order."""
    ijk, rank = ordered
    values = np.asarray(grid.values, dtype=np.float32).ravel()[rank]
    keep = values != 0.0
    ijk, values = ijk[keep], values[keep]
    keys = [ijk >> s for s in SHIFTS]
    leaf_rows = _node_starts(keys[2])
    masks, leaf_values = _leaves(ijk, values, leaf_rows)
    leaf_keys = keys[2][leaf_rows]
    mid_of_leaf = np.r_[_node_starts(leaf_keys >> 4), len(leaf_rows)]
    mid_keys = (leaf_keys >> 4)[mid_of_leaf[:-1]]
    root_of_mid = np.r_[_node_starts(mid_keys >> 5), len(mid_keys)]
    topology = [struct.pack("<i", 1), struct.pack("<f", 0.0)]
    topology.append(struct.pack("<II", 0, len(root_of_mid) - 1))
    for a, b in zip(root_of_mid[:-1], root_of_mid[1:], strict=True):
        topology.append(struct.pack("<3i", *(int(c) << 12 for c in mid_keys[a] >> 5)))
        topology += _internal(mid_keys[a:b], 5)
        for m in range(a, b):
            c, d = mid_of_leaf[m], mid_of_leaf[m + 1]
            topology += _internal(leaf_keys[c:d], 4)
            topology.append(masks[c:d].tobytes())
    buffers = [
        part
        for mask, data in zip(masks, leaf_values, strict=True)
        for part in (mask.tobytes(), data)
    ]
    return b"".join(topology), b"".join(buffers)


def write_vdb_file(path: "str | os.PathLike", grids: Sequence[FloatGrid]) -> Path:
    """Write ``grids`` to an OpenVDB file at ``path`` (atomically)."""
    header = struct.pack("<qIII", MAGIC, FILE_VERSION, *LIBRARY_VERSION) + b"\x01"
    header += str(uuid.uuid4()).encode("ascii") + _meta_map({})
    header += struct.pack("<i", len(grids))

    # The grids of one volume share their voxels: sorted once, (sorted voxels, order).
    ordered: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for grid in grids:
        if id(grid.ijk) not in ordered:
            ijk = _voxels(grid)
            rank = _depth_first(ijk)
            ordered[id(grid.ijk)] = (ijk[rank], rank)
    # zlib and numpy's copies release the GIL: the trees are made in threads (the same
    # bytes as one at a time).
    trees = thread_map(lambda grid: _tree(grid, ordered[id(grid.ijk)]), grids)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            handle.write(header)
            for grid, (topology, buffers) in zip(grids, trees, strict=True):
                handle.write(_string(grid.name) + _string(GRID_TYPE) + _string(""))
                offsets_at = handle.tell()
                handle.write(struct.pack("<3q", 0, 0, 0))
                grid_pos = handle.tell()
                meta = {"class": "fog volume", "name": grid.name, **grid.metadata}
                handle.write(struct.pack("<I", COMPRESSION) + _meta_map(meta) + _unit_transform())
                handle.write(topology)
                block_pos = handle.tell()
                handle.write(buffers)
                end_pos = handle.tell()
                handle.seek(offsets_at)
                handle.write(struct.pack("<3q", grid_pos, block_pos, end_pos))
                handle.seek(end_pos)

    return atomic_write_path(path, write, check_vdb_file, checksum=True)


def check_vdb_file(path: "str | os.PathLike") -> None:
    """Refuse (``WorkError``) a VDB file whose grids do not end where the file does
    (cut short by a full disk, or with bytes after them)."""
    try:
        with open(path, "rb") as handle:
            descriptors = _descriptors(_Reader(handle, Path(path).name))
    except (InputError, struct.error, ValueError) as error:
        raise WorkError(f"incomplete (not a readable VDB: {error})") from None
    end = descriptors[-1][-1] if descriptors else -1
    if end != os.path.getsize(path):
        raise WorkError(f"incomplete (its grids end at byte {end} of {os.path.getsize(path)})")


class _Reader:
    """Sequential reads from an open VDB file (only what is asked for is read)."""

    def __init__(self, handle, name: str) -> None:
        self.handle, self.name = handle, name

    def seek(self, position: int) -> None:
        self.handle.seek(position)

    def take(self, fmt: str):
        values = struct.unpack(fmt, self.bytes(struct.calcsize(fmt)))
        return values if len(values) > 1 else values[0]

    def bytes(self, size: int) -> bytes:
        out = self.handle.read(size) if size >= 0 else b""
        if size < 0 or len(out) != size:
            raise InputError(f"{self.name}: truncated VDB file")
        return out

    def values(self, count: int) -> np.ndarray:
        """A zipped value array (flag byte, int64 size, bytes) of all ``count`` floats."""
        self._flag(NO_MASK_AND_ALL_VALS)
        return self._stored(count)

    def active_values(self, active: np.ndarray) -> np.ndarray:
        """A leaf's values at its ``active`` offsets: stored alone (flag
        ``NO_MASK_OR_INACTIVE_VALS``, this writer's) or among all 512 (earlier files')."""
        if self._flag(NO_MASK_OR_INACTIVE_VALS, NO_MASK_AND_ALL_VALS) == NO_MASK_OR_INACTIVE_VALS:
            return self._stored(len(active))
        return self._stored(512)[active]

    def _flag(self, *known: int) -> int:
        """A value array's flag byte, refused unless one of ``known``."""
        flag = self.take("<B")
        if flag not in known:
            raise InputError(f"{self.name}: a value array of flag {flag} is not supported")
        return flag

    def _stored(self, count: int) -> np.ndarray:
        """The ``count`` floats after a value array's flag (int64 size, zlib's or raw
        bytes)."""
        size = self.take("<q")
        raw = self.bytes(-size) if size < 0 else zlib.decompress(self.bytes(size))
        if len(raw) != 4 * count:
            raise InputError(f"{self.name}: a value array holds {len(raw)} bytes")
        return np.frombuffer(raw, dtype="<f4")

    def string(self) -> str:
        return self.bytes(self.take("<I")).decode("utf-8")

    def meta_map(self) -> dict:
        out = {}
        for _ in range(self.take("<I")):
            name, kind = self.string(), self.string()
            raw = self.bytes(self.take("<I"))
            if kind == "string":
                out[name] = raw.decode("utf-8")
            elif kind in META_FORMATS:
                if len(raw) != struct.calcsize(META_FORMATS[kind]):
                    raise InputError(f"{self.name}: metadata {name!r} is not a {kind}")
                out[name] = struct.unpack(META_FORMATS[kind], raw)[0]
            else:
                out[name] = raw
        return out


def _descriptors(reader: _Reader) -> list[tuple[str, str, int, int, int]]:
    """The file's grid descriptors (name, type, grid, block, end offsets)."""
    name = reader.name
    if reader.take("<q") != MAGIC:
        raise InputError(f"{name}: not an OpenVDB file")
    version = reader.take("<I")
    reader.take("<II")
    if reader.take("<b") != 1 or version < 222:
        raise InputError(f"{name}: VDB file version {version} without grid offsets")
    reader.bytes(36)
    reader.meta_map()
    descriptors = []
    for _ in range(reader.take("<i")):
        grid_name, grid_type, _parent = reader.string(), reader.string(), reader.string()
        positions = reader.take("<3q")
        descriptors.append((grid_name, grid_type, *positions))
        reader.seek(positions[2])
    return descriptors


def read_vdb_metadata(path: "str | os.PathLike") -> dict[str, dict]:
    """Each grid's metadata by grid name (any OpenVDB file with grid offsets)."""
    with open(path, "rb") as handle:
        reader = _Reader(handle, Path(path).name)
        out = {}
        for grid_name, _type, grid_pos, _block, _end in _descriptors(reader):
            reader.seek(grid_pos)
            reader.take("<I")
            out[grid_name.split("\x1e")[0]] = reader.meta_map()
    return out


def read_vdb_grid(path: "str | os.PathLike", name: str) -> FloatGrid:
    """The voxels of the float grid ``name`` written by ``write_vdb_file``
    (zipped ``Tree_float_5_4_3``, no tiles; its leaves' values all, or the active
    ones alone, as this writer's earlier versions and this one write them)."""
    with open(path, "rb") as handle:
        return _read_grid(_Reader(handle, Path(path).name), name)


def _read_grid(reader: _Reader, name: str) -> FloatGrid:
    descriptors = _descriptors(reader)
    found = [d for d in descriptors if d[0].split("\x1e")[0] == name]
    if not found:
        raise InputError(f"{reader.name}: no grid named {name!r}")
    _, grid_type, grid_pos, block_pos, _ = found[0]
    reader.seek(grid_pos)
    if grid_type != GRID_TYPE or reader.take("<I") not in (COMPRESS_ZIP, COMPRESSION):
        raise InputError(f"{reader.name}: grid {name!r} is not a zipped float grid")
    metadata = reader.meta_map()
    reader.string()
    reader.bytes(15 * 8)  # the unit map
    reader.take("<i")
    reader.take("<f")
    tiles, children = reader.take("<II")
    if tiles:
        raise InputError(f"{reader.name}: root tiles are not supported")
    leaf_origins = []
    for _ in range(children):
        origin = np.array(reader.take("<3i"))
        child_mask = _bits(reader.bytes(32**3 // 8))
        reader.bytes(32**3 // 8)
        reader.values(32**3)
        for mid in child_mask:
            mid_origin = origin + _unpack(mid, 5) * 128
            leaf_mask = _bits(reader.bytes(16**3 // 8))
            reader.bytes(16**3 // 8)
            reader.values(16**3)
            for leaf in leaf_mask:
                reader.bytes(64)
                leaf_origins.append(mid_origin + _unpack(leaf, 4) * 8)
    reader.seek(block_pos)
    ijk, values = [np.zeros((0, 3), np.int64)], [np.zeros(0, np.float32)]
    for origin in leaf_origins:
        bits = _bits(reader.bytes(64))
        values.append(reader.active_values(bits))
        ijk.append(origin + _unpack(bits, 3))
    return FloatGrid(name, np.concatenate(ijk).astype(np.int64), np.concatenate(values), metadata)


def _bits(mask: bytes) -> np.ndarray:
    return np.flatnonzero(np.unpackbits(np.frombuffer(mask, np.uint8), bitorder="little"))


def _unpack(offset, log2: int) -> np.ndarray:
    """Node-local (x, y, z) of bit offsets (the inverse of ``_offsets``): (3,) for one,
    (n, 3) for an array."""
    size = 1 << log2
    return np.stack(
        [offset >> (2 * log2), (offset >> log2) & (size - 1), offset & (size - 1)], axis=-1
    )
