"""Command-line options that describe a cloth look, shared by ``demo.py`` and
``fibercloth_cli.py`` (same names, same units): a preset, then overrides.

    --preset NAME|PATH  --fiber silk  --cross-section ...  --dye NAME|none  --dos 1 (%)
    --weave twill_2_2  --warps 5  --wefts 5  --plies 3  --fibers-per-ply 60
    --ends-per-cm 40  --picks-per-cm 30  --tex 15 (textile units)  --no-fabric
    --closure fitted|physical  --quality draft|default|high  --shading svm|osl
    --representation curves|volume|auto  --volume-law gamma|beer_lambert  --volume-shading svm|osl
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Optional

from fibercloth_addon.core.base.errors import InputError
from fibercloth_addon.core.base.options import (
    CLOSURES,
    FIBER_SHADINGS,
    REPRESENTATIONS,
    VOLUME_LAWS,
    VOLUME_SHADINGS,
)
from fibercloth_addon.core.fiber.crosssection import cross_sections
from fibercloth_addon.core.fiber.dyes import DYES
from fibercloth_addon.core.fiber.fibers import FIBERS, own_cross_section
from fibercloth_addon.core.optics.quality import QUALITIES
from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_addon.core.presets.schema import Preset, default_preset
from fibercloth_addon.core.textile.fabric import Fabric
from fibercloth_addon.core.textile.weave import WEAVE_PATTERNS
from fibercloth_addon.core.textile.yarn import default_yarn

NO_DYE = "none"


def add_look_options(parser: argparse.ArgumentParser) -> None:
    """Add the look options; every one defaults to "what the preset says"."""
    group = parser.add_argument_group("look (a preset, then overrides)")
    group.add_argument("--preset", help="bundled preset name, or a preset .json path")
    group.add_argument("--fiber", choices=sorted(FIBERS))
    group.add_argument("--cross-section", choices=sorted(cross_sections()))
    group.add_argument("--dye", choices=sorted(DYES) + [NO_DYE], help=f"'{NO_DYE}' for undyed")
    group.add_argument("--dos", type=float, help="depth of shade in %% (0.1 pale - 4 deep)")
    group.add_argument("--weave", choices=sorted(WEAVE_PATTERNS))
    group.add_argument("--warps", type=int)
    group.add_argument("--wefts", type=int)
    group.add_argument("--ends-per-cm", type=float, help="warp density: textile units")
    group.add_argument("--picks-per-cm", type=float, help="weft density: textile units")
    group.add_argument("--tex", type=float, help="warp and weft linear density, g/km")
    group.add_argument("--no-fabric", action="store_true", help="space yarns by their radius")
    group.add_argument("--plies", type=int)
    group.add_argument("--fibers-per-ply", type=int)
    group.add_argument("--closure", choices=sorted(CLOSURES))
    group.add_argument("--quality", choices=sorted(QUALITIES))
    group.add_argument(
        "--shading", choices=sorted(FIBER_SHADINGS), help="fiber shader: nodes or OSL"
    )
    group.add_argument("--representation", choices=sorted(REPRESENTATIONS))
    group.add_argument("--volume-law", choices=sorted(VOLUME_LAWS))
    group.add_argument("--volume-shading", choices=sorted(VOLUME_SHADINGS))


def fabric_from_args(args: argparse.Namespace, fabric: Optional[Fabric]) -> Optional[Fabric]:
    """The look's fabric with ``--ends-per-cm``, ``--picks-per-cm`` and ``--tex`` applied
    (any of them switches textile units on, from ``Fabric``'s defaults when the look
    had none); ``--no-fabric`` switches them off."""
    if args.no_fabric:
        return None
    values = {
        k: v
        for k, v in (
            ("ends_per_cm", args.ends_per_cm),
            ("picks_per_cm", args.picks_per_cm),
            ("warp_tex", args.tex),
            ("weft_tex", args.tex),
        )
        if v is not None
    }
    if not values:
        return fabric
    return replace(fabric or Fabric(), **values)


def look_from_args(args: argparse.Namespace, base: Optional[Preset] = None) -> Preset:
    """The preset named by ``--preset`` (else ``base``, else the fiber's default look)
    with every given option applied, validated like a preset file (errors name the
    option's preset field)."""
    if args.preset:
        preset = resolve_preset(args.preset)
    else:
        preset = base or default_preset(args.fiber or "silk")
    if args.fiber and args.fiber != preset.fiber_type:
        preset = replace(
            preset,
            fiber_type=args.fiber,
            cross_section=own_cross_section(args.fiber),
            yarn=default_yarn(args.fiber),
        )
    yarn = {
        k: v
        for k, v in (("plies", args.plies), ("fibers_per_ply", args.fibers_per_ply))
        if v is not None
    }
    if yarn:
        preset = replace(preset, yarn=replace(preset.yarn, **yarn))
    changes = {
        "cross_section": args.cross_section,
        "weave": args.weave,
        "warps": args.warps,
        "wefts": args.wefts,
        "closure": args.closure,
        "quality": args.quality,
        "fiber_shading": args.shading,
        "representation": args.representation,
        "volume_law": args.volume_law,
        "volume_shading": args.volume_shading,
    }
    changes = {k: v for k, v in changes.items() if v is not None}
    fabric = fabric_from_args(args, preset.fabric)
    if fabric is not preset.fabric:
        changes["fabric"] = fabric
    if args.dye is not None:
        changes["dye"] = None if args.dye == NO_DYE else args.dye
        if changes["dye"] is not None and preset.dye is None and args.dos is None:
            changes["depth_of_shade"] = 0.01
    if args.dos is not None:
        if not 0.1 <= args.dos <= 4.0:
            raise InputError(f"--dos must be a depth of shade in [0.1, 4] %, got {args.dos:g}")
        changes["depth_of_shade"] = args.dos / 100.0
    return preset.replace(**changes)
