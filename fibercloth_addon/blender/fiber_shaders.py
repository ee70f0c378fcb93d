"""Materials for fiber curves: the physical Principled Hair (Huang) material, and the
Chiang closure fitted to a baked table."""

from __future__ import annotations

import math
from pathlib import Path

import bpy

from ..core.base.errors import InputError
from ..core.fiber.dyes import COLOUR_HASH
from ..core.optics.chiang import ChiangParams
from ..core.optics.closure import HairClosureParams
from ..core.optics.hair_reflection import ReflectionLobe
from ..core.optics.lobes import LobeMix
from .osl import script_node

FIBER_SHADER_FILE = Path(__file__).resolve().parent.parent / "shaders" / "fiber_chiang.osl"
FIBER_SHADER_TEXT = "fibercloth_fiber_chiang.osl"


def fresh_material(name: str) -> tuple[bpy.types.Material, bpy.types.NodeTree]:
    """The material called ``name`` (created if missing) with an empty node tree, so
    building twice never piles up ``.001`` copies."""
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    if not material.node_tree:
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    return material, tree


def hair_material(
    name: str, params: HairClosureParams, colour_spread: float = 0.0
) -> bpy.types.Material:
    """A Principled Hair BSDF (Huang, direct absorption) material with ``params``, its
    absorption x ``fiber.dyes.fiber_absorption_factor`` of ``fiber_random`` where
    ``colour_spread`` > 0."""
    material, tree = fresh_material(name)
    hair = tree.nodes.new("ShaderNodeBsdfHairPrincipled")
    hair.model = "HUANG"
    hair.parametrization = "ABSORPTION"
    hair.inputs["Absorption Coefficient"].default_value = params.absorption
    if colour_spread > 0.0:
        factor = _colour_factor(tree, _random_attribute(tree).outputs["Fac"], colour_spread)
        _scaled_absorption(tree, params.absorption, factor, hair)
    hair.inputs["IOR"].default_value = params.ior
    hair.inputs["Roughness"].default_value = params.roughness
    hair.inputs["Aspect Ratio"].default_value = params.aspect_ratio
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (300, 0)
    tree.links.new(hair.outputs["BSDF"], output.inputs["Surface"])
    material["fibercloth_params"] = params.as_dict()
    return material


def fitted_material(
    name: str,
    params: "ChiangParams | LobeMix",
    random_roughness: float = 0.1,
    ply_shade: float = 0.05,
    shading: str = "svm",
    colour_spread: float = 0.0,
) -> bpy.types.Material:
    """The fitted closure - one Chiang lobe, or a ``LobeMix`` of them as a Mix Shader
    of one node per lobe (Fac = the second lobe's weight), its reflection lobe mixed
    in last (Fac = its weight) - with per-fiber variation
    from the curve attributes: both roughnesses x (1 +- ``random_roughness``) by
    ``fiber_random``, the absorption x (1 - ``ply_shade`` + ``ply_shade`` (ply mod 3))
    by ``fiber_ply``, and x ``fiber.dyes.fiber_absorption_factor`` of ``fiber_random``
    by ``colour_spread`` (a fiber-to-fiber spread of colour, mean kept; 0: none).
    ``shading``: 'svm' (Principled Hair BSDF, model Chiang, native
    nodes: CPU and GPU) or 'osl' (shaders/fiber_chiang.osl as an internal text block:
    CPU and OptiX, the scene's OSL shading system).

    Cycles' Offset is the negative of the tilt in ``core.optics.chiang`` (measured with the
    goniometric renders in blender_tests/blender/test_closure_render.py).
    """
    if shading not in ("svm", "osl"):
        raise InputError(f"shading must be 'svm' or 'osl', got {shading!r}")
    mix = params if isinstance(params, LobeMix) else LobeMix.single(params)
    material, tree = fresh_material(name)
    random = _random_attribute(tree)
    ply = tree.nodes.new("ShaderNodeAttribute")
    ply.attribute_name, ply.attribute_type, ply.location = "fiber_ply", "GEOMETRY", (-900, -150)
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (500, 0)
    material["fibercloth_fit"] = mix.lobes[0].as_dict()
    material["fibercloth_lobes"] = mix.as_dict()
    if shading == "osl":
        sockets = [
            _osl_lobe(tree, lobe, random, ply, random_roughness, ply_shade, colour_spread, k)
            for k, lobe in enumerate(mix.lobes)
        ]
    else:
        shade = _ply_shade(tree, ply, ply_shade)
        if colour_spread > 0.0:
            shade = _multiply(
                tree, shade, _colour_factor(tree, random.outputs["Fac"], colour_spread)
            )
        sockets = [
            _svm_lobe(tree, lobe, random, shade, random_roughness, k)
            for k, lobe in enumerate(mix.lobes)
        ]
    shader = sockets[0]
    if len(sockets) == 2:
        shader = _mix_shaders(tree, shader, sockets[1], mix.weights[1], (250, 0))
    if mix.reflection is not None:
        sheen = _reflection_lobe(tree, mix.reflection)
        shader = _mix_shaders(tree, shader, sheen, mix.reflection.weight, (350, -200))
    tree.links.new(shader, output.inputs["Surface"])
    return material


def _mix_shaders(tree, first, second, fac: float, location) -> bpy.types.NodeSocket:
    """A Mix Shader of ``first`` and ``second`` at Fac ``fac`` (the second's weight)."""
    blend = tree.nodes.new("ShaderNodeMixShader")
    blend.location = location
    blend.inputs["Fac"].default_value = fac
    tree.links.new(first, blend.inputs[1])
    tree.links.new(second, blend.inputs[2])
    return blend.outputs["Shader"]


def _reflection_lobe(tree, lobe: ReflectionLobe) -> bpy.types.NodeSocket:
    """Cycles' Hair BSDF, Reflection component, of ``lobe`` (Offset negated: the
    kernel negates it, ``core.optics.hair_reflection``); its BSDF output. SVM and OSL
    both have the node."""
    node = tree.nodes.new("ShaderNodeBsdfHair")
    node.component = "Reflection"
    node.location = (0, -900)
    node.inputs["Color"].default_value = (*lobe.colour, 1.0)
    node.inputs["Offset"].default_value = -lobe.offset_rad
    node.inputs["RoughnessU"].default_value = lobe.roughness
    node.inputs["RoughnessV"].default_value = lobe.radial_roughness
    return node.outputs["BSDF"]


def _random_attribute(tree) -> bpy.types.Node:
    """An Attribute node reading the curves' ``fiber_random``."""
    random = tree.nodes.new("ShaderNodeAttribute")
    random.attribute_name, random.attribute_type, random.location = (
        "fiber_random",
        "GEOMETRY",
        (-900, 100),
    )
    return random


def _math(tree, operation: str, first, *values: float) -> bpy.types.NodeSocket:
    """A Math node of ``operation`` on the socket ``first`` and constant ``values``."""
    node = tree.nodes.new("ShaderNodeMath")
    node.operation = operation
    tree.links.new(first, node.inputs[0])
    for k, value in enumerate(values, start=1):
        node.inputs[k].default_value = value
    return node.outputs[0]


def _multiply(tree, first, second) -> bpy.types.NodeSocket:
    """A Math node multiplying two sockets."""
    node = tree.nodes.new("ShaderNodeMath")
    node.operation = "MULTIPLY"
    tree.links.new(first, node.inputs[0])
    tree.links.new(second, node.inputs[1])
    return node.outputs[0]


def _colour_factor(tree, random, spread: float) -> bpy.types.NodeSocket:
    """``fiber.dyes.fiber_absorption_factor`` of the socket ``random`` (u): exp(a (2
    frac(617 u) - 1)) a / sinh(a), a = sqrt(3) ``spread``."""
    a = math.sqrt(3.0) * spread
    v = _math(tree, "FRACT", _math(tree, "MULTIPLY", random, COLOUR_HASH))
    log_factor = _math(tree, "MULTIPLY_ADD", v, 2.0 * a, -a)
    return _math(tree, "MULTIPLY", _math(tree, "EXPONENT", log_factor), a / math.sinh(a))


def _ply_shade(tree, ply, ply_shade: float) -> bpy.types.NodeSocket:
    """1 - ``ply_shade`` + ``ply_shade`` (ply mod 3): the absorption's per-ply factor."""
    wrap = tree.nodes.new("ShaderNodeMath")
    wrap.operation = "WRAP"
    wrap.inputs[1].default_value, wrap.inputs[2].default_value = 3.0, 0.0
    tree.links.new(ply.outputs["Fac"], wrap.inputs[0])
    scale = tree.nodes.new("ShaderNodeMath")
    scale.operation = "MULTIPLY_ADD"
    tree.links.new(wrap.outputs[0], scale.inputs[0])
    scale.inputs[1].default_value = ply_shade
    scale.inputs[2].default_value = 1.0 - ply_shade
    return scale.outputs[0]


def _svm_lobe(tree, params, random, shade, random_roughness: float, k: int):
    """One Principled Hair BSDF (Chiang) node of ``params``; its BSDF output."""
    hair = tree.nodes.new("ShaderNodeBsdfHairPrincipled")
    hair.model = "CHIANG"
    hair.parametrization = "ABSORPTION"
    hair.location = (0, 300 - 600 * k)
    for socket, value in (
        ("Roughness", params.roughness),
        ("Radial Roughness", params.radial_roughness),
        ("Coat", params.coat),
        ("IOR", params.ior),
        ("Offset", -params.tilt_rad),
        ("Random Roughness", random_roughness),
    ):
        hair.inputs[socket].default_value = value
    tree.links.new(random.outputs["Fac"], hair.inputs["Random"])
    _scaled_absorption(tree, params.absorption, shade, hair)
    return hair.outputs["BSDF"]


def _scaled_absorption(tree, absorption, scale, hair) -> None:
    """``hair``'s Absorption Coefficient: ``absorption`` times the socket ``scale``."""
    tint = tree.nodes.new("ShaderNodeVectorMath")
    tint.operation = "SCALE"
    tint.inputs[0].default_value = absorption
    tree.links.new(scale, tint.inputs["Scale"])
    tree.links.new(tint.outputs["Vector"], hair.inputs["Absorption Coefficient"])


def _osl_lobe(
    tree, params, random, ply, random_roughness: float, ply_shade: float, spread: float, k: int
):
    """One fiber_chiang.osl script node of ``params``; its BSDF output."""
    node = script_node(tree, FIBER_SHADER_FILE, FIBER_SHADER_TEXT, "BSDF")
    node.location = (0, 300 - 600 * k)
    node.inputs["Absorption"].default_value = (*params.absorption, 1.0)
    for socket, value in (
        ("Roughness", params.roughness),
        ("RadialRoughness", params.radial_roughness),
        ("Tilt", params.tilt_rad),
        ("IOR", params.ior),
        ("Coat", params.coat),
        ("RandomRoughness", random_roughness),
        ("PlyShade", ply_shade),
        ("ColourSpread", spread),
    ):
        node.inputs[socket].default_value = value
    tree.links.new(random.outputs["Fac"], node.inputs["Random"])
    tree.links.new(ply.outputs["Fac"], node.inputs["Ply"])
    return node.outputs["BSDF"]
