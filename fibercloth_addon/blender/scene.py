"""Scene set-up: camera, sun, world and Cycles settings framing what was built; the
camera distance test for the automatic representation; rendering to a file."""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from pathlib import Path

import bpy
import numpy as np

from ..core.base.errors import InputError, WorkError
from ..core.base.file_checks import check_png
from ..core.base.options import MAX_RESOLUTION, MAX_SAMPLES, check_render_budget
from ..core.base.storage import atomic_write_path
from ..core.base.validation import check_instance, check_int, check_real
from ..core.fiber.fibers import FiberSpec, get_fiber
from ..core.lod.camera import CameraView
from .compat import set_volume_biased
from .volume import volume_file_problems


def scene_object(name: str, data: bpy.types.ID) -> bpy.types.Object:
    """The object ``name`` (created with ``data`` if missing), linked to the scene."""
    scene = bpy.context.scene
    obj = bpy.data.objects.get(name) or bpy.data.objects.new(name, data)
    if obj.name not in scene.collection.objects:
        scene.collection.objects.link(obj)
    return obj


def set_background(scene: bpy.types.Scene, colour: Sequence[float], strength: float) -> None:
    """A uniform world of ``colour`` x ``strength``."""
    world = scene.world or bpy.data.worlds.new("FC World")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    background = world.node_tree.nodes.get("Background")
    if background:
        background.inputs["Color"].default_value = (*colour, 1.0)
        background.inputs["Strength"].default_value = strength


FIBER_BOUNCES = 64  # Russian roulette ends most paths well before
VOLUME_BOUNCES = 16


def set_cycles(
    scene: bpy.types.Scene,
    resolution: int,
    samples: int,
    noise_threshold: float = 0.0,
    denoise: bool = False,
) -> None:
    """Cycles CPU, fixed seed, round thick curves, ``FIBER_BOUNCES`` for curves and
    ``VOLUME_BOUNCES`` for volumes (below). By default every pixel takes ``samples``
    and nothing is denoised - what measurements need (Cycles' own default stops pixels
    at a noise threshold of 0.01 and denoises); for pictures, ``noise_threshold`` > 0
    stops each pixel there (adaptive sampling, ``samples`` the most any takes) and
    ``denoise`` runs OpenImageDenoise (``denoise_available``). Volumes are ray-marched
    with the node shaders (on the fiber volumes, extinction ~1e5 /m, they gave the same
    transmitted light as null scattering, 0.2496 against 0.2495 on the backlit swatch,
    in 1/20 of the time) but null-scattered with OSL: Cycles reads OSL volume attributes
    by one-tap stochastic interpolation, and ray marching's exp(-sigma dt) of a random
    sigma is biased bright (Jensen): a backlit close-up transmitted 0.291 ray-marched
    against 0.267 null-scattered and 0.266 with the nodes (test_volume.py)."""
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = check_int("samples", samples, 1, MAX_SAMPLES)
    set_stopping(scene, noise_threshold, denoise)
    scene.cycles.seed = 0
    scene.cycles_curves.shape = "THICK"
    set_volume_biased(scene, not scene.cycles.shading_system)
    # Light in a yarn scatters ten or more times: Cycles' default limits (12 in all, 4
    # glossy, where hair lobes count) rendered the cotton swatch's blue at 0.58 of the
    # reference renderer's, 64 at 0.99 (scripts/bench_appearance.py).
    for kind in ("max", "glossy", "transmission"):
        setattr(scene.cycles, f"{kind}_bounces", FIBER_BOUNCES)
    scene.cycles.volume_bounces = VOLUME_BOUNCES
    scene.render.resolution_x = scene.render.resolution_y = check_int(
        "resolution", resolution, 1, MAX_RESOLUTION
    )
    scene.render.resolution_percentage = 100


def set_stopping(scene: bpy.types.Scene, noise_threshold: float, denoise: bool) -> None:
    """Cycles' adaptive sampling at ``noise_threshold`` (0: off, every pixel takes the
    scene's samples) and OpenImageDenoise when ``denoise`` (refused by name where this
    Blender has none)."""
    threshold = check_real("noise_threshold", noise_threshold, 0.0, 1.0)
    check_instance("denoise", denoise, bool, "True or False")
    if denoise and not denoise_available():
        raise InputError("denoise: this Blender's Cycles was built without OpenImageDenoise")
    scene.cycles.use_adaptive_sampling = threshold > 0.0
    if threshold > 0.0:
        scene.cycles.adaptive_threshold = threshold
        scene.cycles.adaptive_min_samples = 0  # Cycles' automatic minimum
    scene.cycles.use_denoising = denoise
    if denoise:
        scene.cycles.denoiser = "OPENIMAGEDENOISE"


def denoise_available() -> bool:
    """Whether this Blender's Cycles has OpenImageDenoise (every bpy wheel FiberCloth
    is tested on does; the denoiser list itself is filled only in a UI session)."""
    import _cycles

    return bool(getattr(_cycles, "with_openimagedenoise", False))


def objects_bounds(objects: Sequence[bpy.types.Object]) -> tuple[np.ndarray, np.ndarray]:
    """World-space axis-aligned bounds (min, max) of the objects' bounding boxes (m)."""
    from mathutils import Vector

    bpy.context.view_layer.update()  # fresh matrix_world for new objects
    corners = np.array(
        [tuple(obj.matrix_world @ Vector(c)) for obj in objects for c in obj.bound_box]
    )
    return corners.min(axis=0), corners.max(axis=0)


def setup_render(
    objects: Sequence[bpy.types.Object],
    resolution: int = 256,
    samples: int = 32,
    elevation_deg: float = 50.0,
    azimuth_deg: float = -35.0,
    zoom: float = 1.0,
    noise_threshold: float = 0.0,
    denoise: bool = False,
) -> bpy.types.Object:
    """Camera, sun and Cycles CPU settings framing ``objects``: the camera looks at
    their centre from (elevation, azimuth) and Blender's ``camera_fit_coords`` places
    it so their bounding box fills the frame; ``zoom`` > 1 moves it closer to the
    centre. Clipping follows the scene size, so true-scale fibers (micrometres) render.
    ``noise_threshold`` and ``denoise`` as ``set_cycles`` (off: fixed samples).
    Returns the camera."""
    from mathutils import Vector

    if isinstance(objects, (str, bpy.types.Object)) or not objects:
        raise InputError("setup_render: objects must be a non-empty list of objects to frame")
    for obj in objects:
        check_instance("setup_render objects", obj, bpy.types.Object, "what api.build returned")
    zoom = check_real("zoom", zoom, 0.0, 1e3, low_open=True)
    scene = bpy.context.scene
    set_cycles(scene, resolution, samples, noise_threshold, denoise)
    low, high = objects_bounds(objects)
    centre = Vector(0.5 * (low + high))
    size = float(np.max(high - low))

    cam_data = bpy.data.cameras.get("FC Camera") or bpy.data.cameras.new("FC Camera")
    cam_data.type, cam_data.lens = "PERSP", 50.0
    camera = scene_object("FC Camera", cam_data)
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    direction = Vector((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))
    camera.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    camera.location = centre + direction * size
    bpy.context.view_layer.update()
    corners = [
        Vector((x, y, z))
        for x in (low[0], high[0])
        for y in (low[1], high[1])
        for z in (low[2], high[2])
    ]
    coords = [c for corner in corners for c in corner]
    location, _ = camera.camera_fit_coords(bpy.context.evaluated_depsgraph_get(), coords)
    camera.location = centre + (Vector(location) - centre) / zoom
    distance = (camera.location - centre).length
    cam_data.clip_start = size * 1e-3
    cam_data.clip_end = distance + 10.0 * size
    scene.camera = camera

    light_scene(scene)
    scene.render.image_settings.file_format = "PNG"
    return camera


def light_scene(scene: bpy.types.Scene) -> None:
    """A warm sun from the upper left and a dim blue-grey world (the look every
    FiberCloth picture is lit by)."""
    sun = bpy.data.lights.get("FC Sun") or bpy.data.lights.new("FC Sun", "SUN")
    sun.energy = 4.0
    sun.angle = math.radians(2.0)
    scene_object("FC Sun", sun).rotation_euler = (math.radians(40.0), 0.0, math.radians(120.0))
    set_background(scene, (0.08, 0.09, 0.11), 1.0)


def camera_view(scene: bpy.types.Scene) -> CameraView:
    """The scene camera as a ``camera.CameraView`` (its frame from ``view_frame``:
    sensor fit, shift and orthographic scale included; the render size in pixels)."""
    camera = scene.camera
    if camera is None:
        raise InputError(
            "level of detail needs a scene camera: add one, or weave with representation curves"
        )
    bpy.context.view_layer.update()
    matrix = np.array(camera.matrix_world)
    rotation = matrix[:3, :3] / np.linalg.norm(matrix[:3, :3], axis=0)
    corners = np.array([tuple(c) for c in camera.data.view_frame(scene=scene)])
    ortho = camera.data.type == "ORTHO"
    xy = corners[:, :2] if ortho else corners[:, :2] / -corners[:, 2:3]
    percent = scene.render.resolution_percentage / 100.0
    return CameraView(
        matrix[:3, 3],
        rotation,
        (xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()),
        max(1, int(scene.render.resolution_x * percent)),
        max(1, int(scene.render.resolution_y * percent)),
        ortho,
    )


def fiber_pixels(
    fiber: "str | FiberSpec", centre: Sequence[float], scene: "bpy.types.Scene | None" = None
) -> float:
    """How many pixels a fiber's diameter covers at ``centre`` (m) seen from the scene
    camera at the render resolution (inf without a camera): ``CameraView.footprint_m``,
    the rule level of detail applies per tile."""
    scene = scene or bpy.context.scene
    if scene.camera is None:
        return math.inf
    footprint = camera_view(scene).footprint_m(np.asarray([centre], np.float64))[0]
    return 2.0 * get_fiber(fiber).radius_m / max(float(footprint), 1e-30)


def choose_representation(
    fiber: "str | FiberSpec",
    centre: Sequence[float],
    scene: "bpy.types.Scene | None" = None,
    threshold_px: float = 0.5,
) -> str:
    """'volume' when a fiber covers under ``threshold_px`` pixels from the scene camera
    (cloth at a distance), else 'curves'."""
    return "volume" if fiber_pixels(fiber, centre, scene) < threshold_px else "curves"


def render_samples(scene: bpy.types.Scene) -> int:
    """Samples per pixel the scene's render engine will take (Cycles' samples, EEVEE's
    render samples; 1 for the others)."""
    if scene.render.engine == "CYCLES":
        return int(scene.cycles.samples)
    if scene.render.engine.startswith("BLENDER_EEVEE"):
        return int(scene.eevee.taa_render_samples)
    return 1


def set_render_samples(scene: bpy.types.Scene, samples: int) -> None:
    """Set the samples per pixel of the scene's own render engine (``render_samples``)."""
    samples = check_int("samples", samples, 1, MAX_SAMPLES)
    if scene.render.engine.startswith("BLENDER_EEVEE"):
        scene.eevee.taa_render_samples = samples
    else:
        scene.cycles.samples = samples


def uses_script_nodes(scene: bpy.types.Scene) -> bool:
    """Whether a material on a rendered object of the scene holds an OSL Script node
    (directly or in a node group)."""

    def has_script(tree, seen) -> bool:
        if tree is None or tree.name in seen:
            return False
        seen.add(tree.name)
        return any(
            node.type == "SCRIPT" or (node.type == "GROUP" and has_script(node.node_tree, seen))
            for node in tree.nodes
        )

    seen: set[str] = set()
    return any(
        slot.material is not None and has_script(slot.material.node_tree, seen)
        for obj in scene.objects
        if not obj.hide_render
        for slot in obj.material_slots
    )


def require_osl_where_used(scene: bpy.types.Scene) -> None:
    """Switch Cycles' OSL shading system on when a material of the scene needs it (a
    Script node renders black without it), and the volume sampling that goes with it."""
    if uses_script_nodes(scene) and not scene.cycles.shading_system:
        scene.cycles.shading_system = True
        set_volume_biased(scene, False)


def render_png(filepath: "str | Path") -> Path:
    """Render the scene camera with the scene's engine to a PNG at ``filepath``
    (written under a temporary name, read back, and moved into place when complete);
    returns the path. Refused before rendering: a scene without a camera, pixels x
    samples over the budget, and volume objects whose VDB files are missing,
    unreadable or damaged (``WorkError`` naming them: the cloth would be left out)."""
    path = Path(filepath)
    if path.suffix.lower() != ".png":
        raise InputError(f"render output {path.name} must end in .png")
    scene = bpy.context.scene
    if scene.camera is None:
        raise InputError("the scene has no camera to render from")
    percent = scene.render.resolution_percentage / 100.0
    check_render_budget(
        int(scene.render.resolution_x * percent),
        int(scene.render.resolution_y * percent),
        render_samples(scene),
    )
    problems = volume_file_problems(scene)
    if problems:
        raise WorkError("; ".join(problems) + ": the cloth would render without them")
    require_osl_where_used(scene)
    settings = scene.render.image_settings
    previous = scene.render.filepath, settings.file_format, scene.render.use_file_extension

    def write(tmp: Path) -> None:
        scene.render.filepath = str(tmp)
        settings.file_format = "PNG"
        scene.render.use_file_extension = False
        bpy.ops.render.render(write_still=True)

    try:
        return atomic_write_path(path, write, check_png)
    except WorkError:
        raise
    except RuntimeError as error:  # Blender's render errors arrive as RuntimeError
        raise WorkError(f"rendering {path} failed: {error}") from None
    finally:
        scene.render.filepath, settings.file_format, scene.render.use_file_extension = previous


def render_linear(scene: bpy.types.Scene) -> np.ndarray:
    """Render ``scene`` (not necessarily the context's) from its camera and return the
    linear RGBA pixels (h, w, 4) float32, top row first, through an EXR in a temporary folder (in
    background Blender the Render Result holds no readable pixels)."""
    bpy.ops.render.render(scene=scene.name)
    settings = scene.render.image_settings
    previous = settings.file_format
    settings.file_format = "OPEN_EXR"
    with tempfile.TemporaryDirectory() as folder:
        path = str(Path(folder) / "render.exr")
        try:
            bpy.data.images["Render Result"].save_render(path, scene=scene)
        finally:
            settings.file_format = previous
        return image_pixels(path)


def image_pixels(path: "str | Path") -> np.ndarray:
    """The pixels of an image file, (h, w, 4) float32, rows top to bottom as the
    picture reads (Blender stores them bottom-up), read with Blender's loader (the
    image is removed again)."""
    image = bpy.data.images.load(str(path))
    try:
        w, h = image.size
        pixels = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    return pixels.reshape(h, w, 4)[::-1]
