"""Input checks shared by the core records: every error names the field, its value and the range."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TypeVar

from .errors import InputError

T = TypeVar("T")


def check_real(
    field: str, value: object, low: float, high: float, *, low_open: bool = False
) -> float:
    """Return ``value`` as a float if it is a finite real in [low, high] (or (low, high]).

    Raises ``ValueError`` naming ``field``, the value and the allowed range otherwise.
    """
    bracket = "(" if low_open else "["
    allowed = f"{bracket}{low:g}, {high:g}]"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{field} must be a real number in {allowed}, got {value!r}")
    number = float(value)
    below = number <= low if low_open else number < low
    if math.isnan(number) or below or number > high:
        raise InputError(f"{field} = {number!r} is outside the allowed range {allowed}")
    return number


def check_int(field: str, value: object, low: int, high: int) -> int:
    """Return ``value`` if it is an integer in [low, high]; otherwise raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{field} must be an integer in [{low}, {high}], got {value!r}")
    if not low <= value <= high:
        raise InputError(f"{field} = {value} is outside the allowed range [{low}, {high}]")
    return value


def lookup(field: str, registry: Mapping[str, T], key: object) -> T:
    """Return ``registry[key]`` or raise ``ValueError`` listing the known names."""
    if isinstance(key, str) and key in registry:
        return registry[key]
    known = ", ".join(sorted(registry))
    raise InputError(f"unknown {field} {key!r}; known: {known}")


def check_instance(
    argument: str, value: object, kind: "type | tuple[type, ...]", hint: str
) -> None:
    """Refuse ``value`` unless it is a ``kind``, naming the argument, what it got and
    how to make the right thing (``hint``): the API's answer to a dict or a name where
    an object belongs, instead of an AttributeError deep inside."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        wanted = " or ".join(k.__name__ for k in kinds)
        article = "an" if wanted[:1] in "AEIOUaeiou" else "a"
        raise InputError(
            f"{argument} must be {article} {wanted} ({hint}), got {type(value).__name__} "
            f"{value!r:.60}"
        )
