"""Knits on a Blender mesh: the knit preset through Weave onto Mesh and the CLI, and
the representations knits do not have yet refused with the scene unchanged."""

import json

import pytest
from test_cli import build_on_saved_mesh, read_back

from fibercloth_addon.blender import api
from fibercloth_addon.core.fabric import fibers_in_yarn
from fibercloth_addon.core.presets import resolve_preset


def test_the_knit_preset_knits_onto_a_mesh(blender, tmp_path, monkeypatch):
    """wool_jersey_blue over a 15.2 mm plane: one Curves object of the fiber material,
    its courses along U at the preset's 5 wales per cm (int(1.52 cm x 5) = 7), as many
    courses of 7/cm as fit beside the loops' reach (the layout recorded on it)."""
    monkeypatch.setenv("FIBERCLOTH_CACHE", str(tmp_path))
    bpy = blender
    bpy.ops.mesh.primitive_plane_add(size=0.0152)
    plane = bpy.context.active_object
    look = resolve_preset("wool_jersey_blue")
    (knit,) = api.weave_onto_mesh(look, plane)
    assert knit.type == "CURVES" and knit.name == "FiberCloth_knit"
    summary = json.loads(knit["fibercloth_surface"])
    assert summary["pattern"] == "stockinette" and summary["wales"] == 7
    reach = summary["loop"]["loop_height_m"] + 2 * summary["loop"]["diameter_m"]
    assert summary["courses"] == int((0.0152 - reach) / (0.01 / 7.0)) + 1
    assert len(knit.data.curves) > 100 and knit.data.materials[0] is not None


def test_knits_refuse_level_of_detail_and_leave_the_scene_unchanged(blender, tmp_path):
    bpy = blender
    bpy.ops.mesh.primitive_plane_add(size=0.015)
    plane = bpy.context.active_object
    before = len(bpy.data.objects)
    with pytest.raises(Exception, match="knits are built as fiber curves"):
        api.weave_onto_mesh(resolve_preset("wool_jersey_blue"), plane, representation="auto")
    assert len(bpy.data.objects) == before


def test_cli_knits_onto_a_mesh_in_a_blend(tmp_path):
    plane = "bpy.ops.mesh.primitive_plane_add(size=0.0122); bpy.context.active_object.name = 'Cuff'"
    out = build_on_saved_mesh(tmp_path, plane, "Cuff", "--preset", "wool_jersey_blue")
    pattern, wales = read_back(
        out,
        "s = json.loads(bpy.data.objects['FiberCloth_knit']['fibercloth_surface']);"
        "print(s['pattern'], s['wales'])",
    ).split()
    assert pattern == "stockinette" and int(wales) == 6  # int(1.22 cm x 5)


def test_the_panel_carries_the_knit_and_the_operator_knits(blender, tmp_path, monkeypatch):
    """Knitted on in the panel: to_preset holds the knit, apply_preset restores it, and
    Weave onto Mesh knits the active mesh and says so."""
    monkeypatch.setenv("FIBERCLOTH_CACHE", str(tmp_path))
    bpy = blender
    s = bpy.context.scene.fibercloth
    assert bpy.ops.fibercloth.preset_apply(name="wool_jersey_blue") == {"FINISHED"}
    assert s.use_knit and s.to_preset().knit == resolve_preset("wool_jersey_blue").knit
    s.knit_pattern = "garter"
    bpy.ops.mesh.primitive_plane_add(size=0.012)
    assert bpy.ops.fibercloth.weave_onto_mesh() == {"FINISHED"}
    (knit,) = [o for o in bpy.data.objects if o.type == "CURVES"]
    assert json.loads(knit["fibercloth_surface"])["pattern"] == "garter"


def test_a_knit_preset_builds_a_knitted_swatch(blender, tmp_path, monkeypatch):
    """api.build of a knit look: a flat swatch of warps wales x wefts courses (not a
    woven swatch that would drop the knit); volume refused by name."""
    monkeypatch.setenv("FIBERCLOTH_CACHE", str(tmp_path))
    look = resolve_preset("wool_jersey_blue").replace(warps=3, wefts=2)
    (swatch,), chosen = api.build(look)
    assert chosen == "curves" and swatch.name == "FiberKnit"
    yarn_fibers = look.yarn.plies * round(
        fibers_in_yarn(look.knit.tex, "wool") / look.yarn.plies
    )  # each of the 2 courses holds the tex's fibers (hairs besides)
    assert len(swatch.data.curves) >= 2 * yarn_fibers
    with pytest.raises(Exception, match="knits are built as fiber curves"):
        api.build(look, representation="volume")
