"""Blender adapter: everything here may import ``bpy``; the numerics live in ``core``."""

from . import library, operators, panels, preferences, props

MODULES = (props, preferences, operators, library, panels)


def register() -> None:
    for module in MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(MODULES):
        module.unregister()
