"""What differs between the Blender versions FiberCloth runs on (4.2 LTS, 4.5 LTS, 5.0),
in one place."""

from __future__ import annotations

import os
import sys

import bpy


def is_bpy_module() -> bool:
    """True in the ``bpy`` Python module (pip wheel), False inside a Blender binary."""
    return not bpy.app.binary_path


def crashes_at_exit() -> bool:
    """Whether this process would end in SIGSEGV during interpreter shutdown: the bpy
    4.2 wheel (4.2.23) crashes in Py_Finalize once any Python-defined RNA property with
    an ``update`` or dynamic ``items`` callback has been registered (even after it was
    unregistered), or while an operator class is still registered - bisected with
    five-line scripts that register only that; 4.5.15 and 5.0.1 exit cleanly, and a
    Blender binary ends through its own exit path."""
    return is_bpy_module() and bpy.app.version < (4, 3)


def exit_process(code: int) -> None:
    """End the process with ``code``: ``sys.exit``, or where shutdown would crash
    (``crashes_at_exit``) flush stdout and stderr and leave without finalizing (every
    file FiberCloth writes is complete and renamed into place before this)."""
    if crashes_at_exit():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def set_volume_biased(scene: bpy.types.Scene, biased: bool) -> None:
    """Cycles 5.0's choice between null-scattering (unbiased, its default) and ray
    marching (``volume_biased``); Cycles 4.2 and 4.5 always ray-march and have no
    such setting (nothing is set there)."""
    if "volume_biased" in scene.cycles.bl_rna.properties:
        scene.cycles.volume_biased = biased


def has_phase_functions() -> bool:
    """Volume Scatter offers phase functions beyond Henyey-Greenstein (Draine,
    Fournier-Forand, Rayleigh, Mie) from Blender 4.3; before, HG only."""
    return "phase" in bpy.types.ShaderNodeVolumeScatter.bl_rna.properties
