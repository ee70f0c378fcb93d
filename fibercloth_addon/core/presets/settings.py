"""Flat look settings <-> ``Preset`` (no bpy): the one translation between what a user
sets - in the N-panel or on the command line (the CLI and the demo) - and the value
the core builds from.

Settings are named as the panel's properties are; their units are the user's: depth
of shade in percent (``fiber.dyes.depth_of_shade_from_percent`` converts, one place),
pitches in metres, textile units as ``Fabric`` and ``Knit`` hold them. ``None`` means
"the fiber's own" for the cross-section, "undyed" for the dye and "unset" for the depth
of shade. The fabric's and the knit's fields come from their dataclasses
(``FABRIC_FIELDS``, ``KNIT_FIELDS``); only the settings renamed beside the look's
other fields are written here.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..fiber.dyes import DEFAULT_DEPTH_OF_SHADE, depth_of_shade_from_percent, depth_of_shade_percent
from ..fiber.fibers import own_cross_section
from ..textile.fabric import FABRIC_FIELDS, Fabric
from ..textile.knit import KNIT_CHARTS, KNIT_FIELDS, KNIT_PATTERNS, Knit
from ..textile.yarn import YarnSpec, default_yarn
from .schema import Preset, look_dict, preset_from_dict, preset_to_dict

# Fields a fabric and a knit share with each other (or with the yarn) get a setting
# name of their own; every other field is its own setting.
FABRIC_SETTINGS = {f: {"packing": "yarn_packing"}.get(f, f) for f in FABRIC_FIELDS}
CHART = "chart"  # the knit_pattern setting of a knit from its knit_chart
KNIT_SETTINGS = {
    f: {"tex": "knit_tex", "packing": "knit_packing", "free_packing": "knit_free_packing"}.get(f, f)
    for f in KNIT_FIELDS
}
# The yarn fields shown as settings (setting -> YarnSpec field); the rest travel as
# ``yarn_overrides`` where they differ from the fiber's typical yarn.
YARN_SETTINGS = {
    "plies": "plies",
    "fibers_per_ply": "fibers_per_ply",
    "ply_pitch": "ply_pitch_m",
    "fiber_pitch": "fiber_pitch_m",
    "handedness": "handedness",
    "diameter_spread": "diameter_spread",
}
# The design: each set's colour sequence in the weaver's notation ("" for all "main");
# the named looks travel as ``looks``, name -> their preset blocks (``schema.look_dict``).
DESIGN_SETTINGS = ("warp_sequence", "weft_sequence")
RENDER_SETTINGS = (
    "representation",
    "closure",
    "quality",
    "fiber_shading",
    "volume_law",
    "volume_shading",
)


def yarn_settings(yarn: YarnSpec, fiber_type: str) -> dict[str, object]:
    """The settings of ``yarn``: the shown fields, and as ``yarn_overrides`` the others
    where they differ from the fiber type's typical yarn."""
    settings = {name: getattr(yarn, field) for name, field in YARN_SETTINGS.items()}
    shown = set(YARN_SETTINGS.values())
    typical = default_yarn(fiber_type).as_dict()
    settings["yarn_overrides"] = {
        k: v for k, v in yarn.as_dict().items() if k not in shown and typical[k] != v
    }
    return settings


def fiber_yarn_settings(fiber_type: str) -> dict[str, object]:
    """The yarn settings a newly chosen fiber type starts from: its typical yarn."""
    return yarn_settings(default_yarn(fiber_type), fiber_type)


def look_settings(preset: Preset) -> dict[str, object]:
    """The flat settings of ``preset`` (every setting present; the fabric's and the
    knit's at their defaults, switched off, where the look has none)."""
    own = preset.cross_section == own_cross_section(preset.fiber_type)
    settings: dict[str, object] = {
        "fiber_type": preset.fiber_type,
        "cross_section": None if own else preset.cross_section,
        "dye": preset.dye,
        "depth_of_shade": depth_of_shade_percent(preset.depth_of_shade) if preset.dye else None,
        "shade_spread": round(100.0 * preset.shade_spread, 9),
        "colour_spread": round(100.0 * preset.colour_spread, 9),
        "weave_pattern": preset.weave,
        "warps": preset.warps,
        "wefts": preset.wefts,
        "use_fabric": preset.fabric is not None,
        "use_knit": preset.knit is not None,
        **knit_pattern_settings((preset.knit or Knit()).pattern),
    }
    settings.update(yarn_settings(preset.yarn, preset.fiber_type))
    fabric, knit = preset.fabric or Fabric(preset.weave), preset.knit or Knit()
    settings.update({name: getattr(fabric, field) for field, name in FABRIC_SETTINGS.items()})
    settings.update({name: getattr(knit, field) for field, name in KNIT_SETTINGS.items()})
    settings.update({name: getattr(preset, name) for name in RENDER_SETTINGS})
    settings["looks"] = {name: look_dict(look) for name, look in preset.looks}
    for key in DESIGN_SETTINGS:
        sequence = getattr(preset, key)
        settings[key] = "" if sequence is None else sequence.text()
    return settings


def knit_pattern_settings(pattern: str) -> dict[str, str]:
    """A knit's pattern as the panel holds it: a named pattern ('knit_pattern', with its
    own chart in 'knit_chart' to start an edit from) or 'chart' and its chart."""
    if pattern in KNIT_PATTERNS:
        return {"knit_pattern": pattern, "knit_chart": KNIT_CHARTS[pattern]}
    return {"knit_pattern": CHART, "knit_chart": pattern}


def with_fiber(settings: Mapping[str, object], fiber_type: str) -> dict[str, object]:
    """``settings`` for another fiber type: its own cross-section and typical yarn."""
    changes = {"fiber_type": fiber_type, "cross_section": None, **fiber_yarn_settings(fiber_type)}
    return {**settings, **changes}


def preset_from_settings(
    settings: Mapping[str, object], name: str, labels: Mapping[str, str] = {}
) -> Preset:
    """The validated ``Preset`` ``settings`` describe (every setting present, as
    ``look_settings`` gives them). A bad value is refused naming its setting, or what
    ``labels`` calls it (the CLI: ``{"depth_of_shade": "--dos"}``); a depth of shade is
    checked even when the look is undyed. A dye with the depth of shade unset gets
    ``DEFAULT_DEPTH_OF_SHADE``."""
    fiber_type = str(settings["fiber_type"])
    dye = settings["dye"]
    percent = settings["depth_of_shade"]
    label = labels.get("depth_of_shade", "depth_of_shade (%)")
    fraction = (
        DEFAULT_DEPTH_OF_SHADE if percent is None else depth_of_shade_from_percent(percent, label)
    )
    weave = str(settings["weave_pattern"])
    fabric = (
        Fabric(weave, **{field: settings[name] for field, name in FABRIC_SETTINGS.items()})
        if settings["use_fabric"]
        else None
    )
    knit = (
        Knit(
            str(settings["knit_chart" if settings["knit_pattern"] == CHART else "knit_pattern"]),
            **{field: settings[name] for field, name in KNIT_SETTINGS.items()},
        )
        if settings["use_knit"]
        else None
    )
    section = settings["cross_section"] or own_cross_section(fiber_type)
    preset = Preset(
        name=name,
        fiber_type=fiber_type,
        cross_section=str(section),
        dye=None if dye is None else str(dye),
        depth_of_shade=0.0 if dye is None else fraction,
        yarn=yarn_spec(settings),
        weave=weave,
        warps=int(settings["warps"]),
        wefts=int(settings["wefts"]),
        fabric=fabric,
        knit=knit,
        shade_spread=float(settings["shade_spread"]) / 100.0 if dye is not None else 0.0,
        colour_spread=float(settings["colour_spread"]) / 100.0,
        **{key: str(settings[key]) for key in RENDER_SETTINGS},
    )
    data = preset_to_dict(preset)  # validated as a preset file is, with the design
    sequences = {key: str(settings[key]) for key in DESIGN_SETTINGS if str(settings[key]).strip()}
    looks = dict(settings["looks"])
    return preset_from_dict(
        {**data, **({"looks": looks} if looks else {}), "cloth": {**data["cloth"], **sequences}}
    )


def yarn_spec(settings: Mapping[str, object]) -> YarnSpec:
    """The validated yarn ``settings`` describe (the fiber type's typical yarn for
    everything they do not show)."""
    return default_yarn(
        str(settings["fiber_type"]),
        **dict(settings["yarn_overrides"]),
        **{field: settings[name] for name, field in YARN_SETTINGS.items()},
    )
