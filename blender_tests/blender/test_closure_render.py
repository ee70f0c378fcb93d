"""The numpy Chiang evaluator against Cycles itself (goniometric renders), and the
fitted fiber materials."""

import math
from dataclasses import replace

import numpy as np
import pytest

from fibercloth_addon.blender import api
from fibercloth_addon.blender.fiber_shaders import fitted_material
from fibercloth_addon.core.optics.baking import BakeInputs
from fibercloth_addon.core.optics.chiang import ChiangParams, far_field
from fibercloth_addon.core.optics.hair_reflection import ReflectionLobe
from fibercloth_addon.core.optics.lobes import LobeMix, closure_far_field
from fibercloth_addon.core.textile.yarn import FiberBundle
from fibercloth_dev.render_helpers import render_linear

PARAMS = ChiangParams(0.35, 0.5, 0.0, 1.55, (0.2, 0.6, 1.5))
TILTED = ChiangParams(0.2, 0.4, 0.06, 1.55, (0.1, 0.3, 0.9))  # wool-like cuticle tilt
COATED = ChiangParams(0.4, 0.4, 0.0, 1.55, (0.2, 0.6, 1.5), coat=0.6)  # a sharper R lobe
# Two lobes as a fit mixes them: a glossy high-index lobe of 35 % weight beside PARAMS
# (the Mix Shader's Fac is the second lobe's weight).
MIXED = LobeMix((PARAMS, ChiangParams(0.15, 0.2, 0.05, 2.2, (0.4, 1.0, 2.0))), (0.65, 0.35))
# A Chiang lobe with a coloured reflection lobe (Hair BSDF, Reflection) of 30 %, as a
# fit adds for silk's sheen, and the reflection lobe alone (weight 1): its longitudinal
# and azimuthal shape, its offset's sign and the lit fraction of the width.
SHEEN = ReflectionLobe(0.3, (0.9, 0.5, 0.2), 0.1, 0.2, 0.05)
SHEENED = LobeMix((PARAMS,), (1.0,), SHEEN)
REFLECTION = LobeMix((PARAMS,), (1.0,), replace(SHEEN, weight=1.0))
WIDE_REFLECTION = LobeMix((PARAMS,), (1.0,), ReflectionLobe(1.0, (0.9, 0.5, 0.2), 0.2, 0.45, -0.1))


def direction(theta, phi):
    """World direction for fiber-frame angles: the fiber lies along world x."""
    return np.array(
        [math.sin(theta), math.cos(theta) * math.cos(phi), math.cos(theta) * math.sin(phi)]
    )


def gonio_scene(bpy, theta_i, theta_o, phi_o, make_material, resolution=48, samples=64, osl=False):
    """One thick straight fiber along x, a sun from (theta_i, 0), an orthographic camera
    from (theta_o, phi_o); returns the mean radiance over the fiber's image, found as
    the ratio to a render of the same fiber with a unit emission."""
    from mathutils import Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    pts = np.stack([np.linspace(-3, 3, 16), np.zeros(16), np.zeros(16)], 1)[None].astype(np.float32)
    bundle = FiberBundle(
        pts,
        np.full(1, 0.1, np.float32),
        np.zeros(1, np.int32),
        np.full(1, 0.5, np.float32),
        np.zeros(1, np.int32),
        np.zeros(1, np.int32),
    )
    from fibercloth_addon.blender.curves import curves_from_fibers

    fiber = curves_from_fibers([bundle], "gonio")
    sun_data = bpy.data.lights.new("sun", "SUN")
    sun_data.energy, sun_data.angle = 1.0, math.radians(0.5)
    sun = bpy.data.objects.new("sun", sun_data)
    scene.collection.objects.link(sun)
    sun.rotation_euler = Vector(direction(theta_i, 0.0)).to_track_quat("Z", "Y").to_euler()
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type, cam_data.ortho_scale = "ORTHO", 0.8
    camera = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(camera)
    view = Vector(direction(theta_o, phi_o))
    camera.location = view * 5.0
    camera.rotation_euler = view.to_track_quat("Z", "Y").to_euler()
    scene.camera = camera
    scene.world = bpy.data.worlds.new("black")
    scene.world.color = (0.0, 0.0, 0.0)
    if scene.world.node_tree:
        scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.use_denoising = "CPU", samples, False
    scene.cycles.max_bounces = 0
    scene.cycles.shading_system = osl
    scene.cycles_curves.shape = "THICK"
    scene.view_settings.view_transform = "Standard"
    scene.render.resolution_x = scene.render.resolution_y = resolution
    unit = bpy.data.materials.new("unit")
    unit.use_nodes = True
    nodes = unit.node_tree.nodes
    nodes.clear()
    emission = nodes.new("ShaderNodeEmission")
    out = nodes.new("ShaderNodeOutputMaterial")
    unit.node_tree.links.new(emission.outputs[0], out.inputs["Surface"])
    fiber.data.materials.append(unit)
    coverage = render_linear()[..., 0]
    fiber.data.materials[0] = make_material()
    lit = render_linear()[..., :3]
    return lit.sum(axis=(0, 1)) / coverage.sum(), lit, coverage


@pytest.mark.parametrize("shading", ["svm", "osl"])
@pytest.mark.parametrize(
    "params, theta_i, theta_o, phi_o",
    [
        (PARAMS, 0.3, -0.3, 0.4),
        (PARAMS, 0.5, -0.2, 2.5),
        (PARAMS, 0.0, 0.1, math.pi),
        (TILTED, 0.4, -0.52, 0.3),
        (TILTED, 0.4, -0.28, 0.3),
        # Grazing light (60 and 69 deg): which direction the cuticle tilt rotates matters
        # here (rotating the light direction instead would be off by 7-24 % on these four
        # tilted pairs); the evaluator's convention is pinned by them.
        (TILTED, 1.2, -1.1, 0.3),
        (TILTED, 1.2, -1.0, 2.5),
        (TILTED, 1.05, -1.0, 2.5),
        (TILTED, 1.05, -0.9, 0.3),
        (PARAMS, 1.2, -1.1, 0.3),
        (COATED, 0.3, -0.3, 0.2),
        (MIXED, 0.3, -0.3, 0.2),
        (MIXED, 0.5, -0.4, 2.6),
        (SHEENED, 0.3, -0.3, 0.2),
        (REFLECTION, 0.6, -0.45, 0.6),
        (WIDE_REFLECTION, 1.0, -0.8, 1.2),
    ],
)
def test_cycles_chiang_matches_the_numpy_evaluator(
    blender, shading, params, theta_i, theta_o, phi_o
):
    """Mean radiance over the fiber = E cos(theta_i) S(theta_i -> theta_o, phi_o) for a
    sun of irradiance E = 1. Tolerance: 5 standard errors of the render (from the
    spread of per-column means) plus 3 % (the sun's 0.5-degree disc and the
    evaluator's 24-point offset quadrature)."""
    bpy = blender
    measured, lit, coverage = gonio_scene(
        bpy,
        theta_i,
        theta_o,
        phi_o,
        lambda: fitted_material(
            "gonio", params, random_roughness=0.0, ply_shade=0.0, shading=shading
        ),
        osl=shading == "osl",
    )
    expected = math.cos(theta_i) * closure_far_field(params, theta_i, theta_o, phi_o)
    columns = lit.sum(axis=0) / np.maximum(coverage.sum(axis=0)[:, None], 1e-9)
    valid = coverage.sum(axis=0) > 0.5 * coverage.sum(axis=0).max()
    se = columns[valid].std(axis=0) / math.sqrt(valid.sum())
    print(
        f"gonio {shading} {theta_i} {theta_o} {phi_o:.2f} {params}: "
        f"Cycles {measured} numpy {expected}"
    )
    assert np.all(np.abs(measured - expected) <= 5 * se + 0.03 * expected), (measured, expected, se)


@pytest.mark.usefixtures("blender")
def test_fitted_swatch_material_and_dye_saturation(tmp_path):
    """A swatch built with closure='fitted' gets the fitted Chiang material (bake and
    fit cached: a second build hits both); deeper shades absorb more blue (the closure's
    absorption averaged over its lobes by weight: a deep shade's mix may spread it over
    two lobes, the energy match scaling both alike)."""
    from fibercloth_addon.core.optics.quality import Quality

    quality = Quality(8, 16, 1, 4000)
    materials = [
        api.fiber_material(
            BakeInputs("polyester", "disperse_orange_3", dos, quality=quality), "fitted"
        )
        for dos in (0.001, 0.04)
    ]
    for material in materials:
        hair = material.node_tree.nodes["Principled Hair BSDF"]
        assert hair.model == "CHIANG"
        assert material["fibercloth_fit_error"] <= material["fibercloth_default_error"]
    mixes = [LobeMix.from_dict(m["fibercloth_lobes"].to_dict()) for m in materials]
    pale, deep = (
        sum(w * np.array(lobe.absorption) for lobe, w in zip(mix.lobes, mix.weights, strict=True))
        for mix in mixes
    )
    assert deep[2] > 10 * pale[2] and deep[2] > deep[0]
    again = api.fiber_material(
        BakeInputs("polyester", "disperse_orange_3", 0.04, quality=quality), "fitted"
    )
    assert again["fibercloth_bake_cache"] == "hit" and again["fibercloth_fit_cache"] == "hit"


def incident_integral(evaluate, theta_o: float, n: int = 96) -> np.ndarray:
    """integral of S(w_i -> theta_o) cos(theta_i) dw_i over the sphere (midpoint rule,
    uniform in sin(theta_i) and phi): the fiber's radiance in a white world."""
    s = -1.0 + (np.arange(n) + 0.5) * 2.0 / n
    phi = -math.pi + (np.arange(2 * n) + 0.5) * math.pi / n
    ti, pp = np.meshgrid(np.arcsin(s), phi, indexing="ij")
    values = evaluate(ti, np.full_like(ti, theta_o), pp) * np.cos(ti)[..., None]
    return values.sum(axis=(0, 1)) * (2.0 / n) * (math.pi / n)


@pytest.mark.parametrize(
    "params, theta_i, theta_o, phi_o, world",
    [
        (PARAMS, 0.3, -0.3, 0.4, 0.0),
        (PARAMS, 0.0, 0.1, math.pi, 0.0),
        (TILTED, 1.05, -1.0, 2.5, 0.0),
        (TILTED, 0.4, 0.6, 0.7, 1.0),  # sun off, white world: light from every side
    ],
)
def test_reference_renderer_agrees_with_cycles_on_the_same_closure(
    blender, tmp_path, params, theta_i, theta_o, phi_o, world
):
    """The Chiang closure on a table grid (reference.table_bcsdf.TableBCSDF.from_closure)
    rendered by the reference renderer against Cycles' Principled Hair with the same
    parameters, same fiber, camera, sun and world (``reference_scene`` reads them from
    the Blender scene). Tolerance: 5 standard errors of each render plus the table
    grid's own error at these angles (the grid's value against the closure's, or for
    the white world their incident integrals), computed here."""
    from fibercloth_addon.blender.scene import set_background
    from fibercloth_dev.reference.scene import render_in_subprocess
    from fibercloth_dev.reference.table_bcsdf import TableBCSDF
    from fibercloth_dev.render_helpers import match_reference_settings, reference_scene

    bpy = blender

    def material():
        made = fitted_material("gonio", params, random_roughness=0.0, ply_shade=0.0)
        if world:
            bpy.data.lights["sun"].energy = 0.0
            set_background(bpy.context.scene, (world,) * 3, 1.0)
        match_reference_settings(bpy.context.scene, 0)
        return made

    measured, lit, coverage = gonio_scene(bpy, theta_i, theta_o, phi_o, material, samples=128)
    cycles = (lit.sum(axis=(0, 1)) - world * (1.0 - coverage).sum()) / coverage.sum()
    columns = lit.sum(axis=0) / np.maximum(coverage.sum(axis=0)[:, None], 1e-9)
    valid = coverage.sum(axis=0) > 0.5 * coverage.sum(axis=0).max()
    se_cycles = columns[valid].std(axis=0) / math.sqrt(valid.sum())
    table = TableBCSDF.from_closure(params, 48, 96)
    scene = reference_scene({"gonio": table}, samples=128, max_depth=1)
    (result,) = render_in_subprocess([scene], tmp_path)
    cover = result["coverage"]
    reference = (result["mean"].sum(axis=(0, 1)) - world * (1.0 - cover).sum()) / cover.sum()
    se_reference = np.sqrt((result["stderr"] ** 2).sum(axis=(0, 1))) / cover.sum()

    def on_grid(ti, to, po):
        shape = np.shape(ti)
        flat = [np.sin(np.ravel(ti)), np.sin(np.ravel(to)), np.ravel(po)]
        return table.eval(*flat).reshape(*shape, 3)

    def closure(ti, to, po):
        return far_field(params, ti, to, po)

    if world:
        grid_error = np.abs(
            incident_integral(on_grid, theta_o) - incident_integral(closure, theta_o)
        )
    else:
        angles = (np.array(theta_i), np.array(theta_o), np.array(phi_o))
        grid_error = math.cos(theta_i) * np.abs(on_grid(*angles) - closure(*angles))
    print(f"Cycles {cycles} reference {reference} grid error {grid_error}")
    tolerance = 5.0 * (se_cycles + se_reference) + grid_error
    assert np.all(np.abs(cycles - reference) <= tolerance), (cycles, reference, tolerance)


SPREAD_RANDOMS = (0.05, 0.3, 0.62, 0.91)  # the four fibers' fiber_random


def spread_scene(bpy, osl: bool) -> None:
    """Four thick fibers along x side by side in y under a sun and a grey sky, seen
    straight down by an orthographic camera (a fiber per quarter of the image's rows)."""
    from mathutils import Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    sun_data = bpy.data.lights.new("sun", "SUN")
    sun_data.energy = 2.0
    sun = bpy.data.objects.new("sun", sun_data)
    scene.collection.objects.link(sun)
    sun.rotation_euler = Vector((0.3, -0.2, 1.0)).to_track_quat("Z", "Y").to_euler()
    cam_data = bpy.data.cameras.new("cam")
    cam_data.type, cam_data.ortho_scale = "ORTHO", 1.6
    camera = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(camera)
    camera.location = (0.0, 0.0, 5.0)
    scene.camera = camera
    scene.world = bpy.data.worlds.new("grey")
    scene.world.use_nodes = True
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.3, 0.3, 0.3, 1)
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.use_denoising = "CPU", 16, False
    scene.cycles.seed = 0
    scene.cycles.shading_system = osl
    scene.cycles_curves.shape = "THICK"
    scene.view_settings.view_transform = "Standard"
    scene.render.resolution_x = scene.render.resolution_y = 48


def spread_fiber(k: int) -> FiberBundle:
    """Fiber k of ``spread_scene`` (its fiber_random ``SPREAD_RANDOMS[k]``)."""
    y = -0.6 + 0.4 * k
    pts = np.stack([np.linspace(-1, 1, 8), np.full(8, y), np.zeros(8)], 1)[None]
    return FiberBundle(
        pts.astype(np.float32),
        np.full(1, 0.12, np.float32),
        np.zeros(1, np.int32),
        np.full(1, SPREAD_RANDOMS[k], np.float32),
        np.zeros(1, np.int32),
        np.zeros(1, np.int32),
    )


@pytest.mark.parametrize("shading", ["svm", "osl"])
def test_colour_spread_scales_each_fibers_absorption(blender, shading):
    """A material with a colour spread of 30 % renders each fiber as the same closure
    without a spread, its absorption times ``fiber_absorption_factor`` of the fiber's
    fiber_random, renders it (the same paths: equal within 1 % + 1e-4 per fiber's
    mean), while the four fibers differ by far more than that."""
    from fibercloth_addon.blender.curves import curves_from_fibers
    from fibercloth_addon.core.fiber.dyes import fiber_absorption_factor

    bpy = blender
    spread_scene(bpy, shading == "osl")
    together = curves_from_fibers([spread_fiber(k) for k in range(4)], "spread")
    together.data.materials.append(
        fitted_material("spread", PARAMS, shading=shading, colour_spread=0.3)
    )
    spread = render_linear()[..., :3]
    bpy.data.objects.remove(together)
    factors = fiber_absorption_factor(np.array(SPREAD_RANDOMS, np.float32), 0.3)
    for k, factor in enumerate(factors):
        alone = curves_from_fibers([spread_fiber(k)], f"fiber {k}")
        scaled = replace(PARAMS, absorption=tuple(factor * a for a in PARAMS.absorption))
        alone.data.materials.append(fitted_material(f"scaled {k}", scaled, shading=shading))
    scaled = render_linear()[..., :3]
    rows = np.array_split(np.arange(48), 4)[::-1]  # image rows top down: +y first
    means = [[image[r].reshape(-1, 3).mean(0) for r in rows] for image in (spread, scaled)]
    for got, want in zip(*means, strict=True):
        np.testing.assert_allclose(got, want, rtol=0.01, atol=1e-4)
    blue = [m[2] for m in means[0]]
    assert max(blue) - min(blue) > 0.1 * max(blue)
