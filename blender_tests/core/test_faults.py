"""Fault corpus, core (no bpy): corrupt and foreign cache entries are reported and
rebuilt, nothing non-finite is cached, work-scaling inputs are bounded, API arguments
are checked at the boundary, presets refuse what they do not understand."""

import json
import math
import shutil
import warnings

import numpy as np
import pytest

from fibercloth_addon.core.base import storage
from fibercloth_addon.core.base.cache_entries import CacheWarning
from fibercloth_addon.core.base.errors import InputError, WorkError
from fibercloth_addon.core.base.options import check_render_budget
from fibercloth_addon.core.optics import fit
from fibercloth_addon.core.optics.baking import BakeInputs, bake, table_location
from fibercloth_addon.core.optics.quality import Quality
from fibercloth_addon.core.optics.tables import Table
from fibercloth_addon.core.presets.library import (
    MAX_PRESET_BYTES,
    load_preset,
    preset_files,
    resolve_preset,
)
from fibercloth_addon.core.presets.schema import PresetError
from fibercloth_addon.core.textile.paths import as_polyline
from fibercloth_addon.core.textile.swatch import swatch_bundles, swatch_weave
from fibercloth_addon.core.textile.yarn import YarnSpec, default_yarn, yarn_bundles
from fibercloth_addon.core.volume.voxelize import Segments, voxelize

TINY = Quality(n_theta_o=8, n_phi_o=16, n_psi=2, rays_per_incidence=2_000)


def tiny_bake(cache, **kw):
    return bake(
        BakeInputs("polyester", "disperse_red_1", 0.01, quality=TINY, cache_dir=cache, **kw),
        workers=1,
    )


def rebuilt_after(cache, corrupt) -> tuple[Table, list]:
    """Bake, corrupt the cached entry with ``corrupt(path)``, bake again: returns the
    second table and the warnings it raised."""
    first = tiny_bake(cache)
    path = table_location(
        BakeInputs("polyester", "disperse_red_1", 0.01, quality=TINY, cache_dir=cache)
    ).path
    corrupt(path, first)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        second = tiny_bake(cache)
    return first, second, [w for w in caught if issubclass(w.category, CacheWarning)]


def _rewrite(path, first, **changes):
    """A well-formed entry with ``changes`` applied and a correct checksum."""
    arrays = {**first.arrays(), **changes.pop("arrays", {})}
    meta = {**{k: v for k, v in first.meta.items() if k != "cache"}, **changes}
    table = Table(meta=meta, **arrays)
    np.savez_compressed(
        path, **table.arrays(), meta=np.array(json.dumps(meta)), checksum=np.array(table.checksum())
    )


CORRUPTIONS = {
    "empty file": lambda path, first: path.write_bytes(b""),
    "truncated": lambda path, first: path.write_bytes(
        path.read_bytes()[: path.stat().st_size // 2]
    ),
    "altered bytes": lambda path, first: np.savez_compressed(
        path,
        **{**first.arrays(), "values": first.values * 2},
        meta=np.array(json.dumps(first.meta)),
        checksum=np.array(first.checksum()),
    ),
    "NaN values": lambda path, first: _rewrite(
        path, first, arrays={"values": np.full_like(first.values, np.nan)}
    ),
    "wrong shape": lambda path, first: _rewrite(path, first, arrays={"width": first.width[:1]}),
    "another key's table": lambda path, first: _rewrite(path, first, key="0" * 32),
    "not a table": lambda path, first: path.write_text("hello"),
}


@pytest.mark.parametrize("kind", sorted(CORRUPTIONS))
def test_corrupt_or_foreign_table_is_reported_once_and_rebuilt(tmp_path, kind):
    first, second, caught = rebuilt_after(tmp_path, CORRUPTIONS[kind])
    assert len(caught) == 1 and "rebuilding" in str(caught[0].message)
    assert second.meta["cache"] == "miss" and second.meta["key"] == first.meta["key"]
    np.testing.assert_array_equal(second.values, first.values)  # same seed, same table
    assert tiny_bake(tmp_path).meta["cache"] == "hit"  # the rebuilt entry is good


def test_non_finite_tables_are_never_cached(tmp_path):
    table = tiny_bake(tmp_path)
    bad = Table(meta=dict(table.meta), **{**table.arrays(), "albedo": table.albedo * np.nan})
    with pytest.raises(WorkError, match="non-finite value in the table's albedo"):
        bad.save(tmp_path / "bad.npz")
    assert not (tmp_path / "bad.npz").exists()
    assert not list(tmp_path.glob(".*"))  # no temporary file left
    nan_values = Table(meta=dict(table.meta), **{**table.arrays(), "values": table.values * np.nan})
    with pytest.raises(WorkError, match="non-finite"):
        fit.fit_table(
            nan_values,
            fit.physical_default("polyester", "disperse_red_1", 0.01),
            tmp_path,
            max_evaluations=8,
        )
    assert not list(tmp_path.glob("fit-*.json"))


FIT_CORRUPTIONS = {
    "broken JSON": lambda path: path.write_text('{"params": '),
    "NaN error": lambda path: path.write_text(
        path.read_text().replace('"error": ', '"error": NaN, "x": ', 1)
    ),
    "another key's fit": lambda path: path.write_text(
        json.dumps({**json.loads(path.read_text()), "key": "fit-0"})
    ),
    "missing field": lambda path: path.write_text(
        json.dumps({k: v for k, v in json.loads(path.read_text()).items() if k != "params"})
    ),
    "out-of-range parameter": lambda path: path.write_text(
        json.dumps(
            {
                **json.loads(path.read_text()),
                "params": {**json.loads(path.read_text())["params"], "ior": -1},
            }
        )
    ),
}


@pytest.mark.parametrize("kind", sorted(FIT_CORRUPTIONS))
def test_corrupt_or_foreign_fit_is_reported_once_and_refitted(tmp_path, kind):
    table = tiny_bake(tmp_path)
    default = fit.physical_default("polyester", "disperse_red_1", 0.01)
    first = fit.fit_table(table, default, tmp_path, max_evaluations=12)
    (path,) = tmp_path.glob("fit-*.json")
    FIT_CORRUPTIONS[kind](path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        second = fit.fit_table(table, default, tmp_path, max_evaluations=12)
    assert len([w for w in caught if issubclass(w.category, CacheWarning)]) == 1
    assert second.cache == "miss" and second.params == first.params and math.isfinite(second.error)
    assert fit.fit_table(table, default, tmp_path, max_evaluations=12).cache == "hit"


@pytest.mark.parametrize(
    "field, value",
    [
        ("rays_per_incidence", -10),
        ("rays_per_incidence", 0),
        ("n_theta_o", 0),
        ("n_theta_o", 7),
        ("n_phi_o", 1),
        ("n_psi", 0),
        ("rays_per_incidence", 2.5),
    ],
)
def test_quality_is_checked_at_the_boundary(field, value):
    values = {"n_theta_o": 8, "n_phi_o": 16, "n_psi": 2, "rays_per_incidence": 2000, field: value}
    with pytest.raises(InputError, match=f"Quality.{field}"):
        Quality(**values)


def test_cache_folder_that_is_a_file_is_refused_before_any_work(tmp_path):
    blocker = tmp_path / "cache"
    blocker.write_text("not a folder")
    with pytest.raises(InputError, match="is a file, not a folder"):
        bake(BakeInputs("polyester", quality="draft", cache_dir=blocker))


def test_table_eval_refuses_nan_or_infinite_angles(tmp_path):
    table = tiny_bake(tmp_path)
    for bad in (math.nan, math.inf):
        with pytest.raises(InputError, match="theta_o"):
            table.eval(0.3, 0.0, bad, 0.0)


def test_zero_length_segments_carry_no_extinction_and_no_nan(tmp_path):
    rng = np.random.default_rng(1)
    start = rng.uniform(0, 1e-3, (50, 3))
    segs = Segments(start, start + rng.normal(0, 1e-4, (50, 3)), np.full(50, 5e-6))
    with_zero = Segments(
        np.vstack([segs.start, start[:5]]), np.vstack([segs.end, start[:5]]), np.full(55, 5e-6)
    )
    clean, padded = voxelize(segs, voxel_size_m=5e-5), voxelize(with_zero, voxel_size_m=5e-5)
    assert np.all(np.isfinite(padded.orientation)) and np.all(np.isfinite(padded.sigma_var))
    np.testing.assert_allclose(padded.sigma_mean, clean.sigma_mean)
    with pytest.raises(InputError, match="zero length"):
        voxelize(Segments(start, start, np.full(50, 5e-6)), voxel_size_m=5e-5)


@pytest.mark.parametrize(
    "points, message",
    [
        ([[0, 0, 0], [1e200, 0, 0]], "beyond"),
        ([[0, 0, 0], [math.nan, 0, 0]], "NaN"),
        ([[0, 0, 0]], "at least 2 points"),
    ],
)
def test_paths_are_checked_at_the_boundary(points, message):
    with pytest.raises(InputError, match=message):
        as_polyline(points, "path")


def test_work_that_scales_is_bounded_before_it_starts():
    """Each refusal is immediate (no allocation) and names the limit to raise."""
    silk = default_yarn("silk")
    fine_twist = YarnSpec(fiber_pitch_m=1e-9)
    with pytest.raises(InputError, match="MAX_YARN_POINTS"):
        yarn_bundles([[0, 0, 0], [5e-3, 0, 0]], fine_twist, 5e-6)
    with pytest.raises(InputError, match="MAX_YARN_POINTS"):
        yarn_bundles([[0, 0, 0], [1000.0, 0, 0]], silk, 5e-6)  # a 1 km yarn
    biggest = YarnSpec(plies=16, fibers_per_ply=2000)
    with pytest.raises(InputError, match="MAX_BUILD_POINTS"):
        swatch_bundles("silk", biggest, swatch_weave("silk", biggest, 64, 64))
    segs = Segments(np.zeros((1, 3)), np.full((1, 3), 1e-3), np.full(1, 5e-6))
    with pytest.raises(InputError, match="MAX_VOXELS"):
        voxelize(segs, voxel_size_m=1e-10)
    with pytest.raises(InputError, match="MAX_PIXEL_SAMPLES"):
        check_render_budget(100_000, 100_000, 32)
    check_render_budget(320, 320, 32)


def good_preset() -> dict:
    return json.loads(preset_files()["silk_thread_orange"].read_text())


@pytest.mark.parametrize(
    "where, edit",
    [
        ("preset has unknown key", lambda d: d.update(colour="red")),
        ("preset.fiber has unknown key", lambda d: d["fiber"].update(diameter=3)),
        ("preset.dye has unknown key", lambda d: d["dye"].update(percent=1)),
        ("preset.cloth has unknown key", lambda d: d["cloth"].update(density=3)),
        ("preset.render has unknown key", lambda d: d["render"].update(engine="EEVEE")),
    ],
)
def test_unknown_preset_keys_are_refused_by_name(tmp_path, where, edit):
    data = good_preset()
    edit(data)
    path = tmp_path / "p.json"
    path.write_text(json.dumps(data))
    with pytest.raises(PresetError, match=where.replace(".", r"\.")):
        load_preset(path)


@pytest.mark.parametrize(
    "old, field",
    [
        ({"fiber": "nylon"}, r"preset \(version 1\)\.fiber must be one of"),
        ({"dye": "indigo"}, r"preset \(version 1\)\.dye must be one of"),
        ({"depth_of_shade": 2.0}, r"preset \(version 1\)\.depth_of_shade \(a fraction\)"),
        ({"colour": "red"}, r"preset \(version 1\) has unknown key"),
        ({"warps": 2.5}, r"preset \(version 1\)\.warps must be int"),
    ],
)
def test_version_1_errors_name_version_1_fields(tmp_path, old, field):
    data = {
        "version": 1,
        "name": "old",
        "fiber": "cotton",
        "dye": "reactive_blue_19",
        "depth_of_shade": 0.02,
        **old,
    }
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    with pytest.raises(PresetError, match=field):
        load_preset(path)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\xff\xfe{not utf-8", "not UTF-8 text"),
        (b"[" * 100_000 + b"]" * 100_000, "nested too deeply|nests deeper"),
        (b'{"version": 2, "a": ' + b'{"b": ' * 20 + b"1" + b"}" * 20 + b"}", "nests deeper"),
        (b"PK\x03\x04binary zip", "not UTF-8 text|not valid JSON"),
    ],
)
def test_unreadable_preset_files_name_the_file(tmp_path, content, message):
    path = tmp_path / "shared.json"
    path.write_bytes(content)
    with pytest.raises(PresetError, match=f"shared.json: ({message})|{message}") as error:
        load_preset(path)
    assert "shared.json" in str(error.value)


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"name": "a", "name": "b"}', "key 'name' appears twice"),
        ('{"version": 2, "yarn": {"plies": 2, "plies": 3}}', "key 'plies' appears twice"),
    ],
)
def test_preset_json_with_a_key_given_twice_is_refused(tmp_path, text, message):
    """json keeps the last of two equal keys silently; a preset that reads as two
    looks is refused, naming the key and the file."""
    path = tmp_path / "twice.json"
    path.write_text(text)
    with pytest.raises(PresetError, match=f"twice.json: {message}"):
        load_preset(path)


def test_preset_files_are_bounded_before_they_are_read_whole(tmp_path):
    """A 2 MB file is refused after reading MAX_PRESET_BYTES + 1 bytes; a device
    (/dev/zero, endless) is refused without reading."""
    big = tmp_path / "big.json"
    big.write_bytes(b" " * (MAX_PRESET_BYTES + 10) + b"{}")
    with pytest.raises(PresetError, match="big.json: over 1048576 bytes"):
        load_preset(big)
    with pytest.raises(PresetError, match="not a regular file"):
        resolve_preset("/dev/zero")


def test_a_layout_over_the_machines_memory_is_refused_before_any_centreline(monkeypatch):
    """A 4 m plane at 40 x 30 /cm: 6e9 centreline points, refused by MAX_PATH_POINTS at
    layout time; a 0.5 m one (9.6e7 points, 2.3 GB) on a machine of 2 GB: a garment
    streams its centrelines, a build holding them all is refused by its memory before
    any is made."""
    from fibercloth_addon.core.base import memory
    from fibercloth_addon.core.textile.fabric import Fabric
    from fibercloth_addon.core.textile.surface import UVSurface, surface_layout
    from fibercloth_dev.meshes import grid_mesh

    def plane(size):
        return UVSurface(
            *grid_mesh(2, 2, lambda u, v: (size * u, size * v, 0 * u), lambda u, v: (u, v))
        )

    with pytest.raises(InputError, match="MAX_PATH_POINTS"):
        surface_layout(plane(4.0), Fabric("plain"), "cotton")
    monkeypatch.setattr(memory, "physical_memory_bytes", lambda: 2e9)
    streamed = surface_layout(plane(0.5), Fabric("plain"), "cotton")  # a garment streams it
    with pytest.raises(InputError, match=r"need about 2.3 GB, over the 1.4 GB a build may use"):
        streamed.check_memory_to_hold()  # a build of every fiber would hold it all
    assert next(streamed.set_paths(0)).shape == (streamed.wefts * 16 + 1, 3)


def test_preset_paths_without_json_suffix_are_files_not_names(tmp_path):
    source = preset_files()["wool_plain_undyed"]
    plain = tmp_path / "look"  # no suffix
    shutil.copyfile(source, plain)
    assert resolve_preset(plain) == load_preset(source)
    with pytest.raises(PresetError, match="missing"):
        resolve_preset(tmp_path / "missing")
    with pytest.raises(PresetError, match="no preset called 'velvet'"):
        resolve_preset("velvet")
    with pytest.raises(PresetError, match="is a folder"):
        resolve_preset(tmp_path)


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def failing(handle):
        handle.write(b"partial")
        raise RuntimeError("writer broke")

    with pytest.raises(RuntimeError, match="writer broke"):
        storage.atomic_write(target, failing)
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["out.bin"]
