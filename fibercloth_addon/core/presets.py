"""Preset library: a versioned JSON schema for a whole cloth look (no bpy).

Schema ``fibercloth.preset`` version 2:

    {"schema": "fibercloth.preset", "version": 2, "name": "...",
     "fiber": {"type": "silk", "cross_section": "silk_triangular"},
     "dye": {"name": "disperse_orange_3", "depth_of_shade_percent": 1.0},   (or null)
     "yarn": {"plies": 3, "fibers_per_ply": 90, ...any YarnSpec field...},
     "cloth": {"weave": "twill_2_2", "warps": 5, "wefts": 5},
     "render": {"representation": "curves", "closure": "fitted", "quality": "draft"}}

Version 1 (flat: fiber, dye, depth_of_shade as a fraction, plies, fibers_per_ply,
weave, warps, wefts) is migrated on load. Every error names the field that is wrong.
Writes are atomic (a temporary file renamed into place).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Optional

from .bcsdf import QUALITIES
from .crosssection import DEFAULT_SECTION, cross_sections
from .dyes import DEPTH_OF_SHADE_UI_RANGE, DYES
from .fibers import FIBERS
from .weave import WEAVE_PATTERNS
from .yarn import YarnSpec, default_yarn

SCHEMA = "fibercloth.preset"
VERSION = 2
REPRESENTATIONS = ("curves", "volume", "auto")
CLOSURES = ("fitted", "physical")
_PACKAGE = Path(__file__).resolve().parent.parent
# The extension zip carries the library inside the package; the source tree keeps it
# at the top level.
BUNDLED_DIR = next((d for d in (_PACKAGE / "presets", _PACKAGE.parent / "presets") if d.is_dir()),
                   _PACKAGE / "presets")


@dataclass(frozen=True)
class Preset:
    """A validated cloth look; ``depth_of_shade`` is a fraction (0.01 = 1 %)."""

    name: str
    fiber_type: str
    cross_section: str
    dye: Optional[str]
    depth_of_shade: float
    yarn: YarnSpec
    weave: str = "plain"
    warps: int = 4
    wefts: int = 4
    representation: str = "curves"
    closure: str = "fitted"
    quality: str = "draft"
    extra: dict = field(default_factory=dict, compare=False)


class PresetError(ValueError):
    """A preset that cannot be used; the message names the field."""


def _get(data: dict, key: str, where: str, kind: type | tuple, default: Any = ...) -> Any:
    if key not in data:
        if default is ...:
            raise PresetError(f"{where}.{key} is missing")
        return default
    value = data[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if isinstance(value, bool) and kind is not bool or not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise PresetError(f"{where}.{key} must be {names}, got {type(value).__name__} {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise PresetError(f"{where}.{key} must be finite, got {value!r}")
    return value


def _choice(value: str, options, where: str) -> str:
    if value not in options:
        raise PresetError(f"{where} must be one of {sorted(options)}, got {value!r}")
    return value


def migrate(data: dict) -> dict:
    """Bring an older preset dict to the current version (a copy); future versions
    are refused."""
    if not isinstance(data, dict):
        raise PresetError(f"preset must be a JSON object, got {type(data).__name__}")
    version = _get(data, "version", "preset", int)
    if version > VERSION:
        raise PresetError(f"preset.version {version} is newer than this FiberCloth understands "
                          f"({VERSION}); update the add-on")
    if version < 1:
        raise PresetError(f"preset.version must be >= 1, got {version}")
    if version == 1:
        dos = _get(data, "depth_of_shade", "preset", float, 0.0)
        data = {"schema": SCHEMA, "version": 2, "name": data.get("name", "migrated"),
                "fiber": {"type": _get(data, "fiber", "preset", str)},
                "dye": None if data.get("dye") is None else {"name": data["dye"],
                                                             "depth_of_shade_percent": dos * 100.0},
                "yarn": {k: data[k] for k in ("plies", "fibers_per_ply") if k in data},
                "cloth": {k: data[k] for k in ("weave", "warps", "wefts") if k in data}}
    return data


def preset_from_dict(raw: dict) -> Preset:
    """Validate (after migration) and build a ``Preset``."""
    data = migrate(raw)
    if data.get("schema") != SCHEMA:
        raise PresetError(f"preset.schema must be {SCHEMA!r}, got {data.get('schema')!r}")
    name = _get(data, "name", "preset", str)
    fiber = _get(data, "fiber", "preset", dict)
    fiber_type = _choice(_get(fiber, "type", "preset.fiber", str), FIBERS, "preset.fiber.type")
    section = _choice(_get(fiber, "cross_section", "preset.fiber", str, DEFAULT_SECTION[fiber_type]),
                      cross_sections(), "preset.fiber.cross_section")
    dye_block = _get(data, "dye", "preset", (dict, type(None)), None)
    dye, dos = None, 0.0
    if dye_block is not None:
        dye = _choice(_get(dye_block, "name", "preset.dye", str), DYES, "preset.dye.name")
        percent = _get(dye_block, "depth_of_shade_percent", "preset.dye", float)
        low, high = (100.0 * x for x in DEPTH_OF_SHADE_UI_RANGE)
        if not low <= percent <= high:
            raise PresetError(f"preset.dye.depth_of_shade_percent must be in [{low:g}, {high:g}], got {percent!r}")
        dos = percent / 100.0
    yarn_block = _get(data, "yarn", "preset", dict, {})
    known = {f.name for f in fields(YarnSpec)}
    for key, value in yarn_block.items():
        if key not in known:
            raise PresetError(f"preset.yarn.{key} is not a yarn parameter (known: {sorted(known)})")
        expected = type(getattr(YarnSpec(), key))
        _get(yarn_block, key, "preset.yarn", float if expected is float else expected)
    try:
        yarn = default_yarn(fiber_type, **yarn_block)
    except ValueError as error:
        raise PresetError(f"preset.yarn: {error}") from None
    cloth = _get(data, "cloth", "preset", dict, {})
    weave = _choice(_get(cloth, "weave", "preset.cloth", str, "plain"), WEAVE_PATTERNS, "preset.cloth.weave")
    counts = {}
    for key in ("warps", "wefts"):
        counts[key] = _get(cloth, key, "preset.cloth", int, 4)
        if not 1 <= counts[key] <= 64:
            raise PresetError(f"preset.cloth.{key} must be in [1, 64], got {counts[key]}")
    render = _get(data, "render", "preset", dict, {})
    representation = _choice(_get(render, "representation", "preset.render", str, "curves"),
                             REPRESENTATIONS, "preset.render.representation")
    closure = _choice(_get(render, "closure", "preset.render", str, "fitted"), CLOSURES, "preset.render.closure")
    quality = _choice(_get(render, "quality", "preset.render", str, "draft"), QUALITIES, "preset.render.quality")
    return Preset(name, fiber_type, section, dye, dos, yarn, weave, counts["warps"], counts["wefts"],
                  representation, closure, quality)


def preset_to_dict(preset: Preset) -> dict:
    """The current-version JSON form (yarn fields that differ from the fiber's default)."""
    base = default_yarn(preset.fiber_type).as_dict()
    yarn = {k: v for k, v in preset.yarn.as_dict().items() if base[k] != v}
    return {"schema": SCHEMA, "version": VERSION, "name": preset.name,
            "fiber": {"type": preset.fiber_type, "cross_section": preset.cross_section},
            "dye": None if preset.dye is None else {"name": preset.dye,
                                                    "depth_of_shade_percent": round(preset.depth_of_shade * 100, 6)},
            "yarn": yarn, "cloth": {"weave": preset.weave, "warps": preset.warps, "wefts": preset.wefts},
            "render": {"representation": preset.representation, "closure": preset.closure,
                       "quality": preset.quality}}


def load_preset(path: "str | Path") -> Preset:
    """Read and validate a preset file (errors name the file and the field)."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise PresetError(f"{path.name}: not valid JSON ({error})") from None
    except OSError as error:
        raise PresetError(f"{path}: cannot read ({error.strerror})") from None
    try:
        return preset_from_dict(raw)
    except PresetError as error:
        raise PresetError(f"{path.name}: {error}") from None


def save_preset(preset: Preset, path: "str | Path") -> Path:
    """Write atomically: the file is either the old one or the complete new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            json.dump(preset_to_dict(preset), handle, indent=2)
            handle.write("\n")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def preset_files(*folders: "str | Path") -> dict[str, Path]:
    """Preset files by stem: the bundled library, then ``folders`` (later ones win)."""
    found: dict[str, Path] = {}
    for folder in (BUNDLED_DIR, *folders):
        folder = Path(folder)
        if folder.is_dir():
            for path in sorted(folder.glob("*.json")):
                found[path.stem] = path
    return found
