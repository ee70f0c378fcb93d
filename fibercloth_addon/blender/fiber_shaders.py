"""Materials for fiber curves: the physical Principled Hair (Huang) material, and the
Chiang closure fitted to a baked table."""

from __future__ import annotations

from pathlib import Path

import bpy

from ..core.base.errors import InputError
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


def hair_material(name: str, params: HairClosureParams) -> bpy.types.Material:
    """A Principled Hair BSDF (Huang, direct absorption) material with ``params``."""
    material, tree = fresh_material(name)
    hair = tree.nodes.new("ShaderNodeBsdfHairPrincipled")
    hair.model = "HUANG"
    hair.parametrization = "ABSORPTION"
    hair.inputs["Absorption Coefficient"].default_value = params.absorption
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
) -> bpy.types.Material:
    """The fitted closure - one Chiang lobe, or a ``LobeMix`` of them as a Mix Shader
    of one node per lobe (Fac = the second lobe's weight), its reflection lobe mixed
    in last (Fac = its weight) - with per-fiber variation
    from the curve attributes: both roughnesses x (1 +- ``random_roughness``) by
    ``fiber_random``, the absorption x (1 - ``ply_shade`` + ``ply_shade`` (ply mod 3))
    by ``fiber_ply``. ``shading``: 'svm' (Principled Hair BSDF, model Chiang, native
    nodes: CPU and GPU) or 'osl' (shaders/fiber_chiang.osl as an internal text block:
    CPU and OptiX, the scene's OSL shading system).

    Cycles' Offset is the negative of the tilt in ``core.optics.chiang`` (measured with the
    goniometric renders in blender_tests/blender/test_closure_render.py).
    """
    if shading not in ("svm", "osl"):
        raise InputError(f"shading must be 'svm' or 'osl', got {shading!r}")
    mix = params if isinstance(params, LobeMix) else LobeMix.single(params)
    material, tree = fresh_material(name)
    random = tree.nodes.new("ShaderNodeAttribute")
    random.attribute_name, random.attribute_type, random.location = (
        "fiber_random",
        "GEOMETRY",
        (-900, 100),
    )
    ply = tree.nodes.new("ShaderNodeAttribute")
    ply.attribute_name, ply.attribute_type, ply.location = "fiber_ply", "GEOMETRY", (-900, -150)
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (500, 0)
    material["fibercloth_fit"] = mix.lobes[0].as_dict()
    material["fibercloth_lobes"] = mix.as_dict()
    if shading == "osl":
        sockets = [
            _osl_lobe(tree, lobe, random, ply, random_roughness, ply_shade, k)
            for k, lobe in enumerate(mix.lobes)
        ]
    else:
        shade = _ply_shade(tree, ply, ply_shade)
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
    tint = tree.nodes.new("ShaderNodeVectorMath")
    tint.operation = "SCALE"
    tint.inputs[0].default_value = params.absorption
    tree.links.new(shade, tint.inputs["Scale"])
    tree.links.new(tint.outputs["Vector"], hair.inputs["Absorption Coefficient"])
    return hair.outputs["BSDF"]


def _osl_lobe(tree, params, random, ply, random_roughness: float, ply_shade: float, k: int):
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
    ):
        node.inputs[socket].default_value = value
    tree.links.new(random.outputs["Fac"], node.inputs["Random"])
    tree.links.new(ply.outputs["Fac"], node.inputs["Ply"])
    return node.outputs["BSDF"]
