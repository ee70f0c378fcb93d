"""Preset library: bundled presets validate, round-trip exactly, old versions migrate,
malformed ones are refused naming the field, writes are atomic (no bpy)."""

import json
import math

import pytest

from fibercloth_addon.core.base import storage
from fibercloth_addon.core.base.errors import WorkError
from fibercloth_addon.core.presets.library import load_preset, preset_files, save_preset
from fibercloth_addon.core.presets.schema import PresetError, preset_from_dict, preset_to_dict


def test_bundled_library_covers_the_required_looks():
    files = preset_files()
    assert {
        "silk_thread_orange",
        "polyester_satin_red",
        "cotton_twill_blue",
        "cotton_mercerized_black",
        "wool_plain_undyed",
    } <= set(files)
    loaded = {name: load_preset(path) for name, path in files.items()}
    silk = loaded["silk_thread_orange"]
    assert (silk.fiber_type, silk.yarn.plies, silk.yarn.fibers_per_ply, silk.dye) == (
        "silk",
        3,
        90,
        "disperse_orange_3",
    )
    assert loaded["polyester_satin_red"].weave == "satin_5"
    assert loaded["cotton_twill_blue"].dye == "reactive_blue_19" and loaded[
        "cotton_twill_blue"
    ].weave.startswith("twill")
    assert loaded["cotton_mercerized_black"].fiber_type == "cotton_mercerized"
    assert loaded["wool_plain_undyed"].dye is None


def test_round_trip_is_exact(tmp_path):
    for name, path in preset_files().items():
        preset = load_preset(path)
        again = load_preset(save_preset(preset, tmp_path / f"{name}.json"))
        assert again == preset
        assert preset_to_dict(again) == preset_to_dict(preset)


def test_version_1_migrates():
    old = {
        "version": 1,
        "name": "old",
        "fiber": "cotton",
        "dye": "reactive_blue_19",
        "depth_of_shade": 0.02,
        "plies": 2,
        "fibers_per_ply": 40,
        "weave": "twill_2_1",
        "warps": 6,
    }
    preset = preset_from_dict(old)
    assert (
        preset.depth_of_shade == pytest.approx(0.02)
        and preset.yarn.plies == 2
        and preset.warps == 6
    )


def good():
    return json.loads(preset_files()["silk_thread_orange"].read_text())


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d["fiber"].update(type="nylon"), "preset.fiber.type"),
        (lambda d: d.pop("fiber"), "preset.fiber is missing"),
        (
            lambda d: d["dye"].update(depth_of_shade_percent=7.0),
            "preset.dye.depth_of_shade_percent",
        ),
        (
            lambda d: d["dye"].update(depth_of_shade_percent=math.nan),
            "preset.dye.depth_of_shade_percent",
        ),
        (
            lambda d: d["dye"].update(depth_of_shade_percent="1"),
            "preset.dye.depth_of_shade_percent must be float",
        ),
        (lambda d: d["yarn"].update(plies=0), "preset.yarn: plies"),
        (lambda d: d["yarn"].update(plies=2.5), "preset.yarn.plies must be int"),
        (lambda d: d["yarn"].update(twist=3), "preset.yarn.twist is not a yarn parameter"),
        (lambda d: d["cloth"].update(warps=True), "preset.cloth.warps must be int"),
        (lambda d: d["render"].update(quality="ultra"), "preset.render.quality"),
        (lambda d: d.update(version=99), "preset.version 99 is newer"),
        (lambda d: d.update(schema="other"), "preset.schema"),
    ],
)
def test_malformed_presets_name_the_field(edit, field):
    data = good()
    edit(data)
    with pytest.raises(PresetError, match=field.replace(".", r"\.").replace("(", r"\(")):
        preset_from_dict(data)


def test_bad_json_names_the_file(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"version": 2,')
    with pytest.raises(PresetError, match="broken.json: not valid JSON"):
        load_preset(path)


def test_interrupted_write_leaves_the_old_file(tmp_path, monkeypatch):
    preset = load_preset(preset_files()["silk_thread_orange"])
    target = save_preset(preset, tmp_path / "mine.json")
    before = target.read_text()

    def crash(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(storage.os, "replace", crash)
    with pytest.raises(WorkError, match="mine.json: disk full"):
        save_preset(preset, target)
    assert target.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["mine.json"]


def test_fabric_block_loads_validates_and_is_optional():
    """cloth.fabric gives the cloth in textile units (its pattern the preset's weave);
    a version 3 file has none; unknown keys and bad values are refused by name."""
    base = preset_to_dict(load_preset(preset_files()["cotton_twill_blue"]))
    preset = preset_from_dict(base)
    assert preset.fabric is not None and preset.fabric.pattern == preset.weave == "twill_3_1"
    assert (preset.fabric.ends_per_cm, preset.fabric.warp_tex) == (25.2, 59.0)
    old = {**base, "version": 3, "cloth": {"weave": "plain", "warps": 4, "wefts": 4}}
    assert preset_from_dict(old).fabric is None
    unknown = {**base, "cloth": {**base["cloth"], "fabric": {"ends": 30}}}
    with pytest.raises(PresetError, match=r"preset\.cloth\.fabric has unknown key"):
        preset_from_dict(unknown)
    bad = {**base, "cloth": {**base["cloth"], "fabric": {"ends_per_cm": 0.5}}}
    with pytest.raises(PresetError, match=r"preset\.cloth\.fabric: ends_per_cm"):
        preset_from_dict(bad)
    assert preset.replace(weave="plain").fabric.pattern == "plain"
