"""Fibers that follow their mesh: a Geometry Nodes modifier on each built Curves object
moves every fiber point to the evaluated mesh's surface at the UV it was woven at, its
height along the normal (the ``fibercloth_uvh`` point attribute,
``FiberBundle.surface_uvh``), so cloth simulations, armatures, shape keys and other
modifiers of the mesh carry the fibers frame after frame without a rebuild. The node
group is FiberCloth's own data in the .blend (no Python at render time), versioned by
its name."""

from __future__ import annotations

import bpy

FOLLOW_GROUP = "FiberCloth Follow Surface v1"  # bump the version when the nodes change
FOLLOW_MODIFIER = "FiberCloth Follow Surface"
UVH_ATTRIBUTE = "fibercloth_uvh"


def follow_group() -> bpy.types.NodeTree:
    """The node group (made once per file): Sample UV Surface of the surface's
    position and normal at each point's UV, plus height x normal, as Set Position
    (where the UV is no longer on the surface, the point stays where it is)."""
    group = bpy.data.node_groups.get(FOLLOW_GROUP)
    if group is not None:
        return group
    group = bpy.data.node_groups.new(FOLLOW_GROUP, "GeometryNodeTree")
    face = group.interface
    face.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    face.new_socket("Surface", in_out="INPUT", socket_type="NodeSocketObject")
    face.new_socket("UV Map", in_out="INPUT", socket_type="NodeSocketString")
    face.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = group.nodes, group.links
    given, result = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    surface = nodes.new("GeometryNodeObjectInfo")
    surface.transform_space = "RELATIVE"
    links.new(given.outputs["Surface"], surface.inputs["Object"])
    uv_map = _named_vector(nodes)
    links.new(given.outputs["UV Map"], uv_map.inputs["Name"])
    uvh = _named_vector(nodes)
    uvh.inputs["Name"].default_value = UVH_ATTRIBUTE
    sampled = []
    for field in (nodes.new("GeometryNodeInputPosition"), nodes.new("GeometryNodeInputNormal")):
        sample = nodes.new("GeometryNodeSampleUVSurface")
        sample.data_type = "FLOAT_VECTOR"
        links.new(surface.outputs["Geometry"], sample.inputs[0])  # Mesh
        links.new(field.outputs[0], sample.inputs[1])  # Value
        links.new(uv_map.outputs["Attribute"], sample.inputs[2])  # the mesh's UV map
        links.new(uvh.outputs["Attribute"], sample.inputs[3])  # Sample UV (z unused)
        sampled.append(sample.outputs[0])
        sample_valid = sample.outputs[1]  # Is Valid
    height = nodes.new("ShaderNodeSeparateXYZ")
    links.new(uvh.outputs["Attribute"], height.inputs[0])
    lift = nodes.new("ShaderNodeVectorMath")
    lift.operation = "SCALE"
    links.new(sampled[1], lift.inputs[0])
    links.new(height.outputs["Z"], lift.inputs["Scale"])
    moved = nodes.new("ShaderNodeVectorMath")
    moved.operation = "ADD"
    links.new(sampled[0], moved.inputs[0])
    links.new(lift.outputs["Vector"], moved.inputs[1])
    # A point whose UV the surface no longer holds (a renamed UV map, a cut mesh) stays.
    keep = nodes.new("GeometryNodeSwitch")
    keep.input_type = "VECTOR"
    links.new(sample_valid, keep.inputs["Switch"])
    links.new(nodes.new("GeometryNodeInputPosition").outputs[0], keep.inputs["False"])
    links.new(moved.outputs["Vector"], keep.inputs["True"])
    place = nodes.new("GeometryNodeSetPosition")
    links.new(given.outputs["Geometry"], place.inputs["Geometry"])
    links.new(keep.outputs[0], place.inputs["Position"])
    links.new(place.outputs["Geometry"], result.inputs["Geometry"])
    return group


def _named_vector(nodes) -> bpy.types.Node:
    node = nodes.new("GeometryNodeInputNamedAttribute")
    node.data_type = "FLOAT_VECTOR"
    return node


def follow_surface(objects: list, mesh: bpy.types.Object) -> list[bpy.types.Object]:
    """Bind each Curves object of ``objects`` that holds ``UVH_ATTRIBUTE`` to ``mesh``
    (its active UV map) with the follow modifier; the objects bound. The curves stay
    in world space (identity transform), as they were built."""
    group = follow_group()
    inputs = {s.name: s.identifier for s in group.interface.items_tree if s.in_out == "INPUT"}
    uv_map = mesh.data.uv_layers.active.name
    bound = []
    for obj in objects:
        if obj.type != "CURVES" or UVH_ATTRIBUTE not in obj.data.attributes:
            continue
        modifier = obj.modifiers.new(FOLLOW_MODIFIER, "NODES")
        modifier.node_group = group
        modifier[inputs["Surface"]] = mesh
        modifier[inputs["UV Map"]] = uv_map
        bound.append(obj)
    return bound
