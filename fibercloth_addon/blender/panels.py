"""The "FiberCloth" tab of the 3D viewport sidebar (N-panel), laid out as the data
flows: fiber, dye, yarn, cloth, representation, bake."""

from __future__ import annotations

import bpy

from ..core.base.errors import InputError
from ..core.fiber.dyes import absorption_coefficient, get_dye
from ..core.fiber.fibers import get_fiber
from ..core.optics.baking import BakeInputs, table_location
from ..core.optics.quality import QUALITY_LEVELS
from ..core.presets.settings import YARN_SETTINGS
from ..core.textile.design.looks import MAIN
from ..core.textile.design.sequence import parse_sequence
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
        box.prop(s, "colour_spread")
        box.label(
            text=f"{fiber.diameter_um:g} um, IOR {fiber.ior_parallel:g} / "
            f"{fiber.ior_perpendicular:g}, facets {fiber.microfacet_angle_deg:g} deg"
        )

        box = layout.box()
        box.label(text="Dye", icon="COLOR")
        box.prop(s, "dye")
        row = box.row(align=True)
        row.enabled = s.dye_name() is not None
        row.prop(s, "depth_of_shade")
        row.prop(s, "shade_spread")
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
        for name in YARN_SETTINGS:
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
        draw_design(box, s)
        box.prop(s, "use_knit")
        if s.use_knit:
            col = box.column(align=True)
            col.prop(s, "knit_pattern")
            if s.knit_pattern == "chart":
                col.prop(s, "knit_chart")
            for name in (
                "wales_per_cm",
                "courses_per_cm",
                "knit_tex",
                "knit_packing",
                "knit_free_packing",
            ):
                col.prop(s, name)
        row = box.row(align=True)
        row.operator("fibercloth.weave_onto_mesh", icon="MOD_CLOTH")
        shot = row.row(align=True)
        shot.active = s.representation != "curves"  # a shot plans volumes; curves follow
        shot.prop(s, "whole_shot", toggle=True)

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


class FIBERCLOTH_UL_looks(bpy.types.UIList):
    """The design's named looks: name, colour, fiber and dye (a blend: its components)."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname):
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False)
        sub = row.row()
        sub.ui_units_x = 1.2
        sub.prop(item, "preview", text="")
        if item.blend:
            row.prop(item, "blend", text="")
            return
        row.prop(item, "fiber_type", text="")
        row.prop(item, "dye", text="")


STRIP_UNITS = 12.0  # width of a sequence's colour strip (UI units)
MAX_STRIP_ENTRIES = 32


def draw_design(layout: bpy.types.UILayout, s) -> None:
    """The cloth's design: named looks, and the warp's and the weft's colour sequences
    (a weft knit's courses: the weft's only) each with a strip of its colours, or the
    error that refuses it."""
    box = layout.box()
    box.label(text="Design: warp and weft looks", icon="COLOR")
    row = box.row()
    row.template_list("FIBERCLOTH_UL_looks", "", s, "looks", s, "looks_index", rows=2)
    col = row.column(align=True)
    col.operator("fibercloth.look_add", text="", icon="ADD")
    col.operator("fibercloth.look_remove", text="", icon="REMOVE")
    if 0 <= s.looks_index < len(s.looks):
        look = s.looks[s.looks_index]
        box.prop(look, "blend")
        row = box.row(align=True)
        if look.blend:
            row.prop(look, "placement", text="")
        else:
            row.prop(look, "cross_section", text="")
            row.prop(look, "colour_spread", text="Fibers")
            sub = row.row(align=True)
            sub.enabled = look.dye_name() is not None
            sub.prop(look, "depth_of_shade")
            sub.prop(look, "shade_spread", text="Spread")
    looks = {look.name: look for look in s.looks}
    for part in ("weft",) if s.use_knit else ("warp", "weft"):
        row = box.row(align=True)
        row.prop(s, f"{part}_sequence", **({"text": "Courses"} if s.use_knit else {}))
        if not s.use_knit:
            op = row.operator("fibercloth.copy_sequence", text="", icon="ARROW_LEFTRIGHT")
            op.to_weft = part == "warp"
        text = getattr(s, f"{part}_sequence")
        if text.strip():
            draw_strip(box, text, part, s, looks)


def draw_strip(layout: bpy.types.UILayout, text: str, part: str, s, looks: dict) -> None:
    """One repeat of a sequence as colour swatches as wide as their counts."""
    try:
        sequence = parse_sequence(text, f"{part.capitalize()} sequence")
        missing = [n for n in sequence.names() if n != MAIN and n not in looks]
        if missing:
            raise InputError(f"{part} sequence: no look named {', '.join(missing)}")
    except InputError as error:
        layout.label(text=str(error), icon="ERROR")
        return
    strip = layout.row(align=True)
    for count, name in sequence.entries[:MAX_STRIP_ENTRIES]:
        cell = strip.row(align=True)
        cell.ui_units_x = max(0.3, STRIP_UNITS * count / sequence.repeat)
        owner, colour = (s, "dye_preview") if name == MAIN else (looks[name], "preview")
        cell.prop(owner, colour, text="")


CLASSES = (FIBERCLOTH_UL_looks, VIEW3D_PT_fibercloth)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
