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

from ..core.presets.schema import Preset, preset_to_dict
from ..core.presets.settings import DESIGN_SETTINGS
from ..core.textile.design.looks import MAIN
from ..core.textile.design.sets import SetDesign
from ..core.textile.yarn import FiberBundle
from ..core.textile.yarn_sets import split_by_look
from ..core.volume.shares import SHARES_VERSION
from .curves import curves_from_fibers
from .materials import preset_material


def cloth_looks(
    preset: Preset, designs: Sequence[Optional[SetDesign]]
) -> tuple[tuple[str, ...], list[Preset]]:
    """The cloth's look names and, by slot, each look as a preset of its own
    (``Preset.with_look``; the preset itself for a cloth of one look)."""
    design = next((d for d in designs if d is not None), None)
    if design is None:
        return (MAIN,), [preset]
    return design.names, [preset.with_look(look) for look in design.looks]


def design_record(preset: Preset) -> list:
    """What a cloth's design is, for its volumes' content keys (with the version of
    how its look grids are made, ``core.volume.shares``)."""
    data = preset_to_dict(preset)
    sequences = [data["cloth"].get(k) for k in DESIGN_SETTINGS]
    return [data.get("looks", {}), *sequences, SHARES_VERSION]


def set_objects(
    preset: Preset,
    sets: Sequence[Sequence[FiberBundle]],
    designs: Sequence[Optional[SetDesign]],
    name: str,
    cache_dir: "str | None" = None,
    parts: Sequence[str] = ("warp", "weft"),
) -> list[bpy.types.Object]:
    """Curves objects of each set's bundles: ``name_<part>`` (``name`` for a part "")
    for a cloth of one look, else ``name_<part>_<look>`` per look the set uses (empty
    sets make none), each with its look's material - made (baked and fitted if need
    be) only for the looks some object uses."""
    names, looks = cloth_looks(preset, designs)
    materials: dict[int, bpy.types.Material] = {}
    objects = []
    for bundles, part in zip(sets, parts, strict=True):
        base = f"{name}_{part}" if part else name
        for slot, fibers in split_by_look(bundles).items():
            if slot not in materials:
                materials[slot] = preset_material(looks[slot], cache_dir)
            label = base if len(names) == 1 else f"{base}_{names[slot]}"
            obj = curves_from_fibers(fibers, label)
            obj.data.materials.append(materials[slot])
            obj["fibercloth_look"] = names[slot]
            objects.append(obj)
    return objects
