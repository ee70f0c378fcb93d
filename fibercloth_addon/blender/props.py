"""Scene settings shown in the FiberCloth N-panel (``scene.fibercloth``)."""

import json

import bpy
import numpy as np
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core.base.errors import InputError
from ..core.base.options import (
    CLOSURES,
    FIBER_SHADINGS,
    REPRESENTATIONS,
    VOLUME_LAWS,
    VOLUME_SHADINGS,
    enum_items,
)
from ..core.fiber.crosssection import cross_sections
from ..core.fiber.dyes import (
    DEPTH_OF_SHADE_UI_RANGE,
    DYES,
    absorption_coefficient,
    depth_of_shade_from_percent,
    depth_of_shade_percent,
)
from ..core.fiber.fibers import FIBER_TYPES, own_cross_section
from ..core.presets.schema import Preset, default_preset
from ..core.presets.settings import (
    CHART,
    fiber_yarn_settings,
    look_settings,
    preset_from_settings,
    yarn_spec,
)
from ..core.textile.design.looks import (
    MAIN,
    MAX_COLOUR_SPREAD,
    MAX_SHADE_SPREAD,
    blend_text,
    parse_blend,
)
from ..core.textile.fabric import Fabric
from ..core.textile.knit import KNIT_CHARTS, KNIT_PATTERNS, Knit
from ..core.textile.weave import WEAVE_LABELS
from ..core.textile.yarn import MAX_DIAMETER_SPREAD, YarnSpec, default_yarn
from .preferences import QUALITY_ITEMS, default_quality

NO_DYE = "NONE"
OWN_SECTION = "OWN"
SECTION_ITEMS = [(OWN_SECTION, "Fiber's Own", "The cross-section measured for this fiber type")] + [
    (name, name.replace("_", " ").title(), f"Cross-section profile {name}")
    for name in cross_sections()
]
FROM_PREFERENCES = "PREFERENCES"
# The properties that hold the look (``core.presets.settings``; the rest are the UI's own).
LOOK_SETTINGS = tuple(look_settings(default_preset()))
_YARN_DEFAULTS = default_yarn("silk")

FIBER_ITEMS = [
    (
        name,
        t.label,
        f"{t.label}: {t.spec.diameter_um:g} um, {t.spec.density_g_cm3:g} g/cm3, "
        f"IOR {t.spec.ior_parallel:g}/{t.spec.ior_perpendicular:g}, "
        f"microfacet angle {t.spec.microfacet_angle_deg:g} deg",
    )
    for name, t in FIBER_TYPES.items()
]
DYE_ITEMS = [(NO_DYE, "Undyed", "No dye: the fiber's own (negligible) absorption")] + [
    (
        name,
        dye.label,
        f"{dye.dye_class.capitalize()} dye, {dye.molar_mass_g_mol:g} g/mol, "
        f"peak {dye.bands[0].peak_nm:g} nm",
    )
    for name, dye in DYES.items()
]


def _apply_fiber_yarn(settings: "FiberClothSettings", _context: bpy.types.Context) -> None:
    """On a new fiber type, load its typical yarn construction into the panel."""
    settings.set_values(fiber_yarn_settings(settings.fiber_type))


def _single(value: float) -> float:
    """A single-precision property value at the 7 digits it holds."""
    return float(f"{value:.7g}")


def _dye_preview(settings: "FiberClothSettings | FiberClothLook") -> tuple[float, float, float]:
    """Linear RGB transmitted through one fiber's mean chord: the dye's colour (a
    blend's: its components' by mass; grey while its text is refused)."""
    if getattr(settings, "blend", ""):
        return _blend_preview(settings)
    if settings.dye_name() is None:
        return (1.0, 1.0, 1.0)
    fraction = depth_of_shade_from_percent(_single(settings.depth_of_shade), "Depth of Shade")
    absorption = absorption_coefficient(settings.dye_name(), fraction, settings.fiber_type)
    return absorption.transmitted_rgb()


def depth_of_shade_property() -> FloatProperty:
    """The depth of shade (percent) the panel and each named look set."""
    return FloatProperty(
        name="Depth of Shade",
        subtype="PERCENTAGE",
        default=1.0,
        min=depth_of_shade_percent(DEPTH_OF_SHADE_UI_RANGE[0]),
        max=depth_of_shade_percent(DEPTH_OF_SHADE_UI_RANGE[1]),
        precision=2,
        description="Grams of dye per 100 g of fiber: 0.1 % is a pale shade, 4 % a deep one",
    )


def _spread_property(name: str, most: float, description: str) -> FloatProperty:
    """A spread in percent (the standard deviation of a logarithm), 0 to ``most``."""
    return FloatProperty(
        name=name,
        subtype="PERCENTAGE",
        default=0.0,
        min=0.0,
        max=100.0 * most,
        precision=1,
        description=description,
    )


def shade_spread_property() -> FloatProperty:
    """The yarn-to-yarn spread of the depth of shade (percent), the panel's and a look's."""
    return _spread_property(
        "Shade Spread",
        MAX_SHADE_SPREAD,
        "Yarn-to-yarn spread of the depth of shade (standard deviation of its "
        "logarithm; about 15 % for a streaky denim): each yarn dyed at one of five depths "
        "standing for it, each its own table and material",
    )


def colour_spread_property() -> FloatProperty:
    """The fiber-to-fiber spread of absorption (percent), the panel's and a look's."""
    return _spread_property(
        "Colour Spread",
        MAX_COLOUR_SPREAD,
        "Fiber-to-fiber spread of colour (standard deviation of the logarithm "
        "of each fiber's absorption, its mean kept): a natural fiber's uneven dye uptake "
        "and pigment, about 10-20 % for cotton and wool; 0 for filaments",
    )


def _blend_preview(look: "FiberClothLook") -> tuple[float, float, float]:
    """A blend's preview: its components' previews weighted by mass."""
    panel = look.id_data.fibercloth
    try:
        components = parse_blend(look.blend, "Blend")
    except InputError:
        return (0.5, 0.5, 0.5)
    named = {other.name: other for other in panel.looks if not other.blend}
    mixed = np.zeros(3)
    for name, fraction in components:
        source = panel if name == MAIN else named.get(name)
        if source is None:
            return (0.5, 0.5, 0.5)
        mixed += fraction * np.array(_dye_preview(source))
    return tuple(float(x) for x in mixed)


class FiberClothLook(bpy.types.PropertyGroup):
    """A named look of the cloth's design (its yarn: the fiber's typical one, or the
    preset's as JSON); its name is what sequences call it."""

    fiber_type: EnumProperty(name="Fiber", items=FIBER_ITEMS, default="cotton")
    dye: EnumProperty(name="Dye", items=DYE_ITEMS, default=NO_DYE)
    depth_of_shade: depth_of_shade_property()
    cross_section: EnumProperty(name="Cross-Section", items=SECTION_ITEMS)
    shade_spread: shade_spread_property()
    colour_spread: colour_spread_property()
    yarn: StringProperty(name="Yarn", default="{}", options={"HIDDEN"})
    blend: StringProperty(
        name="Blend",
        default="",
        description="Spin this look from other looks' fibers, percent by mass: e.g. "
        "'70 main, 30 ecru' (empty: a look of its own fiber and dye)",
    )
    placement: EnumProperty(
        name="Placement",
        items=[
            ("random", "Intimate", "Each fiber drawn from a component by its share"),
            ("core_sheath", "Core / Sheath", "The first component's fibers at the core"),
        ],
        default="random",
    )
    preview: FloatVectorProperty(
        name="Colour", subtype="COLOR", size=3, get=_dye_preview, description="Its dye's hue"
    )

    def dye_name(self) -> "str | None":
        return None if self.dye == NO_DYE else self.dye

    def block(self) -> dict:
        """The look as a preset's named look (``schema.look_dict`` form)."""
        if self.blend.strip():
            components = dict(parse_blend(self.blend, f"look {self.name!r} Blend"))
            return {"blend": {"components": components, "placement": self.placement}}
        section = own_cross_section(self.fiber_type) if self.cross_section == OWN_SECTION else None
        dye = self.dye_name()
        return {
            "fiber": {
                "type": self.fiber_type,
                "cross_section": section or self.cross_section,
                "colour_spread_percent": _single(self.colour_spread),
            },
            "dye": None
            if dye is None
            else {
                "name": dye,
                "depth_of_shade_percent": _single(self.depth_of_shade),
                "spread_percent": _single(self.shade_spread),
            },
            "yarn": json.loads(self.yarn or "{}"),
        }

    def set_block(self, name: str, block: dict) -> None:
        """Set from a preset's named look."""
        self.name = name
        if "blend" in block:
            self.blend = blend_text(tuple(block["blend"]["components"].items()))
            self.placement = block["blend"]["placement"]
            return
        self.blend = ""
        self.fiber_type = block["fiber"]["type"]
        section = block["fiber"].get("cross_section")
        own = section in (None, own_cross_section(self.fiber_type))
        self.cross_section = OWN_SECTION if own else section
        self.colour_spread = block["fiber"].get("colour_spread_percent", 0.0)
        self.dye = NO_DYE if block["dye"] is None else block["dye"]["name"]
        if block["dye"] is not None:
            self.depth_of_shade = block["dye"]["depth_of_shade_percent"]
            self.shade_spread = block["dye"].get("spread_percent", 0.0)
        self.yarn = json.dumps(block.get("yarn", {}))


class FiberClothSettings(bpy.types.PropertyGroup):
    """What the next Generate builds: fiber, dye and yarn construction."""

    fiber_type: EnumProperty(
        name="Fiber",
        items=FIBER_ITEMS,
        default="silk",
        update=_apply_fiber_yarn,
        description="Fiber type; its measured diameter, density, "
        "refractive indices and roughness are used, and its "
        "typical yarn construction is loaded below",
    )
    dye: EnumProperty(
        name="Dye",
        items=DYE_ITEMS,
        default="disperse_orange_3",
        description="Dye applied to the fiber",
    )
    depth_of_shade: depth_of_shade_property()
    plies: IntProperty(
        name="Plies",
        default=_YARN_DEFAULTS.plies,
        min=1,
        max=16,
        description="Number of plies twisted into the yarn",
    )
    fibers_per_ply: IntProperty(
        name="Fibers per Ply",
        default=_YARN_DEFAULTS.fibers_per_ply,
        min=1,
        max=2000,
        description="Fibers in each ply",
    )
    ply_pitch: FloatProperty(
        name="Ply Twist Pitch",
        subtype="DISTANCE",
        unit="LENGTH",
        default=_YARN_DEFAULTS.ply_pitch_m,
        min=1e-5,
        max=1.0,
        precision=5,
        description="Yarn length of one full ply turn",
    )
    fiber_pitch: FloatProperty(
        name="Fiber Twist Pitch",
        subtype="DISTANCE",
        unit="LENGTH",
        default=_YARN_DEFAULTS.fiber_pitch_m,
        min=1e-5,
        max=1.0,
        precision=5,
        description="Ply length of one full fiber turn",
    )
    diameter_spread: FloatProperty(
        name="Diameter Spread",
        subtype="FACTOR",
        default=_YARN_DEFAULTS.diameter_spread,
        min=0.0,
        max=MAX_DIAMETER_SPREAD,
        precision=3,
        description="Yarn-to-yarn spread of diameter (standard deviation of its logarithm: "
        "0.03 an even commercial yarn, 0.1 a slubby hand-spun one); the mean tex is kept",
    )
    handedness: EnumProperty(
        name="Twist",
        items=[("S", "S", "S twist"), ("Z", "Z", "Z twist")],
        default=_YARN_DEFAULTS.handedness,
    )
    weave_pattern: EnumProperty(
        name="Weave",
        default="plain",
        description="Weave pattern of the swatch",
        items=[(name, label, f"{label} weave") for name, label in WEAVE_LABELS.items()],
    )
    warps: IntProperty(name="Warp Yarns", default=4, min=1, max=64)
    wefts: IntProperty(name="Weft Yarns", default=4, min=1, max=64)
    use_fabric: BoolProperty(
        name="Textile Units",
        default=False,
        description="Lay the cloth out from thread densities and yarn tex (Peirce's "
        "geometry) instead of spacing the yarns by their own radius",
    )
    ends_per_cm: FloatProperty(
        name="Ends/cm",
        default=Fabric.ends_per_cm,
        min=1.0,
        max=300.0,
        description="Warp yarns per cm",
    )
    picks_per_cm: FloatProperty(
        name="Picks/cm",
        default=Fabric.picks_per_cm,
        min=1.0,
        max=300.0,
        description="Weft yarns per cm",
    )
    warp_tex: FloatProperty(
        name="Warp tex",
        default=Fabric.warp_tex,
        min=0.1,
        max=1000.0,
        description="Warp yarn linear density, g per km (denier / 9)",
    )
    weft_tex: FloatProperty(
        name="Weft tex",
        default=Fabric.weft_tex,
        min=0.1,
        max=1000.0,
        description="Weft yarn linear density, g per km (denier / 9)",
    )
    yarn_packing: FloatProperty(
        name="Packing",
        default=Fabric.packing,
        min=0.1,
        max=0.91,
        description="Fraction of a yarn's cross-section its fibers fill",
    )
    flattening: FloatProperty(
        name="Flattening",
        default=Fabric.flattening,
        min=1.0,
        max=4.0,
        description="Width / height of a yarn in the fabric before neighbours limit it",
    )
    use_knit: BoolProperty(
        name="Knitted",
        default=False,
        description="Knit the cloth (weft knit, courses along the mesh's U) instead of "
        "weaving it when it is laid on a mesh",
    )
    knit_pattern: EnumProperty(
        name="Stitch",
        items=[(p, p.replace("_", " ").capitalize(), f"{p} knit") for p in KNIT_PATTERNS]
        + [(CHART, "Chart", "Knit and purl stitches from the Chart below")],
        default="stockinette",
        update=lambda self, _context: self.show_pattern_chart(),
    )
    knit_chart: StringProperty(
        name="Chart",
        description="Stitch chart: rows of K (knit) and P (purl) split by '/', from the "
        "first course up, each from the first wale, repeated (e.g. KKPP a 2x2 rib, "
        "KP/PK seed stitch, KKPP/KKPP/PPKK/PPKK a basketweave)",
        default=KNIT_CHARTS["stockinette"],
    )
    wales_per_cm: FloatProperty(
        name="Wales/cm",
        default=Knit.wales_per_cm,
        min=0.5,
        max=60.0,
        description="Loop columns per cm",
    )
    courses_per_cm: FloatProperty(
        name="Courses/cm",
        default=Knit.courses_per_cm,
        min=0.5,
        max=80.0,
        description="Loop rows per cm",
    )
    knit_tex: FloatProperty(
        name="Knit tex",
        default=Knit.tex,
        min=0.1,
        max=1000.0,
        description="Knitting yarn linear density, g per km",
    )
    knit_packing: FloatProperty(
        name="Knit Packing",
        default=Knit.packing,
        min=0.1,
        max=0.91,
        description="Fraction of the knitting yarn's cross-section its fibers fill where "
        "loops press it (the loop is shaped for this yarn)",
    )
    knit_free_packing: FloatProperty(
        name="Free Packing",
        default=Knit.free_packing,
        min=0.1,
        max=0.91,
        description="Fraction the knitting yarn's fibers fill where nothing presses them: "
        "lower is bulkier, the yarn spreading wider between its neighbours",
    )
    dye_preview: FloatVectorProperty(
        name="Colour",
        subtype="COLOR",
        size=3,
        get=_dye_preview,
        description="Light through one dyed fiber (mean chord): the dye's hue",
    )
    shade_spread: shade_spread_property()
    colour_spread: colour_spread_property()
    looks: CollectionProperty(type=FiberClothLook, name="Looks")
    looks_index: IntProperty(name="Look", default=0, min=0)
    warp_sequence: StringProperty(
        name="Warp",
        default="",
        description="The warp's colour sequence over the looks, repeated across the cloth: "
        "e.g. '8 main, 8 white' ('main' is the look above; empty: all main)",
    )
    weft_sequence: StringProperty(
        name="Weft",
        default="",
        description="The weft's colour sequence over the looks (as the warp's)",
    )
    yarn_overrides: StringProperty(
        name="Yarn Overrides",
        default="{}",
        options={"HIDDEN"},
        description="JSON of yarn parameters from a preset that the panel does not show",
    )
    cross_section: EnumProperty(
        name="Cross-Section",
        items=SECTION_ITEMS,
        default=OWN_SECTION,
        description="Fiber cross-section profile traced by the bake",
    )
    closure: EnumProperty(name="Closure", default="fitted", items=enum_items(CLOSURES))
    fiber_shading: EnumProperty(
        name="Fiber Shader", default="svm", items=enum_items(FIBER_SHADINGS)
    )
    quality: EnumProperty(
        name="Bake Quality",
        items=[
            (
                FROM_PREFERENCES,
                "Preferences' Default",
                "The default bake quality set in the add-on preferences",
            )
        ]
        + QUALITY_ITEMS,
        default=FROM_PREFERENCES,
        description="Rays traced for the fiber's scattering table",
    )
    representation: EnumProperty(
        name="Representation", default="curves", items=enum_items(REPRESENTATIONS)
    )
    volume_law: EnumProperty(name="Transmittance", default="gamma", items=enum_items(VOLUME_LAWS))
    volume_shading: EnumProperty(name="Shader", default="svm", items=enum_items(VOLUME_SHADINGS))
    whole_shot: BoolProperty(
        name="Whole Shot",
        description="Weave onto Mesh as Automatic or Volume: plan detail over the scene's "
        "frame range (each tile as fine as any frame's camera needs) and voxelize the "
        "volumes on every frame's mesh, so they follow it (one VDB per frame)",
        default=False,
    )
    noise_threshold: FloatProperty(
        name="Noise Threshold",
        description="Frame for Render: each pixel stops sampling at this noise (Cycles' "
        "adaptive sampling; 0: every pixel takes the scene's samples)",
        default=0.01,
        min=0.0,
        max=1.0,
        precision=3,
    )
    denoise: BoolProperty(
        name="Denoise",
        description="Frame for Render: denoise the render (OpenImageDenoise)",
        default=True,
    )

    def show_pattern_chart(self) -> None:
        """A named stitch pattern chosen: its chart in Chart, to start an edit from."""
        if self.knit_pattern in KNIT_CHARTS:
            self.knit_chart = KNIT_CHARTS[self.knit_pattern]

    def dye_name(self) -> "str | None":
        """The dye registry name, or None when undyed."""
        return None if self.dye == NO_DYE else self.dye

    def depth_of_shade_fraction(self) -> float:
        """Depth of shade as a fraction (the core's unit)."""
        return depth_of_shade_from_percent(_single(self.depth_of_shade), "Depth of Shade")

    def bake_quality(self) -> str:
        """The bake quality to use: the panel's, or the add-on preferences' default."""
        return self.quality if self.quality != FROM_PREFERENCES else default_quality()

    def section_name(self) -> "str | None":
        """The chosen cross-section, or None for the fiber's own."""
        return None if self.cross_section == OWN_SECTION else self.cross_section

    def values(self) -> dict[str, object]:
        """The look settings (``core.presets.settings``) these properties hold: the
        panel's sentinels as None, float properties at the 7 digits they hold."""
        values = {name: getattr(self, name) for name in LOOK_SETTINGS if name != "looks"}
        values.update(
            {name: _single(v) for name, v in values.items() if isinstance(v, float)},
            looks={look.name: look.block() for look in self.looks},
            cross_section=self.section_name(),
            dye=self.dye_name(),
            quality=self.bake_quality(),
            yarn_overrides=json.loads(self.yarn_overrides or "{}"),
        )
        return values

    def set_values(self, values: dict[str, object]) -> None:
        """Set the properties from look settings (None: the panel's sentinel; an unset
        depth of shade keeps the panel's)."""
        sentinels = {"cross_section": OWN_SECTION, "dye": NO_DYE}
        for name, value in values.items():
            if name == "looks":
                self.looks.clear()
                for look_name, block in value.items():
                    self.looks.add().set_block(look_name, block)
                continue
            if name == "yarn_overrides":
                value = json.dumps(value)
            elif value is None and name in sentinels:
                value = sentinels[name]
            elif value is None:
                continue
            setattr(self, name, value)

    def to_preset(self, name: str = "panel") -> Preset:
        """These settings as a preset, the value every operator builds from; float
        properties are single precision, so they are read back at 7 significant digits
        (a preset survives the panel exactly)."""
        return preset_from_settings(self.values(), name, {"depth_of_shade": "Depth of Shade"})

    def apply_preset(self, preset: Preset) -> None:
        """Load a preset into these settings (the fiber first: it resets the yarn)."""
        values = look_settings(preset)
        self.fiber_type = values.pop("fiber_type")
        self.set_values(values)

    def yarn_spec(self) -> YarnSpec:
        """The validated ``YarnSpec`` these settings describe (the fiber type's
        typical yarn for everything the panel does not show)."""
        return yarn_spec(self.values())


CLASSES = (FiberClothLook, FiberClothSettings)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register() -> None:
    _register_classes()
    bpy.types.Scene.fibercloth = PointerProperty(type=FiberClothSettings)


def unregister() -> None:
    del bpy.types.Scene.fibercloth
    _unregister_classes()
