"""The progress callback every long build takes: called with the fraction done in [0, 1]
(no bpy)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Optional

Progress = Optional[Callable[[float], None]]
