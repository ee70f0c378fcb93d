"""FiberCloth: measured, fiber-level cloth appearance for Cycles.

Importing this package does not import ``bpy``: ``fibercloth_addon.core`` stays usable in
plain Python. ``register``/``unregister`` load the Blender layer on demand. When Blender
reloads the package (Reload Scripts), its already-imported submodules are reloaded too,
core first, so edits take effect without a restart.
"""

import importlib
import sys


def _reload_submodules() -> None:
    prefix = __name__ + "."
    names = sorted(
        (n for n in sys.modules if n.startswith(prefix)),
        key=lambda n: (".blender" in n, n.count("."), n),
    )
    for name in names:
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
