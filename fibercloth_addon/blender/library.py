"""Preset library in the UI: apply, save, import and export JSON presets, and the
presets menu (Blender's preset-menu pattern, for JSON files)."""

from pathlib import Path

import bpy
from bpy.props import StringProperty

from ..core.base.errors import InputError
from ..core.base.storage import atomic_write
from ..core.presets.library import load_preset, preset_files, save_preset
from .operators import FiberClothOperator
from .preferences import user_preset_folder


def available_presets() -> dict[str, Path]:
    """Bundled presets, then the user's (which win on a name clash)."""
    return preset_files(user_preset_folder())


class FIBERCLOTH_OT_preset_apply(FiberClothOperator, bpy.types.Operator):
    """Load a preset into the FiberCloth settings"""

    bl_idname = "fibercloth.preset_apply"
    bl_label = "Apply Preset"

    name: StringProperty(name="Preset", description="Preset file name without .json")

    def run(self, context: bpy.types.Context) -> str:
        path = available_presets().get(self.name)
        if path is None:
            raise InputError(f"no preset called {self.name!r}")
        context.scene.fibercloth.apply_preset(load_preset(path))
        return f"Applied preset {self.name}"


class FIBERCLOTH_OT_preset_save(FiberClothOperator, bpy.types.Operator):
    """Save the current FiberCloth settings as a preset in your preset folder"""

    bl_idname = "fibercloth.preset_save"
    bl_label = "Save Preset"
    bl_options = {"REGISTER"}

    name: StringProperty(
        name="Name", default="my_cloth", description="Preset file name (letters, digits, _ -)"
    )

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        return context.window_manager.invoke_props_dialog(self)

    def run(self, context: bpy.types.Context) -> str:
        stem = "".join(c for c in self.name if c.isalnum() or c in "_-").strip()
        if not stem:
            raise InputError("the name needs letters or digits")
        path = save_preset(
            context.scene.fibercloth.to_preset(self.name), user_preset_folder() / f"{stem}.json"
        )
        return f"Saved preset {path}"


class FIBERCLOTH_OT_preset_import(FiberClothOperator, bpy.types.Operator):
    """Import a preset file (validated) into your preset folder and apply it"""

    bl_idname = "fibercloth.preset_import"
    bl_label = "Import Preset"

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def run(self, context: bpy.types.Context) -> str:
        source = Path(bpy.path.abspath(self.filepath))
        preset = load_preset(source)
        target = user_preset_folder() / source.name
        if source.resolve() != target.resolve():
            data = source.read_bytes()  # load_preset bounded its size
            atomic_write(target, lambda handle: handle.write(data))
        context.scene.fibercloth.apply_preset(preset)
        return f"Imported and applied {preset.name}"


class FIBERCLOTH_OT_preset_export(FiberClothOperator, bpy.types.Operator):
    """Export the current FiberCloth settings as a preset file to share"""

    bl_idname = "fibercloth.preset_export"
    bl_label = "Export Preset"
    bl_options = {"REGISTER"}

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        self.filepath = "fibercloth_preset.json"
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def run(self, context: bpy.types.Context) -> str:
        path = Path(bpy.path.abspath(self.filepath)).with_suffix(".json")
        save_preset(context.scene.fibercloth.to_preset(path.stem), path)
        return f"Exported {path}"


class FIBERCLOTH_MT_presets(bpy.types.Menu):
    bl_label = "FiberCloth Presets"
    bl_idname = "FIBERCLOTH_MT_presets"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        for name in available_presets():
            layout.operator(
                "fibercloth.preset_apply", text=name.replace("_", " ").capitalize()
            ).name = name
        layout.separator()
        layout.operator("fibercloth.preset_import", icon="IMPORT")
        layout.operator("fibercloth.preset_export", icon="EXPORT")


CLASSES = (
    FIBERCLOTH_OT_preset_apply,
    FIBERCLOTH_OT_preset_save,
    FIBERCLOTH_OT_preset_import,
    FIBERCLOTH_OT_preset_export,
    FIBERCLOTH_MT_presets,
)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
