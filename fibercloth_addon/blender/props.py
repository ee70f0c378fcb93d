"""Scene settings shown in the FiberCloth N-panel (``scene.fibercloth``)."""

import json

import bpy
import numpy as np
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core.base.options import (
    CLOSURES,
    FIBER_SHADINGS,
    REPRESENTATIONS,
    VOLUME_LAWS,
    VOLUME_SHADINGS,
    enum_items,
)
from ..core.fiber.crosssection import cross_sections
from ..core.fiber.dyes import DEPTH_OF_SHADE_UI_RANGE, DYES
from ..core.fiber.fibers import FIBER_TYPES, own_cross_section
from ..core.presets.schema import Preset
from ..core.textile.fabric import Fabric
from ..core.textile.knit import KNIT_PATTERNS, Knit
from ..core.textile.weave import WEAVE_LABELS
from ..core.textile.yarn import YarnSpec, default_yarn
from .preferences import QUALITY_ITEMS, default_quality

NO_DYE = "NONE"
OWN_SECTION = "OWN"
SECTION_ITEMS = [(OWN_SECTION, "Fiber's Own", "The cross-section measured for this fiber type")] + [
    (name, name.replace("_", " ").title(), f"Cross-section profile {name}")
    for name in cross_sections()
]
FROM_PREFERENCES = "PREFERENCES"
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
    yarn = default_yarn(settings.fiber_type)
    settings.yarn_overrides = "{}"
    settings.plies, settings.fibers_per_ply = yarn.plies, yarn.fibers_per_ply
    settings.ply_pitch, settings.fiber_pitch = yarn.ply_pitch_m, yarn.fiber_pitch_m


# Panel property -> Fabric field.
FABRIC_PROPERTIES = {
    "ends_per_cm": "ends_per_cm",
    "picks_per_cm": "picks_per_cm",
    "warp_tex": "warp_tex",
    "weft_tex": "weft_tex",
    "yarn_packing": "packing",
    "flattening": "flattening",
}


# Panel property -> Knit field.
KNIT_PROPERTIES = {
    "wales_per_cm": "wales_per_cm",
    "courses_per_cm": "courses_per_cm",
    "knit_tex": "tex",
    "knit_packing": "packing",
}


def _single(value: float) -> float:
    """A single-precision property value at the 7 digits it holds."""
    return float(f"{value:.7g}")


def _dye_preview(settings: "FiberClothSettings") -> tuple[float, float, float]:
    """Linear RGB transmitted through one fiber's mean chord: the dye's colour."""
    from ..core.fiber.dyes import absorption_coefficient

    if settings.dye_name() is None:
        return (1.0, 1.0, 1.0)
    a = absorption_coefficient(
        settings.dye_name(), settings.depth_of_shade_fraction(), settings.fiber_type
    )
    return tuple(float(x) for x in np.exp(-a.rgb * a.rgb_path_length_m))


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
    depth_of_shade: FloatProperty(
        name="Depth of Shade",
        subtype="PERCENTAGE",
        default=1.0,
        min=DEPTH_OF_SHADE_UI_RANGE[0] * 100,
        max=DEPTH_OF_SHADE_UI_RANGE[1] * 100,
        precision=2,
        description="Grams of dye per 100 g of fiber: 0.1 % is a pale shade, 4 % a deep one",
    )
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
        items=[(p, p.replace("_", " ").capitalize(), f"{p} knit") for p in KNIT_PATTERNS],
        default="stockinette",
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
        description="Fraction of the knitting yarn's cross-section its fibers fill",
    )
    dye_preview: FloatVectorProperty(
        name="Colour",
        subtype="COLOR",
        size=3,
        get=_dye_preview,
        description="Light through one dyed fiber (mean chord): the dye's hue",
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
    closure: EnumProperty(name="Shading", default="fitted", items=enum_items(CLOSURES))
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

    def dye_name(self) -> "str | None":
        """The dye registry name, or None when undyed."""
        return None if self.dye == NO_DYE else self.dye

    def depth_of_shade_fraction(self) -> float:
        """Depth of shade as a fraction (the core's unit)."""
        return self.depth_of_shade / 100.0

    def bake_quality(self) -> str:
        """The bake quality to use: the panel's, or the add-on preferences' default."""
        return self.quality if self.quality != FROM_PREFERENCES else default_quality()

    def section_name(self) -> "str | None":
        """The chosen cross-section, or None for the fiber's own."""
        return None if self.cross_section == OWN_SECTION else self.cross_section

    def to_preset(self, name: str = "panel") -> Preset:
        """These settings as a preset, the value every operator builds from; float
        properties are single precision, so they are read back at 7 significant digits
        (a preset survives the panel exactly)."""
        return Preset(
            name=name,
            fiber_type=self.fiber_type,
            cross_section=self.section_name() or own_cross_section(self.fiber_type),
            dye=self.dye_name(),
            depth_of_shade=_single(self.depth_of_shade) / 100.0 if self.dye_name() else 0.0,
            yarn=self.yarn_spec(),
            weave=self.weave_pattern,
            warps=self.warps,
            wefts=self.wefts,
            fabric=self.fabric(),
            knit=self.knit(),
            representation=self.representation,
            closure=self.closure,
            quality=self.bake_quality(),
            fiber_shading=self.fiber_shading,
            volume_law=self.volume_law,
            volume_shading=self.volume_shading,
        )

    def apply_preset(self, preset: Preset) -> None:
        """Load a preset into these settings (the fiber first: it resets the yarn)."""
        self.fiber_type = preset.fiber_type
        own = preset.cross_section == own_cross_section(preset.fiber_type)
        self.cross_section = OWN_SECTION if own else preset.cross_section
        self.dye = preset.dye or NO_DYE
        if preset.dye:
            self.depth_of_shade = preset.depth_of_shade * 100.0
        y = preset.yarn
        shown = {"plies", "fibers_per_ply", "ply_pitch_m", "fiber_pitch_m", "handedness"}
        base = default_yarn(preset.fiber_type).as_dict()
        self.yarn_overrides = json.dumps(
            {k: v for k, v in y.as_dict().items() if k not in shown and base[k] != v}
        )
        self.plies, self.fibers_per_ply = y.plies, y.fibers_per_ply
        self.ply_pitch, self.fiber_pitch, self.handedness = (
            y.ply_pitch_m,
            y.fiber_pitch_m,
            y.handedness,
        )
        self.weave_pattern, self.warps, self.wefts = preset.weave, preset.warps, preset.wefts
        self.use_fabric = self._load(FABRIC_PROPERTIES, preset.fabric)
        self.use_knit = self._load(KNIT_PROPERTIES, preset.knit)
        if preset.knit is not None:
            self.knit_pattern = preset.knit.pattern
        self.representation, self.closure, self.quality = (
            preset.representation,
            preset.closure,
            preset.quality,
        )
        self.fiber_shading, self.volume_law = preset.fiber_shading, preset.volume_law
        self.volume_shading = preset.volume_shading

    def fabric(self) -> "Fabric | None":
        """The fabric in textile units these settings describe (None unless enabled)."""
        if not self.use_fabric:
            return None
        return Fabric(self.weave_pattern, **self._read(FABRIC_PROPERTIES))

    def knit(self) -> "Knit | None":
        """The weft knit these settings describe (None unless enabled)."""
        if not self.use_knit:
            return None
        return Knit(self.knit_pattern, **self._read(KNIT_PROPERTIES))

    def _read(self, properties: dict[str, str]) -> dict[str, float]:
        """The fields ``properties`` (panel property -> field) name, at 7 digits."""
        return {field: _single(getattr(self, prop)) for prop, field in properties.items()}

    def _load(self, properties: dict[str, str], value: object) -> bool:
        """Set the panel properties from ``value``'s fields; whether there was one."""
        if value is None:
            return False
        for prop, field in properties.items():
            setattr(self, prop, getattr(value, field))
        return True

    def yarn_spec(self) -> YarnSpec:
        """The validated ``YarnSpec`` these settings describe (the fiber type's
        typical yarn for everything the panel does not show)."""
        return default_yarn(
            self.fiber_type,
            **json.loads(self.yarn_overrides or "{}"),
            plies=self.plies,
            fibers_per_ply=self.fibers_per_ply,
            ply_pitch_m=_single(self.ply_pitch),
            fiber_pitch_m=_single(self.fiber_pitch),
            handedness=self.handedness,
        )


CLASSES = (FiberClothSettings,)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register() -> None:
    _register_classes()
    bpy.types.Scene.fibercloth = PointerProperty(type=FiberClothSettings)


def unregister() -> None:
    del bpy.types.Scene.fibercloth
    _unregister_classes()
