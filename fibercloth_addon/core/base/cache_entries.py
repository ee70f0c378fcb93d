"""Cache entries that must not be used: the error a reader raises, and the warning and
removal that make the caller rebuild the entry; and a JSON entry read back or made
and written (no bpy)."""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

from . import storage

Value = TypeVar("Value")


class CorruptEntry(Exception):
    """A cache entry that exists but must not be used (unreadable, altered, foreign)."""


def discard_entry(path: Path, reason: str) -> None:
    """Report a cache entry that cannot be used and remove it (it will be rebuilt)."""
    warnings.warn(f"FiberCloth cache: {reason}; rebuilding it", CacheWarning, stacklevel=3)
    try:
        path.unlink()
    except OSError:
        pass


class CacheWarning(UserWarning):
    """A cache entry was corrupt or foreign and is being rebuilt."""


def remembered_json(
    path: Path,
    make: "Callable[[], Value]",
    record: "Callable[[Value], object]",
    restore: "Callable[[object], Value]",
    what: str,
) -> Value:
    """The value of the JSON cache entry at ``path`` (``restore`` of its data), or,
    where there is none or it is unusable - unreadable, a number in it not finite, or
    ``restore`` refusing it - (reported and removed, ``discard_entry``), ``make()``'s,
    written there as ``record`` of it. ``what`` names the entry in the report."""
    if path.is_file():
        try:
            entry = json.loads(path.read_text(encoding="utf-8"))
            if not all(math.isfinite(x) for x in json_numbers(entry)):
                raise ValueError("a number that is not finite")
            return restore(entry)
        except (OSError, ValueError, TypeError, KeyError, AttributeError) as error:
            discard_entry(path, f"{what} {path.name} is unusable ({error})")
    value = make()
    storage.write_json(path, record(value))
    return value


def json_numbers(entry: object) -> Iterator[float]:
    """Every number in a JSON value (dicts and lists walked, strings and nulls skipped)."""
    if isinstance(entry, dict):
        for value in entry.values():
            yield from json_numbers(value)
    elif isinstance(entry, list):
        for value in entry:
            yield from json_numbers(value)
    elif isinstance(entry, (int, float)):
        yield float(entry)
