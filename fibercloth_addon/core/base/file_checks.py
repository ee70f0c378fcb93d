"""Read-backs that say whether a written file is complete (no bpy): a PNG's chunks to
its end chunk, a .blend's header and its last block (or, compressed, its zstd seek
table), a zip's (.npz) members by their CRCs. Blender's writers report "Saved" even when a full
disk cut the file short, so ``storage.atomic_write_path`` runs one of these before
the file replaces anything."""

from __future__ import annotations

import struct
import zipfile
import zlib
from pathlib import Path

from .errors import WorkError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
SEEKABLE_MAGIC = b"\xb1\xea\x92\x8f"  # zstd seekable format: the last 4 bytes
SKIPPABLE_SEEK_TABLE = 0x184D2A5E


def incomplete(path: Path, why: str) -> WorkError:
    """The error for a file that did not read back whole (the writer names the target)."""
    return WorkError(f"incomplete ({why})")


def check_png(path: Path) -> None:
    """Every chunk of the PNG whole (length, CRC) up to IEND, and nothing after it."""
    data = Path(path).read_bytes()
    if not data.startswith(PNG_SIGNATURE):
        raise incomplete(path, "no PNG signature")
    at = len(PNG_SIGNATURE)
    while at + 12 <= len(data):
        length, kind = struct.unpack(">I4s", data[at : at + 8])
        end = at + 12 + length
        if end > len(data):
            raise incomplete(path, f"chunk {kind!r} cut short")
        (crc,) = struct.unpack(">I", data[end - 4 : end])
        if zlib.crc32(data[at + 4 : end - 4]) != crc:
            raise incomplete(path, f"chunk {kind!r} fails its CRC")
        if kind == b"IEND":
            if end != len(data):
                raise incomplete(path, "bytes after IEND")
            return
        at = end
    raise incomplete(path, "no IEND chunk")


def check_blend(path: Path) -> None:
    """A .blend: uncompressed, the BLENDER header and an ENDB block at its end;
    zstd-compressed (Blender's default since 3.0), a seek table whose frames add up to
    the file's length."""
    data = Path(path).read_bytes()
    if data.startswith(ZSTD_MAGIC):
        _check_seek_table(path, data)
    elif not data.startswith(b"BLENDER"):
        raise incomplete(path, "no .blend header")
    else:
        size = _block_header_size(data)
        if len(data) < size + 12 or data[-size : -size + 4] != b"ENDB":
            raise incomplete(path, "no ENDB block at its end")


def _block_header_size(data: bytes) -> int:
    """Bytes of a block header in an uncompressed .blend: 32 in the large format
    ("BLENDER17-01v0500"), else 20 or 24 by the pointer size ('_' 4, '-' 8 bytes)."""
    if data[7:9].isdigit():
        return 32
    return 20 if data[7:8] == b"_" else 24


def _check_seek_table(path: Path, data: bytes) -> None:
    if len(data) < 17 or data[-4:] != SEEKABLE_MAGIC:
        raise incomplete(path, "no zstd seek table at its end")
    frames, descriptor = struct.unpack("<IB", data[-9:-4])
    entry = 12 if descriptor & 0x80 else 8
    table = frames * entry + 9
    start = len(data) - table - 8
    if start < 0:
        raise incomplete(path, "zstd seek table longer than the file")
    magic, size = struct.unpack("<II", data[start : start + 8])
    if magic != SKIPPABLE_SEEK_TABLE or size != table:
        raise incomplete(path, "damaged zstd seek table")
    sizes = struct.unpack_from("<" + "I" * (frames * entry // 4), data, start + 8)
    compressed = sum(sizes[:: entry // 4])
    if compressed != start:
        raise incomplete(path, f"frames of {compressed} bytes in {start}")


def check_zip(path: Path) -> None:
    """A zip (numpy's .npz) whose directory reads and whose members pass their CRCs."""
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as error:
        raise incomplete(path, f"not a readable zip: {error}") from None
    if bad is not None:
        raise incomplete(path, f"member {bad} fails its CRC")
