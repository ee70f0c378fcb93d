"""A cloth's thread sets as Curves objects: one object per look of each set, with that
look's material.

Cycles shades every curve of a Curves object with the object's first material (its
hair export gives each curve shader 0 and reads no per-curve material index), so a set
of several looks cannot be one object of several materials; an object per look keeps a
10 000-yarn garment at a few objects all the same (at most sets x looks)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Optional

import bpy

from ..core.base.progress import Progress
from ..core.presets.schema import Preset
from ..core.textile.design.looks import MAIN
from ..core.textile.design.sets import SetDesign
from ..core.textile.yarn import FiberBundle
from ..core.textile.yarn_sets import split_by_look
from .curves import curves_from_fibers
from .materials import preset_material


def set_materials(
    preset: Preset,
    design: Optional[SetDesign],
    cache_dir: "str | None" = None,
    progress: Progress = None,
) -> list[bpy.types.Material]:
    """A thread set's materials by look slot (``FiberBundle.look``): one per look of
    its ``design``, else the preset's own (a look two sets share is one material)."""
    if design is None:
        return [preset_material(preset, cache_dir, progress)]
    return [preset_material(preset.with_look(look), cache_dir, progress) for look in design.looks]


def set_objects(
    preset: Preset,
    sets: Sequence[Sequence[FiberBundle]],
    designs: Sequence[Optional[SetDesign]],
    name: str,
    cache_dir: "str | None" = None,
    parts: Sequence[str] = ("warp", "weft"),
) -> list[bpy.types.Object]:
    """Curves objects of each set's bundles: ``name_<part>`` for a set of one look,
    ``name_<part>_<look>`` per look of a designed set (empty sets and looks make none)."""
    objects = []
    for bundles, design, part in zip(sets, designs, parts, strict=True):
        if not bundles:
            continue
        materials = set_materials(preset, design, cache_dir)
        names = (MAIN,) if design is None else design.sequence.names()
        for slot, fibers in split_by_look(bundles).items():
            label = f"{name}_{part}" if len(names) == 1 else f"{name}_{part}_{names[slot]}"
            obj = curves_from_fibers(fibers, label)
            obj.data.materials.append(materials[slot])
            obj["fibercloth_look"] = names[slot]
            objects.append(obj)
    return objects
