"""The "FiberCloth" tab of the 3D viewport sidebar (N-panel), laid out as the data
flows: fiber, dye, yarn, cloth, representation, bake."""

from __future__ import annotations

import bpy

from ..core.fiber.dyes import absorption_coefficient, get_dye
from ..core.fiber.fibers import get_fiber
from ..core.optics.baking import BakeInputs, table_location
from ..core.optics.quality import QUALITY_LEVELS
from .preferences import cache_folder
from .volume import volume_file_problems


class VIEW3D_PT_fibercloth(bpy.types.Panel):
    bl_label = "FiberCloth"
    bl_idname = "VIEW3D_PT_fibercloth"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "FiberCloth"

    def draw_header_preset(self, context: bpy.types.Context) -> None:
        self.layout.menu("FIBERCLOTH_MT_presets", text="Presets", icon="PRESET")
        self.layout.operator("fibercloth.preset_save", text="", icon="ADD")

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        s = context.scene.fibercloth
        fiber = get_fiber(s.fiber_type)
        for problem in volume_file_problems(context.scene, read_bytes=False):
            layout.label(text=problem, icon="ERROR")  # the cloth would render without it

        box = layout.box()
        box.label(text="Fiber", icon="OUTLINER_DATA_CURVES")
        box.prop(s, "fiber_type")
        box.prop(s, "cross_section")
        box.label(
            text=f"{fiber.diameter_um:g} um, IOR {fiber.ior_parallel:g} / "
            f"{fiber.ior_perpendicular:g}, facets {fiber.microfacet_angle_deg:g} deg"
        )

        box = layout.box()
        box.label(text="Dye", icon="COLOR")
        box.prop(s, "dye")
        row = box.row()
        row.enabled = s.dye_name() is not None
        row.prop(s, "depth_of_shade")
        if s.dye_name() is not None:
            dye = get_dye(s.dye_name())
            row = box.row()
            row.prop(s, "dye_preview")
            mu = absorption_coefficient(dye, s.depth_of_shade_fraction(), fiber).rgb * 1e-3
            box.label(text=f"mu_a RGB {mu[0]:.2f} {mu[1]:.2f} {mu[2]:.2f} 1/mm")
            if not dye.suits(fiber):
                box.label(
                    text=f"{dye.dye_class.capitalize()} dyes do not fix on {fiber.name}",
                    icon="ERROR",
                )

        box = layout.box()
        box.label(text="Yarn", icon="MOD_SCREW")
        col = box.column(align=True)
        for name in ("plies", "fibers_per_ply", "ply_pitch", "fiber_pitch", "handedness"):
            col.prop(s, name)
        box.operator("fibercloth.generate_yarn", icon="CURVE_PATH")

        box = layout.box()
        box.label(text="Cloth", icon="MESH_GRID")
        box.prop(s, "weave_pattern")
        row = box.row(align=True)
        row.prop(s, "warps")
        row.prop(s, "wefts")
        box.prop(s, "use_fabric")
        if s.use_fabric:
            col = box.column(align=True)
            for name in ("ends_per_cm", "picks_per_cm", "warp_tex", "weft_tex"):
                col.prop(s, name)
            row = box.row(align=True)
            row.prop(s, "yarn_packing")
            row.prop(s, "flattening")
        box.prop(s, "use_knit")
        if s.use_knit:
            col = box.column(align=True)
            for name in (
                "knit_pattern",
                "wales_per_cm",
                "courses_per_cm",
                "knit_tex",
                "knit_packing",
            ):
                col.prop(s, name)
        box.operator("fibercloth.weave_onto_mesh", icon="MOD_CLOTH")

        box = layout.box()
        box.label(text="Representation", icon="VOLUME_DATA")
        box.prop(s, "representation", text="")
        if s.representation != "curves":
            row = box.row(align=True)
            row.prop(s, "volume_law", text="")
            row.prop(s, "volume_shading", text="")
        box.operator("fibercloth.generate_swatch", icon="TEXTURE")
        row = box.row(align=True)
        row.prop(s, "noise_threshold")
        row.prop(s, "denoise")
        box.operator("fibercloth.setup_render", icon="CAMERA_DATA")

        box = layout.box()
        box.label(text="Bake", icon="RENDER_STILL")
        box.prop(s, "closure")
        if s.closure == "fitted":
            box.prop(s, "fiber_shading")
            box.prop(s, "quality")
            try:
                cached = table_location(
                    BakeInputs(
                        s.fiber_type,
                        s.dye_name(),
                        s.depth_of_shade_fraction(),
                        s.section_name(),
                        s.bake_quality(),
                        cache_dir=cache_folder(),
                    )
                ).path.exists()
            except ValueError as error:
                box.label(text=str(error), icon="ERROR")
            else:
                box.label(
                    text="Table cached: builds reuse it"
                    if cached
                    else f"Not baked yet: {QUALITY_LEVELS[s.bake_quality()].estimate} "
                    "on first build",
                    icon="CHECKMARK" if cached else "TIME",
                )
            row = box.row(align=True)
            row.operator("fibercloth.bake", icon="SHADING_RENDERED")
            row.operator("fibercloth.bake_scene", icon="SCENE_DATA")


CLASSES = (VIEW3D_PT_fibercloth,)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
