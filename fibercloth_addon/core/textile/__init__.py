"""Cloth geometry (no bpy): yarn paths, procedural yarns, weaves, fabrics and
knits in textile units, and their layout on a UV-mapped mesh."""
