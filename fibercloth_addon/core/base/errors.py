"""The one error family FiberCloth raises on purpose (no bpy).

``InputError``: what was asked cannot be done as asked (a field out of range, an
unknown name, a bad file); the message names the field, object or file. It is a
``ValueError``, so numeric callers can treat it as one.
``WorkError``: valid input, but the work failed (I/O, a render, a corrupt cache
entry that could not be rebuilt).
Operators report either with their label; the CLI maps them to exit codes 2 and 3.
"""

from __future__ import annotations


class FiberClothError(Exception):
    """Base of every error FiberCloth raises deliberately."""


class InputError(FiberClothError, ValueError):
    """Bad input; the message names what is wrong and the allowed range."""


class WorkError(FiberClothError, RuntimeError):
    """Valid input, failed work (I/O, rendering)."""
