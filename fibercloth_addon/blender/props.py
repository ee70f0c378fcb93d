"""Scene settings shown in the FiberCloth N-panel (``scene.fibercloth``)."""

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, PointerProperty

from ..core.dyes import DEPTH_OF_SHADE_UI_RANGE, DYES
from ..core.fibers import FIBER_LABELS, FIBERS
from ..core.weave import WEAVE_LABELS
from ..core.yarn import YarnSpec, default_yarn

NO_DYE = "NONE"
_YARN_DEFAULTS = default_yarn("silk")

FIBER_ITEMS = [(name, FIBER_LABELS[name], f"{FIBER_LABELS[name]}: {spec.diameter_um:g} um, "
                f"{spec.density_g_cm3:g} g/cm3, IOR {spec.ior_parallel:g}/{spec.ior_perpendicular:g}, "
                f"microfacet angle {spec.microfacet_angle_deg:g} deg")
               for name, spec in FIBERS.items()]
DYE_ITEMS = [(NO_DYE, "Undyed", "No dye: the fiber's own (negligible) absorption")] + [
    (name, dye.label, f"{dye.dye_class.capitalize()} dye, {dye.molar_mass_g_mol:g} g/mol, "
     f"peak {dye.bands[0].peak_nm:g} nm") for name, dye in DYES.items()]


def _apply_fiber_yarn(settings: "FiberClothSettings", _context: bpy.types.Context) -> None:
    """On a new fiber type, load its typical yarn construction into the panel."""
    yarn = default_yarn(settings.fiber_type)
    settings.plies, settings.fibers_per_ply = yarn.plies, yarn.fibers_per_ply
    settings.ply_pitch, settings.fiber_pitch = yarn.ply_pitch_m, yarn.fiber_pitch_m


class FiberClothSettings(bpy.types.PropertyGroup):
    """What the next Generate builds: fiber, dye and yarn construction."""

    fiber_type: EnumProperty(name="Fiber", items=FIBER_ITEMS, default="silk", update=_apply_fiber_yarn,
                             description="Fiber type; its measured diameter, density, "
                                         "refractive indices and roughness are used, and its "
                                         "typical yarn construction is loaded below")
    dye: EnumProperty(name="Dye", items=DYE_ITEMS, default="disperse_orange_3",
                      description="Dye applied to the fiber")
    depth_of_shade: FloatProperty(
        name="Depth of Shade", subtype="PERCENTAGE", default=1.0,
        min=DEPTH_OF_SHADE_UI_RANGE[0] * 100, max=DEPTH_OF_SHADE_UI_RANGE[1] * 100,
        precision=2, description="Grams of dye per 100 g of fiber: 0.1 % is a pale "
                                 "shade, 4 % a deep one")
    plies: IntProperty(name="Plies", default=_YARN_DEFAULTS.plies, min=1, max=16,
                       description="Number of plies twisted into the yarn")
    fibers_per_ply: IntProperty(name="Fibers per Ply", default=_YARN_DEFAULTS.fibers_per_ply,
                                min=1, max=2000, description="Fibers in each ply")
    ply_pitch: FloatProperty(name="Ply Twist Pitch", subtype="DISTANCE", unit="LENGTH",
                             default=_YARN_DEFAULTS.ply_pitch_m, min=1e-5, max=1.0,
                             precision=5, description="Yarn length of one full ply turn")
    fiber_pitch: FloatProperty(name="Fiber Twist Pitch", subtype="DISTANCE", unit="LENGTH",
                               default=_YARN_DEFAULTS.fiber_pitch_m, min=1e-5, max=1.0,
                               precision=5, description="Ply length of one full fiber turn")
    handedness: EnumProperty(name="Twist", items=[("S", "S", "S twist"), ("Z", "Z", "Z twist")],
                             default=_YARN_DEFAULTS.handedness)
    weave_pattern: EnumProperty(
        name="Weave", default="plain", description="Weave pattern of the swatch",
        items=[(name, label, f"{label} weave") for name, label in WEAVE_LABELS.items()])
    warps: IntProperty(name="Warp Yarns", default=4, min=1, max=64)
    wefts: IntProperty(name="Weft Yarns", default=4, min=1, max=64)
    volume_law: EnumProperty(
        name="Transmittance", default="gamma",
        items=[("gamma", "Gamma (structured)", "Mean and variance of extinction per voxel: "
                "fibers clump, so light passes gaps Beer-Lambert misses"),
               ("beer_lambert", "Beer-Lambert", "Mean extinction only (too opaque for fibers)")])
    volume_shading: EnumProperty(
        name="Shader", default="svm",
        items=[("svm", "Nodes", "Native shader nodes: fastest on CPU, runs on GPUs"),
               ("osl", "OSL", "OSL script (CPU and OptiX; switches the scene to OSL)")])

    def dye_name(self) -> "str | None":
        """The dye registry name, or None when undyed."""
        return None if self.dye == NO_DYE else self.dye

    def depth_of_shade_fraction(self) -> float:
        """Depth of shade as a fraction (the core's unit)."""
        return self.depth_of_shade / 100.0

    def yarn_spec(self) -> YarnSpec:
        """The validated ``YarnSpec`` these settings describe (the fiber type's
        typical yarn for everything the panel does not show)."""
        return default_yarn(self.fiber_type, plies=self.plies, fibers_per_ply=self.fibers_per_ply,
                            ply_pitch_m=self.ply_pitch, fiber_pitch_m=self.fiber_pitch,
                            handedness=self.handedness)


CLASSES = (FiberClothSettings,)

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register() -> None:
    _register_classes()
    bpy.types.Scene.fibercloth = PointerProperty(type=FiberClothSettings)


def unregister() -> None:
    del bpy.types.Scene.fibercloth
    _unregister_classes()
