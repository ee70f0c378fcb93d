"""A thread set's design (no bpy): the cloth's looks in slot order and the set's colour
sequence that lays them out, what the fiber builders and the Blender layer share.
Slots are the cloth's, not the set's: a look both sets use is one slot, one material
and, in a volume, one share grid."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..yarn import YarnSpec
from .looks import YarnLook
from .sequence import ColourSequence


@dataclass(frozen=True)
class SetDesign:
    """``names`` and ``looks``: every look of the cloth, slot k the k-th; ``sequence``:
    the set's; ``base_yarn``: the cloth's own (main) yarn, which builders resample per
    level."""

    names: tuple[str, ...]
    looks: tuple[YarnLook, ...]
    sequence: ColourSequence
    base_yarn: YarnSpec

    def slots(self, indices: "np.ndarray | list[int]") -> np.ndarray:
        """The cloth's slot of each yarn index of the set (``ColourSequence.slots``)."""
        to_cloth = np.array([self.names.index(n) for n in self.sequence.names()], np.int32)
        return to_cloth[self.sequence.slots(indices)]

    def look_yarn(self, slot: int, yarn: YarnSpec) -> YarnSpec:
        """Look ``slot``'s yarn as a builder samples it: ``yarn`` is the base yarn as a
        level resampled it (fewer samples per pitch, stretched pitches), and a look
        of its own yarn gets the same ratios."""
        own = self.looks[slot].yarn
        base = self.base_yarn
        if own == base:
            return yarn
        return replace(
            own,
            samples_per_pitch=max(
                4, round(own.samples_per_pitch * yarn.samples_per_pitch / base.samples_per_pitch)
            ),
            ply_pitch_m=own.ply_pitch_m * yarn.ply_pitch_m / base.ply_pitch_m,
            fiber_pitch_m=own.fiber_pitch_m * yarn.fiber_pitch_m / base.fiber_pitch_m,
        )
