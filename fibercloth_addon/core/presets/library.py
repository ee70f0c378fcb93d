"""Preset files (no bpy): load, save (atomic) and find presets in the bundled library
and in user folders."""

from __future__ import annotations

import json
from pathlib import Path

from ..base.storage import atomic_write
from .schema import Preset, PresetError, preset_from_dict, preset_to_dict

_PACKAGE = Path(__file__).resolve().parents[2]
# The extension zip carries the library inside the package; the source tree keeps it
# at the top level.
BUNDLED_DIR = next(
    (d for d in (_PACKAGE / "presets", _PACKAGE.parent / "presets") if d.is_dir()),
    _PACKAGE / "presets",
)


def load_preset(path: "str | Path") -> Preset:
    """Read and validate a preset file (errors name the file and the field)."""
    path = Path(path)
    if path.is_dir():
        raise PresetError(f"{path}: is a folder, not a preset file")
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise PresetError(f"{path.name}: not valid JSON ({error})") from None
    except UnicodeDecodeError as error:
        raise PresetError(
            f"{path.name}: not UTF-8 text ({error.reason} at byte {error.start})"
        ) from None
    except RecursionError:
        raise PresetError(f"{path.name}: JSON nested too deeply") from None
    except OSError as error:
        raise PresetError(f"{path}: cannot read ({error.strerror or error})") from None
    try:
        return preset_from_dict(raw)
    except PresetError as error:
        raise PresetError(f"{path.name}: {error}") from None


def save_preset(preset: Preset, path: "str | Path") -> Path:
    """Write atomically: the file is either the old one or the complete new one."""
    text = json.dumps(preset_to_dict(preset), indent=2, allow_nan=False) + "\n"
    return atomic_write(path, lambda handle: handle.write(text.encode("utf-8")))


def preset_files(*folders: "str | Path") -> dict[str, Path]:
    """Preset files by stem: the bundled library, then ``folders`` (later ones win)."""
    found: dict[str, Path] = {}
    for folder in (BUNDLED_DIR, *folders):
        folder = Path(folder)
        if folder.is_dir():
            for path in sorted(folder.glob("*.json")):
                found[path.stem] = path
    return found


def resolve_preset(name_or_path: "str | Path", *folders: "str | Path") -> Preset:
    """A preset by bundled (or ``folders``) name, or from a file: anything with a
    folder part, a .json suffix or that exists is a path."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix == ".json" or len(path.parts) > 1 or path.exists():
        return load_preset(path)
    files = preset_files(*folders)
    if text not in files:
        raise PresetError(
            f"no preset called {text!r} (have {sorted(files)}; give a path for a file)"
        )
    return load_preset(files[text])
