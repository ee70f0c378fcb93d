"""Cloth looks as files (no bpy): the versioned preset schema and the library
of preset folders."""
