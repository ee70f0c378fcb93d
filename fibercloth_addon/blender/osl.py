"""OSL in Blender: bundled modules, shader sources as internal text blocks, and
headless compilation of script nodes."""

from __future__ import annotations

from pathlib import Path

import bpy


def expose_bundled_modules() -> None:
    """Put Blender's bundled openvdb/oslquery on the path (the bpy module needs it;
    a Blender binary without the function already has them)."""
    expose = getattr(bpy.utils, "expose_bundled_modules", None)
    if expose is not None:
        expose()


def shader_text(path: Path, name: str) -> bpy.types.Text:
    """An OSL source file as an internal text block (created, or refreshed when the
    file changed), so the .blend carries the shader."""
    source = path.read_text(encoding="utf-8")
    text = bpy.data.texts.get(name) or bpy.data.texts.new(name)
    if text.as_string() != source:
        text.clear()
        text.write(source)
    return text


def compile_script(node: bpy.types.Node, output: str) -> None:
    """Compile an internal OSL script node now (headless too); errors raise."""
    expose_bundled_modules()  # oslquery, which gives the node its sockets
    from cycles import osl

    messages: list[str] = []

    def report(kind: set[str], message: str) -> None:
        if "ERROR" in kind:
            messages.append(message)

    osl.update_script_node(node, report)
    if messages or output not in node.outputs:
        raise RuntimeError(f"OSL compile of {node.script.name} failed: " + "; ".join(messages))


def script_node(tree: bpy.types.NodeTree, path: Path, name: str, output: str) -> bpy.types.Node:
    """An internal OSL script node in ``tree`` running the source ``path`` (stored as
    text block ``name``), compiled now; ``output`` is the socket it must have."""
    node = tree.nodes.new("ShaderNodeScript")
    node.mode = "INTERNAL"
    node.script = shader_text(path, name)
    compile_script(node, output)
    return node
