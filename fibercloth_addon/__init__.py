"""FiberCloth: measured, fiber-level cloth appearance for Cycles.

Importing this package does not import ``bpy``: ``fibercloth_addon.core`` stays usable in
plain Python. ``register``/``unregister`` load the Blender layer on demand. When Blender
reloads the package (Reload Scripts), its already-imported submodules are reloaded too,
each after the modules it imports from (``reload_order``), so edits take effect without
a restart.
"""

import importlib
import sys
import types


def reload_order(names: list[str]) -> list[str]:
    """The loaded modules ``names``, each after every one of them it takes a module, a
    function or a class from (depth-first, so core's layers come before the Blender
    layer that uses them)."""
    loaded = {name: sys.modules[name] for name in names if name in sys.modules}

    def dependencies(module: types.ModuleType) -> list[str]:
        found = set()
        for value in vars(module).values():
            if isinstance(value, types.ModuleType):
                found.add(value.__name__)
            elif isinstance(value, (type, types.FunctionType)):
                found.add(value.__module__)
        return sorted(found & loaded.keys() - {module.__name__})

    order: list[str] = []
    seen: set[str] = set()

    def visit(name: str) -> None:
        if name in seen:
            return
        seen.add(name)
        for dependency in dependencies(loaded[name]):
            visit(dependency)
        order.append(name)

    for name in sorted(loaded):
        visit(name)
    return order


def _reload_submodules() -> None:
    prefix = __name__ + "."
    for name in reload_order([n for n in sys.modules if n.startswith(prefix)]):
        importlib.reload(sys.modules[name])


if "_IMPORTED" in globals():  # this is a reload of an already-imported package
    _reload_submodules()
_IMPORTED = True


def register() -> None:
    from . import blender

    blender.register()


def unregister() -> None:
    from . import blender

    blender.unregister()
