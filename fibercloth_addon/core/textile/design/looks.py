"""A yarn's look (no bpy): the fiber, cross-section, dye, depth of shade and yarn one
yarn of a cloth is made of. A preset's own look is named ``MAIN``; a design adds
named looks beside it (denim's undyed weft, a gingham's white)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional

from ...base.errors import InputError
from ..yarn import YarnSpec

MAIN = "main"  # the name sequences give the preset's own look
MAX_LOOKS = 8  # named looks a design may define besides its main look
LOOK_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_\-]{0,31}")


@dataclass(frozen=True)
class YarnLook:
    """What one yarn is made of: ``fiber_type``, ``cross_section``, ``dye`` (None:
    undyed), ``depth_of_shade`` (a fraction, 0.01 = 1 %) and ``yarn``."""

    fiber_type: str
    cross_section: str
    dye: Optional[str]
    depth_of_shade: float
    yarn: YarnSpec


def check_look_name(name: object, where: str) -> str:
    """``name`` if it is a look name (a letter, then up to 31 letters, digits, _ or -)."""
    if not isinstance(name, str) or not LOOK_NAME.fullmatch(name):
        raise InputError(
            f"{where}: look name {name!r} must start with a letter and hold up to 32 "
            "letters, digits, '_' or '-'"
        )
    return name
