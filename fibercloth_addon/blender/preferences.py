"""Add-on preferences: the cache folder and the default bake quality."""

import os
from pathlib import Path

import bpy
from bpy.props import EnumProperty, StringProperty

from .props import QUALITY_ITEMS

ADDON = __package__.rpartition(".")[0]          # "fibercloth_addon" or "bl_ext.<repo>.fibercloth"


def _apply_cache(prefs: "FiberClothPreferences", _context: "bpy.types.Context | None" = None) -> None:
    """Point the core's cache (bakes, fits, volumes) at the chosen folder."""
    folder = bpy.path.abspath(prefs.cache_folder) if prefs.cache_folder else default_cache_folder()
    if folder:
        os.environ["FIBERCLOTH_CACHE"] = folder


def default_cache_folder() -> str:
    """The extension's user folder (``extension_path_user``), when installed as one."""
    try:
        return bpy.utils.extension_path_user(ADDON, path="cache", create=True)
    except (ValueError, AttributeError):        # not an extension (source-tree add-on, bpy module)
        return ""


def user_preset_folder() -> Path:
    """Where Save Preset writes: beside the cache, in ``presets``."""
    from ..core.bcsdf import default_cache_dir
    return default_cache_dir() / "presets"


class FiberClothPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    cache_folder: StringProperty(
        name="Cache Folder", subtype="DIR_PATH", default="", update=_apply_cache,
        description="Baked tables, fits and volumes are kept here; empty: the extension's "
                    "user folder")
    default_quality: EnumProperty(name="Default Bake Quality", items=QUALITY_ITEMS, default="draft",
                                  description="Bake quality new scenes start with")

    def draw(self, context: bpy.types.Context) -> None:
        self.layout.prop(self, "cache_folder")
        self.layout.prop(self, "default_quality")
        from ..core.bcsdf import default_cache_dir
        self.layout.label(text=f"In use: {default_cache_dir()}")


def preferences() -> "FiberClothPreferences | None":
    addon = bpy.context.preferences.addons.get(ADDON)
    return addon.preferences if addon else None


CLASSES = (FiberClothPreferences,)
_register, _unregister = bpy.utils.register_classes_factory(CLASSES)


def register() -> None:
    _register()
    prefs = preferences()
    if prefs is not None:
        _apply_cache(prefs)


def unregister() -> None:
    _unregister()
