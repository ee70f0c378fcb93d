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
from typing import Optional

from fibercloth_addon.core.base.options import (
    CLOSURES,
    FIBER_SHADINGS,
    REPRESENTATIONS,
    VOLUME_LAWS,
    VOLUME_SHADINGS,
)
from fibercloth_addon.core.fiber.crosssection import cross_sections
from fibercloth_addon.core.fiber.dyes import DYES
from fibercloth_addon.core.fiber.fibers import FIBERS
from fibercloth_addon.core.optics.quality import QUALITIES
from fibercloth_addon.core.presets.library import resolve_preset
from fibercloth_addon.core.presets.schema import Preset, default_preset
from fibercloth_addon.core.presets.settings import look_settings, preset_from_settings, with_fiber
from fibercloth_addon.core.textile.weave import WEAVE_PATTERNS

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


# Options that set one look setting each (``core.presets.settings``), by their dest.
DIRECT_SETTINGS = {
    "cross_section": "cross_section",
    "dos": "depth_of_shade",
    "weave": "weave_pattern",
    "warps": "warps",
    "wefts": "wefts",
    "plies": "plies",
    "fibers_per_ply": "fibers_per_ply",
    "closure": "closure",
    "quality": "quality",
    "shading": "fiber_shading",
    "representation": "representation",
    "volume_law": "volume_law",
    "volume_shading": "volume_shading",
}
# Options that switch the cloth to textile units (from ``Fabric``'s defaults when the
# look had none): option dest -> the fabric settings it sets.
FABRIC_OPTIONS = {
    "ends_per_cm": ("ends_per_cm",),
    "picks_per_cm": ("picks_per_cm",),
    "tex": ("warp_tex", "weft_tex"),
}


def look_from_args(args: argparse.Namespace, base: Optional[Preset] = None) -> Preset:
    """The preset named by ``--preset`` (else ``base``, else the fiber's default look)
    with every given option applied, through the panel's translation
    (``core.presets.settings``) and validated like a preset file (errors name the
    option)."""
    if args.preset:
        preset = resolve_preset(args.preset)
    else:
        preset = base or default_preset(args.fiber or "silk")
    settings = look_settings(preset)
    if args.fiber and args.fiber != preset.fiber_type:
        settings = with_fiber(settings, args.fiber)
    if args.dye is not None:
        settings["dye"] = None if args.dye == NO_DYE else args.dye
    settings.update(
        {
            name: getattr(args, dest)
            for dest, name in DIRECT_SETTINGS.items()
            if getattr(args, dest) is not None
        }
    )
    for dest, names in FABRIC_OPTIONS.items():
        if getattr(args, dest) is not None:
            settings.update({name: getattr(args, dest) for name in names}, use_fabric=True)
    if args.no_fabric:
        settings["use_fabric"] = False
    return preset_from_settings(settings, preset.name, {"depth_of_shade": "--dos"})
