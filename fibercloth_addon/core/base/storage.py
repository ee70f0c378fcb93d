"""Files the core writes: atomic replacement, content keys and the cache folder (no bpy).

Every output is written to a temporary name in its target folder and renamed into
place only when complete (``os.replace`` is atomic on one file system), so a crash or
an error leaves the previous file untouched and no partial file behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from .errors import InputError, WorkError

CACHE_ENV = "FIBERCLOTH_CACHE"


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


def atomic_write_path(path: "str | os.PathLike", write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` with a temporary file name beside ``path`` (same suffix, so
    format-by-extension writers such as VDB, .blend and PNG work) and move the file
    into place once ``write`` returns and has written something; on any failure the
    temporary file is removed and ``path`` keeps its previous content. The file gets
    the mode a plain ``open`` would (0666 less the umask), so other users of a farm can
    read it. I/O failures raise ``WorkError`` naming the file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
        os.close(fd)
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    tmp = Path(name)
    try:
        write(tmp)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise WorkError(f"writing {path} produced no file")
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp's 0600 would lock out a farm
        os.replace(tmp, path)
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write(path: "str | os.PathLike", write: Callable[[BinaryIO], None]) -> Path:
    """``atomic_write_path`` for writers that take an open binary handle."""

    def to_file(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            write(handle)

    return atomic_write_path(path, to_file)


def write_json(path: "str | os.PathLike", payload: object) -> Path:
    """Write ``payload`` as strict JSON (NaN and inf refused) atomically."""
    text = json.dumps(payload, indent=1, allow_nan=False) + "\n"
    return atomic_write(path, lambda handle: handle.write(text.encode("utf-8")))
