"""The memory a build may plan on (no bpy): work whose arrays would not fit is refused
before it starts, with what it needs and what the machine has."""

from __future__ import annotations

import os

from .errors import InputError

# Share of the machine's memory one build may plan to hold (Blender, the scene and
# the operating system keep the rest).
MEMORY_SHARE = 0.7


def physical_memory_bytes() -> float:
    """The machine's physical memory (bytes; inf where the system does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def check_memory(what: str, needed_bytes: float, advice: str) -> None:
    """Refuse ``what`` when it needs more than ``MEMORY_SHARE`` of the machine's memory."""
    budget = MEMORY_SHARE * physical_memory_bytes()
    if needed_bytes > budget:
        raise InputError(
            f"{what} need about {needed_bytes / 1e9:.3g} GB, over the "
            f"{budget / 1e9:.3g} GB a build may use on this machine "
            f"(memory.MEMORY_SHARE of {physical_memory_bytes() / 1e9:.3g} GB): {advice}"
        )
