"""What differs between Blender 4.2 LTS, 4.5 LTS and 5.0, each checked on the version
that has it (the suite runs on all three: scripts/version_matrix.py)."""

import bpy as _bpy
import pytest

from fibercloth_addon.blender import compat, volume
from fibercloth_addon.blender.fiber_shaders import hair_material
from fibercloth_addon.blender.scene import set_background, set_cycles
from fibercloth_addon.core.optics.closure import physical_hair_params
from fibercloth_addon.core.optics.phase import Phase

VERSION = _bpy.app.version


@pytest.mark.skipif(VERSION < (5, 0), reason="volume_biased exists from Cycles 5.0")
def test_cycles_5_ray_marches_node_volumes_and_null_scatters_osl(blender):
    """5.0 null-scatters volumes by default; FiberCloth ray-marches the node shaders
    (same light, 1/20 of the time) and null-scatters OSL (one-tap reads are biased
    when ray-marched)."""
    scene = blender.context.scene
    set_cycles(scene, 8, 1)
    assert scene.cycles.volume_biased is True
    scene.cycles.shading_system = True
    set_cycles(scene, 8, 1)
    assert scene.cycles.volume_biased is False


@pytest.mark.skipif(VERSION >= (5, 0), reason="Cycles 5.0 has volume_biased")
def test_cycles_4_has_no_volume_biased_and_none_is_invented(blender):
    scene = blender.context.scene
    set_cycles(scene, 8, 1)
    assert "volume_biased" not in scene.cycles.bl_rna.properties
    assert "volume_biased" not in scene.cycles.keys()  # no stray ID property either


def draine_material():
    phase = Phase("draine", 0.6, alpha=4.0)
    material = volume.volume_material(
        "phase check", 1e-5, "gamma", True, (0.9, 0.9, 0.9), phase, "svm"
    )
    (scatter,) = [n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeVolumeScatter"]
    return phase, scatter


@pytest.mark.skipif(VERSION < (4, 3), reason="Volume Scatter phase functions from 4.3")
def test_draine_phase_is_used_where_volume_scatter_has_it(blender):
    phase, scatter = draine_material()
    assert compat.has_phase_functions()
    assert scatter.phase == "DRAINE"
    assert scatter.inputs["Anisotropy"].default_value == pytest.approx(0.6)
    assert scatter.inputs["Alpha"].default_value == pytest.approx(4.0)


@pytest.mark.skipif(VERSION >= (4, 3), reason="4.2's Volume Scatter is HG only")
def test_draine_falls_back_to_hg_of_the_same_mean_cosine_on_4_2(blender):
    phase, scatter = draine_material()
    assert not compat.has_phase_functions() and not hasattr(scatter, "phase")
    assert scatter.inputs["Anisotropy"].default_value == pytest.approx(phase.mean_cosine())
    assert phase.mean_cosine() != pytest.approx(0.6, abs=1e-3)  # the shapes differ


def test_hair_model_is_set_not_left_to_the_default(blender):
    """A new Principled Hair node is Chiang on every version; FiberCloth's physical
    material asks for Huang (elliptical fibers) explicitly."""
    tree = blender.data.materials.new("probe")
    tree.use_nodes = True
    assert tree.node_tree.nodes.new("ShaderNodeBsdfHairPrincipled").model == "CHIANG"
    material = hair_material("hair check", physical_hair_params("silk", None, 0.01))
    (hair,) = [n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfHairPrincipled"]
    assert hair.model == "HUANG"


def test_worlds_get_nodes_where_new_ones_have_none(blender):
    """4.2 and 4.5 make new worlds without a node tree, 5.0 with one: the background
    is set either way."""
    scene = blender.context.scene
    scene.world = None
    set_background(scene, (0.2, 0.3, 0.4), 2.0)
    background = scene.world.node_tree.nodes["Background"]
    assert tuple(background.inputs["Color"].default_value)[:3] == pytest.approx((0.2, 0.3, 0.4))
    assert background.inputs["Strength"].default_value == pytest.approx(2.0)


def test_the_exit_workaround_applies_to_the_4_2_wheel_only(blender):
    assert compat.is_bpy_module()
    assert compat.crashes_at_exit() == (VERSION < (4, 3))
