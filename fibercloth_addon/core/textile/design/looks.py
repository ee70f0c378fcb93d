"""A yarn's look (no bpy): the fiber, cross-section, dye, depth of shade and yarn one
yarn of a cloth is made of, or a blend of such looks' fibers spun into one yarn (a
polyester/cotton shirting, a heather). A preset's own look is named ``MAIN``; a design
adds named looks beside it (denim's undyed weft, a gingham's white)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from typing import Optional

from ...base.errors import InputError
from ...fiber.dyes import DEPTH_OF_SHADE_UI_RANGE
from ..yarn import YarnSpec

MAIN = "main"  # the name sequences give the preset's own look
MAX_LOOKS = 8  # named looks a design may define besides its main look
MAX_COMPONENTS = 4  # looks one blend spins together
PLACEMENTS = ("random", "core_sheath")
MAX_SHADE_SPREAD = 0.5  # the standard deviation of log(depth of shade) between yarns
MAX_COLOUR_SPREAD = 0.5  # the standard deviation of log(absorption) between fibers
SHADE_LEVELS = 5  # depths of shade (each its own table and material) a spread stands for
# Standard normal quantiles at (j + 1/2) / 5: the medians of five equally likely bins.
SHADE_QUANTILES = (-1.2815515655, -0.5244005127, 0.0, 0.5244005127, 1.2815515655)
LEVEL_MARK = "~"  # a shade level's name: look~1 .. look~5 (no look name holds "~")
LOOK_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_\-]{0,31}")


@dataclass(frozen=True)
class YarnLook:
    """What one yarn is made of: ``fiber_type``, ``cross_section``, ``dye`` (None:
    undyed), ``depth_of_shade`` (a fraction, 0.01 = 1 %), ``yarn`` and
    ``shade_spread``: the yarn-to-yarn spread of the depth of shade (the standard
    deviation of its logarithm; 0.15 is a streaky denim's warp); ``colour_spread``: the
    fiber-to-fiber spread of absorption (the standard deviation of its logarithm: a
    natural fiber's uneven dye uptake and pigment, ``fiber.dyes.fiber_absorption_factor``)."""

    fiber_type: str
    cross_section: str
    dye: Optional[str]
    depth_of_shade: float
    yarn: YarnSpec
    shade_spread: float = 0.0
    colour_spread: float = 0.0

    def shade_levels(self) -> "tuple[YarnLook, ...]":
        """The look at ``SHADE_LEVELS`` depths of shade standing for its spread: the
        medians of equally likely bins of a log-normal of median ``depth_of_shade``
        (DoS exp(s z_j), z_j the standard normal's quantile at (j + 1/2) / n), kept
        in the dyes' range; itself alone without a spread or a dye."""
        if not self.shade_spread or self.dye is None:
            return (self,)
        low, high = DEPTH_OF_SHADE_UI_RANGE
        return tuple(
            replace(
                self,
                depth_of_shade=min(
                    max(self.depth_of_shade * math.exp(self.shade_spread * z), low), high
                ),
                shade_spread=0.0,
            )
            for z in SHADE_QUANTILES
        )


def check_look_name(name: object, where: str) -> str:
    """``name`` if it is a look name (a letter, then up to 31 letters, digits, _ or -)."""
    if not isinstance(name, str) or not LOOK_NAME.fullmatch(name):
        raise InputError(
            f"{where}: look name {name!r} must start with a letter and hold up to 32 "
            "letters, digits, '_' or '-'"
        )
    return name


@dataclass(frozen=True)
class Blend:
    """A yarn spun of the fibers of several looks: ``components`` (look name, mass
    fraction) summing to 1, each fiber drawn from one; ``placement`` 'random' (an
    intimate blend: each fiber's component drawn by its share of the fiber count) or
    'core_sheath' (the first component's fibers at the yarn's core, the rest around)."""

    components: tuple[tuple[str, float], ...]
    placement: str = "random"


def parse_blend(text: object, where: str) -> tuple[tuple[str, float], ...]:
    """A blend's components from the spinner's notation, percent by mass per look
    ("70 navy, 30 ecru"): (name, fraction) pairs; the percents must sum to 100."""
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{where} must be a text like '70 navy, 30 ecru', got {text!r}")
    components = []
    for number, part in enumerate(text.split(","), 1):
        words = part.split()
        try:
            percent = float(words[0]) if len(words) == 2 else math.nan
        except ValueError:
            percent = math.nan
        if not 0.0 < percent <= 100.0:
            raise InputError(
                f"{where}, entry {number} {part.strip()!r}: write a percent in (0, 100] and "
                "a look name, e.g. '70 navy'"
            )
        components.append((check_look_name(words[1], f"{where}, entry {number}"), percent / 100))
    if not 2 <= len(components) <= MAX_COMPONENTS:
        raise InputError(f"{where} must blend 2 to {MAX_COMPONENTS} looks, got {len(components)}")
    total = 100.0 * sum(f for _, f in components)
    if abs(total - 100.0) > 1e-4:
        raise InputError(f"{where}: the percents sum to {total:g}, not 100")
    return tuple(components)


def blend_text(components: "tuple[tuple[str, float], ...]") -> str:
    """The spinner's notation of blend ``components`` (``parse_blend`` reads it back)."""
    return ", ".join(f"{100.0 * f:.10g} {name}" for name, f in components)
