"""Materials are keyed by everything that shapes them (regressions of four bugs that
name-only materials caused)."""

import numpy as np
import pytest

from fibercloth_addon.core.optics.baking import BakeInputs, bake
from fibercloth_addon.core.optics.phase import volume_phase
from fibercloth_addon.core.optics.quality import Quality
from fibercloth_addon.core.optics.volume_scattering import volume_scattering
from fibercloth_addon.core.textile.yarn import YarnSpec

TINY = Quality(n_theta_o=8, n_phi_o=16, n_psi=2, rays_per_incidence=2_000)
YARN = YarnSpec(plies=1, fibers_per_ply=3)


def test_another_cross_section_does_not_rewrite_an_earlier_material(blender):
    from fibercloth_addon.blender import api

    round_ = api.fiber_material(
        BakeInputs("polyester", "disperse_red_1", 0.01, "polyester_round", TINY), "fitted"
    )
    round_fit = round_["fibercloth_fit"].to_dict()
    trilobal = api.fiber_material(
        BakeInputs("polyester", "disperse_red_1", 0.01, "polyester_trilobal", TINY), "fitted"
    )
    assert round_.name != trilobal.name
    assert round_["fibercloth_bake"]["cross_section"] == "polyester_round"
    assert round_["fibercloth_fit"].to_dict() == round_fit
    assert trilobal["fibercloth_bake"]["cross_section"] == "polyester_trilobal"


def test_another_bake_quality_does_not_rewrite_an_earlier_material(blender):
    from fibercloth_addon.blender import api

    finer = Quality(n_theta_o=8, n_phi_o=16, n_psi=2, rays_per_incidence=4_000)
    coarse = api.fiber_material(BakeInputs("polyester", quality=TINY), "fitted")
    coarse_cache = coarse["fibercloth_bake_cache"], coarse["fibercloth_fit"].to_dict()
    fine = api.fiber_material(BakeInputs("polyester", quality=finer), "fitted")
    assert coarse.name != fine.name
    assert (coarse["fibercloth_bake_cache"], coarse["fibercloth_fit"].to_dict()) == coarse_cache


def test_bake_scene_keeps_an_osl_material_osl(blender):
    bpy = blender
    from fibercloth_addon.blender import api

    obj = api.generate_yarn(
        [api.default_path(1e-3)],
        "polyester",
        None,
        0.0,
        YARN,
        "y",
        closure="fitted",
        quality="draft",
        shading="osl",
    )
    material = obj.data.materials[0]
    assert any(n.bl_idname == "ShaderNodeScript" for n in material.node_tree.nodes)
    count = len(bpy.data.materials)
    (record,) = api.bake_scene()
    assert record["material"] == material.name
    assert len(bpy.data.materials) == count
    rebuilt = bpy.data.materials[record["material"]]
    assert any(n.bl_idname == "ShaderNodeScript" for n in rebuilt.node_tree.nodes)


def test_volume_scattering_comes_from_the_draft_table_just_baked(blender):
    from fibercloth_addon.blender import api

    table = bake(BakeInputs("polyester", "disperse_red_1", 0.01, quality="draft"))
    albedo, _ = volume_scattering(table)
    expected_phase = volume_phase(table)
    weave = api.swatch_weave("polyester", YARN, 2, 2, "plain")
    obj = api.build_swatch_volume("polyester", "disperse_red_1", 0.01, YARN, weave)
    material = obj.data.materials[0]
    lobes = ("ShaderNodeVolumeScatter", "ShaderNodeVolumePrincipled")  # a lobe each
    scatters = [n for n in material.node_tree.nodes if n.bl_idname in lobes]
    colour = np.sum([tuple(n.inputs["Color"].default_value)[:3] for n in scatters], axis=0)
    np.testing.assert_allclose(colour, albedo, rtol=1e-6)
    recorded = material["fibercloth_volume"]["phase"].to_dict()
    assert recorded == pytest.approx(expected_phase.__dict__ | {"kind": recorded["kind"]})
    assert recorded["kind"] == expected_phase.kind


def test_a_bake_builds_the_look_it_started_with(blender):
    """Edits made in the panel while a (modal) bake runs do not change what it builds."""
    bpy = blender
    from fibercloth_addon.blender.materials import BakeSession

    s = bpy.context.scene.fibercloth
    s.fiber_type, s.dye, s.depth_of_shade, s.quality = "polyester", "disperse_red_1", 1.0, "draft"
    session = BakeSession(s.to_preset())
    s.depth_of_shade = 3.0  # the artist edits the panel during the bake
    table = session.run()
    material = session.finish()
    assert table.meta["depth_of_shade"] == pytest.approx(0.01)
    assert material["fibercloth_bake"]["depth_of_shade"] == pytest.approx(0.01)
    assert material["fibercloth_bake"]["table"] == table.meta["key"]
    assert [m.name for m in bpy.data.materials] == [material.name]
