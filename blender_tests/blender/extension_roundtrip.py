"""Run in a fresh process: install the built zip as an extension, use it, disable it.

BLENDER_USER_RESOURCES=<tmp> python extension_roundtrip.py <zip>   -> JSON on the last line
"""

import importlib
import json
import os
import sys

import bpy

zip_path = sys.argv[1]
module = "bl_ext.user_default.fibercloth"
result = {}
bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True
)
prefs = bpy.context.preferences
result["enabled"] = module in prefs.addons
result["module_file"] = sys.modules[module].__file__ if module in sys.modules else None
result["user_resources"] = os.environ["BLENDER_USER_RESOURCES"]
result["operator"] = sorted(bpy.ops.fibercloth.generate_yarn())
result["curves"] = [len(o.data.curves) for o in bpy.data.objects if o.type == "CURVES"]
result["panel_registered"] = hasattr(bpy.types, "VIEW3D_PT_fibercloth")
result["cache"] = sys.modules[module + ".blender.preferences"].cache_folder()
prefs.addons[module].preferences.default_quality = "default"
result["quality_from_preferences"] = bpy.context.scene.fibercloth.bake_quality()
result["preset"] = sorted(bpy.ops.fibercloth.preset_apply(name="wool_plain_undyed"))
result["swatch"] = sorted(bpy.ops.fibercloth.generate_swatch())
result["swatch_objects"] = sorted(
    o.name for o in bpy.data.objects if o.name.startswith("FiberSwatch")
)
bpy.ops.preferences.addon_disable(module=module)
result["disabled"] = module not in prefs.addons
result["operator_gone"] = not hasattr(bpy.types, "FIBERCLOTH_OT_generate_yarn")
result["settings_gone"] = not hasattr(bpy.types.Scene, "fibercloth")
print(json.dumps(result))
importlib.import_module(module + ".blender.compat").exit_process(0)  # bpy 4.2 wheel: no crash
