"""Verified writes: a file replaces the old one only when it reads back whole (a PNG's
chunks, a .blend's end, a zip's CRCs, a VDB's grids), checksums catch a damaged VDB,
and a signal handler can remove what is still being written."""

import struct
import zlib

import numpy as np
import pytest

from fibercloth_addon.core.base import storage
from fibercloth_addon.core.base.errors import WorkError
from fibercloth_addon.core.base.file_checks import check_blend, check_png, check_zip
from fibercloth_addon.core.volume.vdb_format import FloatGrid, check_vdb_file, write_vdb_file


def png_bytes(width: int = 16, height: int = 4) -> bytes:
    """A real grey PNG, made with zlib (an independent writer)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    rows = b"".join(b"\x00" + bytes(range(width)) for _ in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows))
        + chunk(b"IEND", b"")
    )


def seekable_blend_bytes(frames: list[bytes]) -> bytes:
    """A zstd seekable-format file as Blender writes compressed .blend files: frames,
    then a skippable frame holding each frame's sizes, its count and the magic."""
    entries = b"".join(struct.pack("<II", len(f), 4 * len(f)) for f in frames)
    footer = struct.pack("<IB", len(frames), 0) + b"\xb1\xea\x92\x8f"
    table = entries + footer
    return b"".join(frames) + struct.pack("<II", 0x184D2A5E, len(table)) + table


BLEND_FRAMES = [b"\x28\xb5\x2f\xfd" + bytes(60), bytes(40), bytes(25)]
UNCOMPRESSED_BLEND = b"BLENDER-v402" + bytes(500) + b"ENDB" + bytes(20)


def cut_points(size: int) -> list[int]:
    """Every length from 1 to size - 1 for small files, else 64 spread over it."""
    return list(range(1, size)) if size < 400 else list(np.linspace(1, size - 1, 64, dtype=int))


@pytest.mark.parametrize(
    "check, data",
    [
        (check_png, png_bytes()),
        (check_blend, seekable_blend_bytes(BLEND_FRAMES)),
        (check_blend, UNCOMPRESSED_BLEND),
    ],
    ids=["png", "blend zstd", "blend plain"],
)
def test_whole_files_pass_and_every_cut_one_fails(tmp_path, check, data):
    path = tmp_path / "file"
    path.write_bytes(data)
    check(path)
    for length in cut_points(len(data)):
        path.write_bytes(data[:length])
        with pytest.raises(WorkError, match="incomplete"):
            check(path)


def test_a_png_with_a_flipped_byte_or_bytes_after_its_end_fails(tmp_path):
    data = bytearray(png_bytes())
    path = tmp_path / "x.png"
    path.write_bytes(bytes(data) + b"junk")
    with pytest.raises(WorkError, match="after IEND"):
        check_png(path)
    data[40] ^= 0xFF  # inside IDAT
    path.write_bytes(bytes(data))
    with pytest.raises(WorkError, match="CRC"):
        check_png(path)


def test_a_cut_npz_fails_its_zip_check(tmp_path):
    path = tmp_path / "t.npz"
    np.savez_compressed(path, a=np.arange(5000.0))
    check_zip(path)
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(WorkError, match="incomplete"):
        check_zip(path)


def small_vdb(path):
    ijk = np.array([[i, j, 0] for i in range(20) for j in range(20)], dtype=np.int32)
    values = np.linspace(1.0, 2.0, len(ijk), dtype=np.float32)
    return write_vdb_file(path, [FloatGrid("sigma_mean", ijk, values, {"units": "1/m"})])


def test_vdb_files_carry_a_checksum_that_catches_a_cut_end(tmp_path):
    """A VDB cut short by 300 bytes still has readable headers; its grid end and its
    checksum both say it is damaged."""
    path = small_vdb(tmp_path / "v.vdb")
    check_vdb_file(path)
    assert storage.matches_checksum(path) is True
    path.write_bytes(path.read_bytes()[:-300])
    with pytest.raises(WorkError, match="incomplete"):
        check_vdb_file(path)
    assert storage.matches_checksum(path) is False
    storage.checksum_path(path).unlink()
    assert storage.matches_checksum(path) is None


def test_a_write_that_does_not_read_back_leaves_the_old_file_byte_identical(tmp_path):
    """The writer 'succeeds' but the disk cut the file: the check refuses it, the old
    file is untouched and nothing else is left in the folder."""
    target = tmp_path / "frame.png"
    old = png_bytes(8, 8)
    target.write_bytes(old)
    with pytest.raises(WorkError, match="frame.png.*incomplete.*previous file is kept"):
        storage.atomic_write_path(target, lambda tmp: tmp.write_bytes(png_bytes()[:50]), check_png)
    assert target.read_bytes() == old
    assert [p.name for p in tmp_path.iterdir()] == ["frame.png"]


def test_temporaries_being_written_are_listed_and_can_be_removed(tmp_path, monkeypatch):
    """What a signal handler sees while a write is under way, and what it leaves: none
    of it, nor the writer's own temporary beside it (Blender's ``<name>@``) - and a
    writer that finishes after the handler removed its file (Blender renaming
    ``<name>@`` onto it) does not get it moved into place."""
    monkeypatch.setattr(storage, "_ENDING", False)  # restored after: the process goes on
    seen = []

    def write(tmp):
        tmp.write_bytes(b"partial")
        tmp.with_name(tmp.name + "@").write_bytes(b"Blender's half-written file")
        seen.extend(storage.live_temporaries())
        storage.remove_live_temporaries()  # as the handler would, the process ending
        tmp.write_bytes(b"the writer's rename, after the handler")

    with pytest.raises(WorkError, match="ending"):
        storage.atomic_write_path(tmp_path / "scene.blend", write)
    assert len(seen) == 1 and seen[0].parent == tmp_path and seen[0].name.startswith(".scene-")
    assert storage.live_temporaries() == [] and list(tmp_path.iterdir()) == []
