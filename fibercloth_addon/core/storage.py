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
from typing import BinaryIO, Optional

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


def atomic_write(path: "str | os.PathLike", write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write(handle)`` on a temporary file beside ``path`` and move it into
    place when ``write`` returns; on any failure the temporary file is removed and
    ``path`` keeps its previous content. I/O failures raise ``WorkError`` naming the
    file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=".tmp")
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.replace(tmp, path)
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def atomic_write_path(
    path: "str | os.PathLike", write: Callable[[Path], None], suffix: Optional[str] = None
) -> Path:
    """Like ``atomic_write`` for writers that take a file name (VDB, .blend, PNG):
    ``write(tmp)`` writes a temporary path beside ``path`` (with ``suffix``, default
    ``path``'s, so format-by-extension writers work), then it is moved into place."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.stem}-", suffix=suffix or path.suffix
        )
        os.close(fd)
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    tmp = Path(name)
    try:
        write(tmp)
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise WorkError(f"writing {path} produced no file")
        os.replace(tmp, path)
    except OSError as error:
        raise WorkError(f"cannot write {path}: {error.strerror or error}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_json(path: "str | os.PathLike", payload: object) -> Path:
    """Write ``payload`` as strict JSON (NaN and inf refused) atomically."""
    text = json.dumps(payload, indent=1, allow_nan=False) + "\n"
    return atomic_write(path, lambda handle: handle.write(text.encode("utf-8")))
