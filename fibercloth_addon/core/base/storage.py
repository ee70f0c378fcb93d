"""Files the core writes: atomic replacement, content keys and the cache folder (no bpy).

Every output is written to a temporary name in its target folder, checked (its size,
and a read-back of its structure where a check is given: ``file_checks``) and renamed
into place only when complete (``os.replace`` is atomic on one file system), so a full
disk, a crash or an error leaves the previous file byte-identical and no partial file
behind. Temporary files still open are listed (``live_temporaries``) so a signal
handler can remove them before the process ends.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO, Optional

from .errors import InputError, WorkError

CACHE_ENV = "FIBERCLOTH_CACHE"
CHECKSUM_SUFFIX = ".sha256"  # a checksum file beside the file it describes
HASH_BLOCK = 1 << 20  # bytes read at a time when hashing a file

_LIVE_TEMPORARIES: set[Path] = set()
_ENDING = False  # the process ends on a signal: no temporary replaces its file any more


def content_key(payload: object, length: int = 32) -> str:
    """Hex SHA-256 (first ``length`` digits) of ``payload`` as canonical JSON."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:length]


def cache_dir(folder: "str | os.PathLike | None" = None) -> Path:
    """The cache folder: ``folder`` when given (the add-on passes its preference),
    else $FIBERCLOTH_CACHE (command line, tests), else ~/.cache/fibercloth.

    A path that exists and is not a folder is refused now, before any work."""
    chosen = Path(folder or os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "fibercloth")
    if chosen.exists() and not chosen.is_dir():
        raise InputError(f"cache folder {chosen} is a file, not a folder")
    return chosen


def current_umask() -> int:
    """The process's file-creation mask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_path(
    path: "str | os.PathLike",
    write: Callable[[Path], None],
    check: Optional[Callable[[Path], None]] = None,
    checksum: bool = False,
) -> Path:
    """Call ``write(tmp)`` with a temporary file name beside ``path`` (same suffix, so
    format-by-extension writers such as VDB, .blend and PNG work) and move the file
    into place once ``write`` returns, the file is on disk (flushed) and non-empty and
    ``check(tmp)`` (a read-back raising ``WorkError``) accepts it; on any failure the
    temporary file is removed and ``path`` keeps its previous content. The file gets
    the mode a plain ``open`` would (0666 less the umask), so other users of a farm can
    read it. With ``checksum`` a SHA-256 of its bytes is written beside it
    (``checksum_path``; read by ``matches_checksum``). I/O failures raise
    ``WorkError`` naming the file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
        os.close(fd)
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    tmp = Path(name)
    _LIVE_TEMPORARIES.add(tmp)
    try:
        write(tmp)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise WorkError(f"writing {path} produced no file")
        _flush_to_disk(tmp)
        if check is not None:
            try:
                check(tmp)
            except WorkError as error:
                raise WorkError(
                    f"cannot write {path}: the file written is {error}; the disk may be "
                    "full (the previous file is kept)"
                ) from None
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp's 0600 would lock out a farm
        digest = file_sha256(tmp) if checksum else None
        if _ENDING:  # a signal's watcher is removing the temporaries: keep the old file
            raise WorkError(f"not writing {path}: the process is ending")
        os.replace(tmp, path)
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    finally:
        _remove_with_writer_temporaries(tmp)
        _LIVE_TEMPORARIES.discard(tmp)
    if digest is not None:
        text = f"{digest}  {path.name}\n"
        atomic_write_path(checksum_path(path), lambda tmp: tmp.write_text(text))
    return path


def _flush_to_disk(path: Path) -> None:
    """fsync ``path``: a full disk some file systems report only when data reaches it."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def live_temporaries() -> list[Path]:
    """Temporary files ``atomic_write_path`` is writing now (removed by a signal handler
    that ends the process before their writers return)."""
    return sorted(_LIVE_TEMPORARIES)


def remove_live_temporaries() -> None:
    """Remove every temporary file still being written (the process is about to end),
    and move none into place from now on."""
    global _ENDING
    _ENDING = True
    for tmp in live_temporaries():
        _remove_with_writer_temporaries(tmp)


# Blender writes a .blend to "<name>@" and renames it: a signal in between leaves it.
WRITER_TEMPORARY_SUFFIXES = ("@",)


def _remove_with_writer_temporaries(tmp: Path) -> None:
    """Remove ``tmp`` and what its writer may have beside it (``<tmp>@``), if there."""
    for path in (tmp, *(tmp.with_name(tmp.name + s) for s in WRITER_TEMPORARY_SUFFIXES)):
        try:
            path.unlink()
        except OSError:
            pass  # not there, or best effort: the process is ending or already failing


def checksum_path(path: "str | os.PathLike") -> Path:
    """Where the SHA-256 of ``path`` is kept: ``<path>.sha256`` beside it."""
    path = Path(path)
    return path.with_name(path.name + CHECKSUM_SUFFIX)


def file_sha256(path: "str | os.PathLike") -> str:
    """Hex SHA-256 of a file's bytes, read ``HASH_BLOCK`` bytes at a time."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(HASH_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()


def matches_checksum(path: "str | os.PathLike") -> Optional[bool]:
    """Whether ``path``'s bytes match the checksum written beside it: True or False,
    None when there is no readable checksum file."""
    try:
        recorded = checksum_path(path).read_text().split()[0]
    except (OSError, IndexError, UnicodeDecodeError):
        return None
    return file_sha256(path) == recorded


def atomic_write(
    path: "str | os.PathLike",
    write: Callable[[BinaryIO], None],
    check: Optional[Callable[[Path], None]] = None,
) -> Path:
    """``atomic_write_path`` for writers that take an open binary handle."""

    def to_file(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            write(handle)

    return atomic_write_path(path, to_file, check)


def write_json(path: "str | os.PathLike", payload: object) -> Path:
    """Write ``payload`` as strict JSON (NaN and inf refused) atomically."""
    text = json.dumps(payload, indent=1, allow_nan=False) + "\n"
    return atomic_write(path, lambda handle: handle.write(text.encode("utf-8")), check_json)


def check_json(path: Path) -> None:
    """Refuse (``WorkError``) a JSON file that does not read back."""
    try:
        json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as error:
        raise WorkError(f"incomplete (not JSON: {error})") from None
