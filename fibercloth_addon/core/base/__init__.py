"""Foundations every layer uses (no bpy): errors, input checks, files and cache
entries, the look's option registries, progress callbacks and small numerics."""
