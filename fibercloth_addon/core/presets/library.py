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


MAX_PRESET_BYTES = 1 << 20  # a preset is ~2 KB; 1 MiB is far beyond any real one


def preset_text(path: Path) -> str:
    """A preset file's text: a regular file of at most ``MAX_PRESET_BYTES`` (read no
    further than that, so ``/dev/zero`` or a huge file is refused at once), UTF-8."""
    if path.is_dir():
        raise PresetError(f"{path}: is a folder, not a preset file")
    if path.exists() and not path.is_file():
        raise PresetError(f"{path}: not a regular file (a device or a pipe)")
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_PRESET_BYTES + 1)
    except OSError as error:
        raise PresetError(f"{path}: cannot read ({error.strerror or error})") from None
    if len(data) > MAX_PRESET_BYTES:
        raise PresetError(
            f"{path.name}: over {MAX_PRESET_BYTES} bytes (library.MAX_PRESET_BYTES); "
            "a preset is a few kilobytes of JSON"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise PresetError(
            f"{path.name}: not UTF-8 text ({error.reason} at byte {error.start})"
        ) from None


def unique_keys(pairs: list[tuple[str, object]]) -> dict:
    """A JSON object's members, refusing a key given twice (json would keep the last
    silently, and the file would not mean what it reads as)."""
    seen: dict = {}
    for key, value in pairs:
        if key in seen:
            raise PresetError(f"key {key!r} appears twice in one object")
        seen[key] = value
    return seen


def load_preset(path: "str | Path") -> Preset:
    """Read and validate a preset file (errors name the file and the field)."""
    path = Path(path)
    text = preset_text(path)
    try:
        raw = json.loads(text, object_pairs_hook=unique_keys)
    except json.JSONDecodeError as error:
        raise PresetError(f"{path.name}: not valid JSON ({error})") from None
    except RecursionError:
        raise PresetError(f"{path.name}: JSON nested too deeply") from None
    except PresetError as error:
        raise PresetError(f"{path.name}: {error}") from None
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
