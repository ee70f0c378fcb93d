"""Scripting API: what the operators do, callable from Python and ``blender --background``.

    from fibercloth_addon.blender import api
    from fibercloth_addon.core.presets.library import resolve_preset
    objects, representation = api.build(resolve_preset("silk_thread_orange"))
    api.setup_render(objects, resolution=256, samples=32)
    api.render_png("/tmp/swatch.png")

``build(preset, ...)`` is the one way in (the panel, the CLI and the demo call it);
the keyword builders ``generate_yarn``, ``build_swatch`` and ``build_swatch_volume``
take a look as separate arguments. The code lives in one module per concept:
``build`` (objects), ``materials``, ``scene`` (camera, lights, Cycles, rendering),
``curves`` (Blender curves in and out) and ``core.swatch`` (swatch geometry).
"""

from ..core.textile.swatch import default_path, swatch_bundles, swatch_weave, volume_voxel_size
from ..core.textile.yarn_sets import yarn_set_bundles
from .build import (
    build,
    build_swatch,
    build_swatch_volume,
    generate_yarn,
    swatch_from_preset,
    volume_from_preset,
    yarn_from_preset,
)
from .curves import polylines_from_curve_object
from .materials import bake_scene, fiber_material, preset_material, scene_fitted_materials
from .mesh import surface_from_mesh, weave_onto_mesh
from .scene import (
    choose_representation,
    denoise_available,
    fiber_pixels,
    objects_bounds,
    render_png,
    setup_render,
)

__all__ = [
    "bake_scene",
    "build",
    "build_swatch",
    "build_swatch_volume",
    "choose_representation",
    "default_path",
    "denoise_available",
    "fiber_material",
    "fiber_pixels",
    "generate_yarn",
    "objects_bounds",
    "polylines_from_curve_object",
    "preset_material",
    "render_png",
    "scene_fitted_materials",
    "setup_render",
    "swatch_bundles",
    "swatch_from_preset",
    "swatch_weave",
    "volume_from_preset",
    "surface_from_mesh",
    "volume_voxel_size",
    "weave_onto_mesh",
    "yarn_from_preset",
    "yarn_set_bundles",
]
