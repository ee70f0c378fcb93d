"""Add-on preferences: the cache folder and the default bake quality. The cache folder
reaches the core as an argument (``cache_folder()``), never through the environment."""

from pathlib import Path

import bpy
from bpy.props import EnumProperty, StringProperty

from ..core.base import storage
from ..core.optics.quality import QUALITY_LEVELS

ADDON = __package__.rpartition(".")[0]  # "fibercloth_addon" or "bl_ext.<repo>.fibercloth"
QUALITY_ITEMS = [(name, level.label, level.description) for name, level in QUALITY_LEVELS.items()]


def extension_cache_folder() -> str:
    """The extension's user folder (``extension_path_user``), when installed as one."""
    try:
        return bpy.utils.extension_path_user(ADDON, path="cache", create=True)
    except (ValueError, AttributeError):  # not an extension (source-tree add-on, bpy module)
        return ""


def preferences() -> "FiberClothPreferences | None":
    addon = bpy.context.preferences.addons.get(ADDON)
    return addon.preferences if addon else None


def cache_folder() -> "str | None":
    """The folder bakes, fits and volumes are cached in: the preference, else the
    extension's user folder, else None (the core's default: $FIBERCLOTH_CACHE or
    ~/.cache/fibercloth)."""
    prefs = preferences()
    chosen = (
        bpy.path.abspath(prefs.cache_folder) if prefs is not None and prefs.cache_folder else ""
    )
    return chosen or extension_cache_folder() or None


def default_quality() -> str:
    """The bake quality new scenes use (the preference; draft without one)."""
    prefs = preferences()
    return prefs.default_quality if prefs is not None else "draft"


def user_preset_folder() -> Path:
    """Where Save Preset writes: beside the cache, in ``presets``."""
    return storage.cache_dir(cache_folder()) / "presets"


class FiberClothPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    cache_folder: StringProperty(
        name="Cache Folder",
        subtype="DIR_PATH",
        default="",
        description="Baked tables, fits and volumes are kept here; empty: the extension's "
        "user folder",
    )
    default_quality: EnumProperty(
        name="Default Bake Quality",
        items=QUALITY_ITEMS,
        default="draft",
        description="Bake quality new scenes start with",
    )

    def draw(self, context: bpy.types.Context) -> None:
        self.layout.prop(self, "cache_folder")
        self.layout.prop(self, "default_quality")
        self.layout.label(text=f"In use: {storage.cache_dir(cache_folder())}")


CLASSES = (FiberClothPreferences,)
register, unregister = bpy.utils.register_classes_factory(CLASSES)
