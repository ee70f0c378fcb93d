"""Operators: thin wrappers over ``api`` with progress, undo and clear reports."""

from __future__ import annotations

import time

import bpy

from . import api
from .curves import polylines_from_curve_object


class _ProgressReporter:
    """Forwards fractions in [0, 1] to ``wm.progress_update`` (works headless too)."""

    def __init__(self, context: bpy.types.Context) -> None:
        self.wm = context.window_manager

    def __enter__(self) -> "_ProgressReporter":
        self.wm.progress_begin(0, 100)
        return self

    def __call__(self, fraction: float) -> None:
        self.wm.progress_update(int(100 * fraction))

    def __exit__(self, *exc: object) -> None:
        self.wm.progress_end()


def _use_osl_if_needed(context: bpy.types.Context, representation: str = "curves") -> None:
    """Switch the scene to OSL when the chosen shader is an OSL script."""
    s = context.scene.fibercloth
    if (s.volume_shading if representation == "volume" else s.fiber_shading) == "osl" and (
            representation == "volume" or s.closure == "fitted"):
        context.scene.cycles.shading_system = True


def _swatch_volume(s, yarn, weave, progress) -> bpy.types.Object:
    """The swatch as a volume from the panel settings ``s``."""
    return api.build_swatch_volume(s.fiber_type, s.dye_name(), s.depth_of_shade_fraction(), yarn, weave,
                                   law=s.volume_law, shading=s.volume_shading, progress=progress)


class FIBERCLOTH_OT_generate_yarn(bpy.types.Operator):
    """Build fiber-level yarn along the selected curve objects (or a straight default path
    at the 3D cursor) from the FiberCloth panel settings"""

    bl_idname = "fibercloth.generate_yarn"
    bl_label = "Generate Yarn"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = context.scene.fibercloth
        sources = [o for o in context.selected_objects if o.type == "CURVE"]
        try:
            jobs = [(f"{o.name}_fibers", polylines_from_curve_object(o)) for o in sources]
            if not jobs:
                jobs = [("FiberYarn", [api.default_path(origin=tuple(context.scene.cursor.location))])]
            created = []
            with _ProgressReporter(context) as progress:
                for index, (name, paths) in enumerate(jobs):
                    def step(f: float, index: int = index) -> None:
                        progress((index + f) / len(jobs))
                    created.append(api.generate_yarn(
                        paths, settings.fiber_type, settings.dye_name(),
                        settings.depth_of_shade_fraction(), settings.yarn_spec(), name,
                        progress=step, closure=settings.closure, quality=settings.bake_quality(),
                        cross_section=settings.section_name(), shading=settings.fiber_shading))
        except (ValueError, OSError) as error:
            self.report({"ERROR"}, f"Generate Yarn: {error}")
            return {"CANCELLED"}
        _use_osl_if_needed(context)
        points = sum(len(o.data.points) for o in created)
        self.report({"INFO"}, f"Generated {len(created)} yarn object(s), "
                              f"{sum(len(o.data.curves) for o in created)} fibers, {points} points")
        return {"FINISHED"}


class FIBERCLOTH_OT_generate_swatch(bpy.types.Operator):
    """Build a woven swatch of fiber-level yarn from the FiberCloth panel settings, as
    fiber curves, a volume, or whichever suits the camera distance (Representation)"""

    bl_idname = "fibercloth.generate_swatch"
    bl_label = "Generate Woven Swatch"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        s = context.scene.fibercloth
        try:
            yarn, weave = s.yarn_and_weave()
            representation = s.representation
            if representation == "auto":
                representation = api.choose_representation(s.fiber_type, weave.centre_m())
                self.report({"INFO"}, f"Automatic representation: {representation} (a fiber covers "
                                      f"{api.fiber_pixels(s.fiber_type, weave.centre_m()):.2g} px)")
            with _ProgressReporter(context) as progress:
                if representation == "volume":
                    objects = [_swatch_volume(s, yarn, weave, progress)]
                else:
                    objects = api.build_swatch(s.fiber_type, s.dye_name(), s.depth_of_shade_fraction(),
                                               yarn, weave, progress=progress, closure=s.closure,
                                               quality=s.bake_quality(), cross_section=s.section_name(),
                                               shading=s.fiber_shading)
        except (ValueError, RuntimeError, OSError) as error:
            self.report({"ERROR"}, f"Generate Woven Swatch: {error}")
            return {"CANCELLED"}
        _use_osl_if_needed(context, representation)
        fibers = sum(len(o.data.curves) for o in objects if o.type == "CURVES")
        self.report({"INFO"}, f"Generated swatch as {representation}: {len(objects)} object(s), {fibers} fibers")
        return {"FINISHED"}


class FIBERCLOTH_OT_bake(bpy.types.Operator):
    """Bake (or find in the cache) the scattering table of the current fiber, dye and
    cross-section, and fit the closure to it. In the UI it runs one incidence per
    timer tick with a progress bar; Esc cancels and leaves no cache entry"""

    bl_idname = "fibercloth.bake"
    bl_label = "Bake Fiber"
    bl_options = {"REGISTER", "UNDO"}          # it (re)builds the fitted material

    def _inputs(self, context: bpy.types.Context) -> tuple:
        s = context.scene.fibercloth
        return s.fiber_type, s.dye_name(), s.depth_of_shade_fraction(), s.section_name(), s.bake_quality()

    def execute(self, context: bpy.types.Context) -> set[str]:
        from ..core.bcsdf import bake
        fiber, dye, dos, section, quality = self._inputs(context)
        self._start = time.perf_counter()
        try:
            with _ProgressReporter(context) as progress:
                table = bake(fiber, dye, dos, cross_section=section, quality=quality, progress=progress)
        except (ValueError, RuntimeError, OSError) as error:
            self.report({"ERROR"}, f"Bake Fiber: {error}")
            return {"CANCELLED"}
        return self._finish(context, table)

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        from ..core.bcsdf import bake_steps
        fiber, dye, dos, section, quality = self._inputs(context)
        self._start = time.perf_counter()
        try:
            self._steps = bake_steps(fiber, dye, dos, cross_section=section, quality=quality)
        except ValueError as error:
            self.report({"ERROR"}, f"Bake Fiber: {error}")
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        wm = context.window_manager
        if event.type == "ESC":
            self._steps.close()
            self._stop(wm)
            self.report({"WARNING"}, "Bake Fiber: cancelled; nothing was cached")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            wm.progress_update(int(100 * next(self._steps)))
            return {"RUNNING_MODAL"}
        except StopIteration as done:
            self._stop(wm)
            return self._finish(context, done.value)
        except (ValueError, RuntimeError, OSError) as error:
            self._stop(wm)
            self.report({"ERROR"}, f"Bake Fiber: {error}")
            return {"CANCELLED"}

    def _stop(self, wm: bpy.types.WindowManager) -> None:
        wm.event_timer_remove(self._timer)
        wm.progress_end()

    def _finish(self, context: bpy.types.Context, table) -> set[str]:
        fiber, dye, dos, section, quality = self._inputs(context)
        try:
            material = api.fiber_material(fiber, dye, dos, "fitted", quality, section)
        except (ValueError, RuntimeError, OSError) as error:
            self.report({"ERROR"}, f"Bake Fiber: {error}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Bake {table.meta['cache']} ({time.perf_counter() - self._start:.1f} s); "
                              f"{material.name}: fit error {material['fibercloth_fit_error']:.3f} "
                              f"(physical {material['fibercloth_default_error']:.3f})")
        return {"FINISHED"}


class FIBERCLOTH_OT_generate_swatch_volume(bpy.types.Operator):
    """Build the woven swatch as a structured volume: its fibers voxelized into
    mean/variance extinction grids (OpenVDB) shaded with the gamma law, for cloth seen
    from a distance"""

    bl_idname = "fibercloth.generate_swatch_volume"
    bl_label = "Generate Swatch Volume"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        s = context.scene.fibercloth
        try:
            yarn, weave = s.yarn_and_weave()
            with _ProgressReporter(context) as progress:
                obj = _swatch_volume(s, yarn, weave, progress)
        except (ValueError, RuntimeError, OSError) as error:
            self.report({"ERROR"}, f"Generate Swatch Volume: {error}")
            return {"CANCELLED"}
        _use_osl_if_needed(context, "volume")
        self.report({"INFO"}, f"Generated {obj.name}: voxels {obj['fibercloth_voxel_size_m'] * 1e6:.1f} um, "
                              f"VDB cache {obj['fibercloth_cache']}")
        return {"FINISHED"}


class FIBERCLOTH_OT_bake_scene(bpy.types.Operator):
    """Bake only the scattering tables that FiberCloth materials in this scene use
    (cached ones are reused) and refresh those materials"""

    bl_idname = "fibercloth.bake_scene"
    bl_label = "Bake Scene Materials"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            with _ProgressReporter(context) as progress:
                records = api.bake_scene(context.scene, progress)
        except (ValueError, RuntimeError, OSError) as error:
            self.report({"ERROR"}, f"Bake Scene Materials: {error}")
            return {"CANCELLED"}
        hits = sum(1 for r in records if r.get("bake") == "hit")
        self.report({"INFO"}, f"Baked {len(records)} material(s): {hits} cache hit(s), "
                              f"{len(records) - hits} baked")
        return {"FINISHED"}


class FIBERCLOTH_OT_setup_render(bpy.types.Operator):
    """Add a camera, a sun and Cycles settings framing the selected objects (or every
    FiberCloth object): true-scale fibers need a close camera and tight clipping"""

    bl_idname = "fibercloth.setup_render"
    bl_label = "Frame for Render"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        targets = [o for o in context.selected_objects if o.type in ("CURVES", "VOLUME")] or [
            o for o in context.scene.objects if o.name.startswith("FiberSwatch") or o.name.endswith("_fibers")
            or o.name.startswith("FiberYarn")]
        if not targets:
            self.report({"ERROR"}, "Frame for Render: no FiberCloth object to frame; generate one first")
            return {"CANCELLED"}
        api.setup_render(targets, resolution=context.scene.render.resolution_x,
                         samples=context.scene.cycles.samples)
        self.report({"INFO"}, f"Framed {len(targets)} object(s) with camera 'FC Camera'")
        return {"FINISHED"}


CLASSES = (FIBERCLOTH_OT_generate_yarn, FIBERCLOTH_OT_generate_swatch, FIBERCLOTH_OT_generate_swatch_volume,
           FIBERCLOTH_OT_bake, FIBERCLOTH_OT_bake_scene, FIBERCLOTH_OT_setup_render)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
