"""Structured volumes in Blender: VDB files, placement, shaders, and Cycles renders
against the analytic laws and the explicit-curve reference."""

import math

import numpy as np
import pytest

from fibercloth_addon.blender import api, volume
from fibercloth_addon.blender.compat import set_volume_biased
from fibercloth_addon.core.textile.yarn import default_yarn
from fibercloth_addon.core.volume import transmittance
from fibercloth_addon.core.volume.transmittance import effective_extinction
from fibercloth_addon.core.volume.voxelize import VoxelGrid
from fibercloth_dev.render_helpers import black_material, render_linear, setup_backlit

N, H = 12, 2e-6


def uniform_slab(mean, var, m_zz):
    """A cube of N^3 voxels (one empty voxel around) of uniform statistics and an
    orientation tensor with M_zz = m_zz (fibers partly along the view axis z)."""
    inner = np.arange(1, N - 1)
    ijk = (
        np.stack(np.meshgrid(inner, inner, inner, indexing="ij"), -1)
        .reshape(-1, 3)
        .astype(np.int32)
    )
    n = len(ijk)
    orient = np.zeros((n, 6), np.float32)
    orient[:, 0], orient[:, 2] = 1.0 - m_zz, m_zz
    return VoxelGrid(
        np.zeros(3),
        H,
        (N, N, N),
        2,
        ijk,
        np.full(n, mean, np.float32),
        np.full(n, var, np.float32),
        np.zeros(n, np.float32),
        orient,
    )


def test_vdb_holds_only_the_grids_read_with_units_and_placement(blender, tmp_path):
    bpy = blender
    grid = uniform_slab(1e5, 1e11, 0.5)
    path = volume.write_vdb(grid, tmp_path / "slab.vdb", volume.grids_read("beer_lambert", False))
    obj = volume.volume_object(path, "Slab")
    assert [g.name for g in obj.data.grids] == ["sigma_mean"]
    (meta,) = volume.grid_metadata(path).values()
    assert meta["units"] == "1/m" and meta["voxel_size_m"] == H  # a double, exactly
    assert meta["class"] == "fog volume"
    bpy.context.view_layer.update()
    # Voxel ijk's value sits at index ijk (cell centred): world origin + (ijk + 1/2) h.
    np.testing.assert_allclose(np.array(obj.matrix_world)[:3, 3], grid.origin_m + 0.5 * H)
    np.testing.assert_allclose(np.diag(np.array(obj.matrix_world))[:3], H)
    low, _ = api.objects_bounds([obj])
    # Blender's bounds: 5.0 from voxel (0,0,0)'s min corner, 4.2 and 4.5 from its centre.
    assert np.all(np.abs(low - grid.origin_m) <= 0.5 * H * (1 + 1e-3))
    assert obj.data.render.space == "WORLD"
    names = volume.grids_read("gamma", True)
    assert names[:2] == ("sigma_mean", "sigma_var") and len(names) == 8
    with pytest.raises(ValueError, match="law"):
        volume.grids_read("beer", True)


@pytest.mark.parametrize("shading", ["svm", "osl"])
def test_uniform_slab_renders_the_gamma_law(blender, tmp_path, shading):
    """An orthographic camera looks along z through a slab of thickness L = 10 h with
    mean 1e5 /m, variance 1e11 /m^2 and M_zz = 0.5 (s = sqrt(0.5)): the transmitted
    light must equal exp(-sigma_eff(s m, s^2 v, h) L) = 0.414, far from Beer-Lambert
    (0.243). Tolerance: 4 standard errors of the image mean plus 1 % for the slab's
    interpolated faces."""
    bpy = blender
    grid = uniform_slab(1e5, 1e11, 0.5)
    path = volume.write_vdb(grid, tmp_path / "slab.vdb", volume.grids_read("gamma", True))
    obj = volume.volume_object(path, "Slab")
    bpy.context.view_layer.update()
    setup_backlit([obj], resolution=16, samples=8, crop=0.3)
    bpy.context.scene.cycles.shading_system = shading == "osl"
    material = volume.volume_material("slab", H, "gamma", True, (0.0, 0.0, 0.0), 0.0, shading)
    obj.data.materials.append(material)
    if shading == "osl":
        assert any(
            n.bl_idname == "ShaderNodeScript" and n.script.name == volume.SHADER_TEXT
            for n in material.node_tree.nodes
        )
    pixels = render_linear()[..., 0]
    s = math.sqrt(0.5)
    expected = math.exp(-float(effective_extinction(1e5 * s, 1e11 * s * s, H)) * (N - 2) * H)
    beer = math.exp(-1e5 * s * (N - 2) * H)
    tolerance = 4 * pixels.std() / math.sqrt(pixels.size) + 0.01
    assert abs(pixels.mean() - expected) <= tolerance, (pixels.mean(), expected, beer)
    assert abs(beer - expected) > 10 * tolerance


@pytest.mark.usefixtures("blender")
def test_backlit_swatch_gamma_volume_halves_beer_lamberts_error(tmp_path):
    """Black silk fibers (the default silk yarn with 30 fibers per ply, 3 x 3 plain
    weave) in front of a uniform light: explicit curves (reference), then Beer-Lambert
    and gamma volumes of the same fibers (native nodes). The gamma volume's error in
    mean transmitted light is at most half Beer-Lambert's; a second build re-uses the
    VDB by its content hash."""
    yarn = default_yarn("silk", fibers_per_ply=30)
    weave = api.swatch_weave("silk", yarn, 3, 3, "plain")
    curves = api.build_swatch("silk", None, 0.0, yarn, weave)
    for obj in curves:
        obj.data.materials.clear()
        obj.data.materials.append(black_material())
    setup_backlit(curves, resolution=48, samples=32)
    reference = render_linear()[..., 0].mean()
    for obj in curves:
        obj.hide_render = True
    means = {}
    for law in ("beer_lambert", "gamma"):
        vol = api.build_swatch_volume(
            "silk",
            None,
            0.0,
            yarn,
            weave,
            law=law,
            albedo=(0, 0, 0),
            anisotropy=0.0,
            directory=str(tmp_path),
            name=f"V_{law}",
        )
        assert vol["fibercloth_cache"] == "miss"
        means[law] = render_linear()[..., 0].mean()
        vol.hide_render = True
    error = {law: abs(m - reference) for law, m in means.items()}
    assert 0.05 < reference < 0.95
    print(f"backlit swatch: reference {reference:.4f}, volumes {means}")
    assert error["gamma"] <= 0.5 * error["beer_lambert"], (reference, means)
    again = api.build_swatch_volume(
        "silk",
        None,
        0.0,
        yarn,
        weave,
        law="gamma",
        albedo=(0, 0, 0),
        anisotropy=0.0,
        directory=str(tmp_path),
        name="V_gamma",
    )
    assert again["fibercloth_cache"] == "hit"


def test_gamma_series_cutoff_agrees_in_python_nodes_and_osl(blender, tmp_path):
    """Python, the node group and the OSL shader share one series cut-off for
    log1p(x)/x. A uniform slab (mean 1e5 /m, no orientation, 10 voxels of 2 um) with
    x = v h / m just below and just above SERIES_CUTOFF (the directional shaders, with
    the fibers across the view so s = 1): the node group's transmittance
    equals exp(-sigma_eff L_eff) from ``effective_extinction`` to 2e-4 relative (float32
    rounding at the cut-off is ~1e-4; L_eff is measured by a Beer-Lambert render of the
    same slab, which absorbs the interpolated faces). The OSL shader is continuous
    across the cut-off to 3e-4 (a wrong series or cut-off would jump by tau x / 2 =
    1e-3) and within 1.5 % of the nodes: Cycles reads OSL volume attributes
    stochastically, which biases the nonlinear law at the slab's faces (README).
    Renders share the seed, so most of their noise is common."""
    bpy = blender
    mean = 1e5
    cutoff = transmittance.SERIES_CUTOFF
    xs = {"beer": 0.0, "below": 0.999 * cutoff, "above": 1.001 * cutoff}
    found = {}
    for shading in ("svm", "osl"):
        bpy.context.scene.cycles.shading_system = shading == "osl"
        for label, x in xs.items():
            path = volume.write_vdb(
                uniform_slab(mean, x * mean / H, 0.0),
                tmp_path / f"{shading}-{label}.vdb",
                volume.grids_read("gamma", True),
            )
            obj = volume.volume_object(path, f"Slab {shading} {label}")
            law = "beer_lambert" if label == "beer" else "gamma"
            obj.data.materials.append(  # directional: the shaders evaluate the series (s = 1)
                volume.volume_material(
                    f"slab {shading} {label}", H, law, True, (0.0, 0.0, 0.0), 0.0, shading
                )
            )
            bpy.context.view_layer.update()
            setup_backlit([obj], resolution=16, samples=16, crop=0.3)
            # Ray-marched for both: deterministic enough to compare at 1e-4 (OSL renders
            # are null-scattered by default in 5.0, which is unbiased but noisy).
            set_volume_biased(bpy.context.scene, True)
            found[shading, label] = float(np.mean(render_linear()[..., 0], dtype=np.float64))
            bpy.data.objects.remove(obj)
    length = -math.log(found["svm", "beer"]) / mean
    for label in ("below", "above"):
        expected = math.exp(-float(effective_extinction(mean, xs[label] * mean / H, H)) * length)
        assert found["svm", label] == pytest.approx(expected, rel=2e-4), (label, found)
        assert found["osl", label] == pytest.approx(found["svm", label], rel=0.015), (label, found)
    python_ratio = (
        float(
            effective_extinction(mean, xs["above"] * mean / H, H)
            - effective_extinction(mean, xs["below"] * mean / H, H)
        )
        * length
    )
    assert found["osl", "below"] / found["osl", "above"] == pytest.approx(
        math.exp(python_ratio), abs=3e-4
    ), found


@pytest.mark.parametrize(
    "corruption", ["garbage", "cut short", "another key's VDB", "missing grid"]
)
def test_corrupt_or_foreign_vdb_is_reported_and_rebuilt(blender, tmp_path, corruption):
    """The swatch volume's VDB is named by its content key and verified (its bytes by
    the checksum beside it, key and grid names in its metadata) before reuse: a
    garbage file, one that lost its last 300 bytes (its headers still read), another
    swatch's VDB copied over it with its checksum, or one lacking a grid the shader
    reads is reported once and rebuilt."""
    from fibercloth_addon.core.base.cache_entries import CacheWarning
    from fibercloth_addon.core.base.storage import checksum_path

    def copy_over(source) -> None:  # the file and its checksum: only metadata can tell
        path.write_bytes(source.read_bytes())
        checksum_path(path).write_text(checksum_path(source).read_text())

    yarn = default_yarn("silk", plies=1, fibers_per_ply=4)
    weave = api.swatch_weave("silk", yarn, 2, 2, "plain")
    first = api.build_swatch_volume("silk", None, 0.0, yarn, weave, directory=str(tmp_path))
    (path,) = tmp_path.glob("*.vdb")
    if corruption == "garbage":
        path.write_bytes(b"not a vdb")
    elif corruption == "cut short":
        path.write_bytes(path.read_bytes()[:-300])
    elif corruption == "another key's VDB":
        other = api.swatch_weave("silk", yarn, 3, 2, "plain")
        api.build_swatch_volume("silk", None, 0.0, yarn, other, directory=str(tmp_path / "o"))
        (foreign,) = (tmp_path / "o").glob("*.vdb")
        copy_over(foreign)
    else:
        api.build_swatch_volume(
            "silk",
            None,
            0.0,
            yarn,
            weave,
            law="beer_lambert",
            directional=False,
            directory=str(tmp_path / "o"),
        )
        (fewer,) = (tmp_path / "o").glob("*.vdb")
        copy_over(fewer)
    with pytest.warns(CacheWarning, match="rebuilding it"):
        again = api.build_swatch_volume("silk", None, 0.0, yarn, weave, directory=str(tmp_path))
    assert first["fibercloth_cache"] == "miss" and again["fibercloth_cache"] == "miss"
    assert {g.name for g in again.data.grids} == set(volume.grids_read("gamma", True))
    third = api.build_swatch_volume("silk", None, 0.0, yarn, weave, directory=str(tmp_path))
    assert third["fibercloth_cache"] == "hit"


@pytest.mark.usefixtures("blender")
def test_precomputed_gamma_volume_reads_agree_between_osl_and_nodes(tmp_path):
    """Without direction the gamma law is one precomputed grid, so both shaders only
    scale a read value; OSL volumes are null-scattered (``set_cycles``), because ray
    marching exp(-sigma dt) of OSL's stochastic reads is biased bright (0.291 against
    0.267 here). On a backlit close-up of a 3 x 3 swatch (black fibers, where the
    shaders used to differ by 0.320 against 0.286) the ray-marched node render and the
    null-scattered OSL render agree within 4 standard errors of their per-pixel
    difference."""
    import bpy

    yarn = default_yarn("silk", fibers_per_ply=30)
    weave = api.swatch_weave("silk", yarn, 3, 3, "plain")
    images = {}
    for shading in ("svm", "osl"):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.context.scene.cycles.shading_system = shading == "osl"
        vol = api.build_swatch_volume(
            "silk",
            None,
            0.0,
            yarn,
            weave,
            law="gamma",
            shading=shading,
            directional=False,
            albedo=(0, 0, 0),
            anisotropy=0.0,
            directory=str(tmp_path),
        )
        assert {g.name for g in vol.data.grids} == {"sigma_eff"}
        setup_backlit([vol], resolution=64, samples=16, crop=0.3)
        images[shading] = render_linear()[..., 0].astype(np.float64)
    difference = images["svm"] - images["osl"]  # the image structure cancels, noise stays
    tolerance = 4 * difference.std() / math.sqrt(difference.size)
    print(
        "precomputed gamma close-up: nodes",
        images["svm"].mean(),
        "OSL",
        images["osl"].mean(),
        "4 SE",
        tolerance,
    )
    assert abs(difference.mean()) <= tolerance


def reference_two_lobe(material, albedo, phase) -> None:
    """Replace the material's closures by the plain translation of a two-lobe HG:
    Volume Absorption (sigma (1 - albedo)) + Volume Scatter (w albedo, g) + Volume
    Scatter ((1 - w) albedo, g2) - three volume closure nodes, which Cycles counts as
    96 closures and warns about, but renders as written."""
    tree = material.node_tree
    group = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeGroup")
    for node in [n for n in tree.nodes if n.bl_idname in CLOSURE_NODES]:
        tree.nodes.remove(node)
    sigma = group.outputs["extinction"]
    absorb = tree.nodes.new("ShaderNodeVolumeAbsorption")
    absorb.inputs["Color"].default_value = (*albedo, 1.0)
    total = absorb.outputs[0]
    tree.links.new(sigma, absorb.inputs["Density"])
    for share, g in ((phase.weight, phase.g), (1.0 - phase.weight, phase.g2)):
        scatter = tree.nodes.new("ShaderNodeVolumeScatter")
        scatter.inputs["Color"].default_value = (*(share * a for a in albedo), 1.0)
        scatter.inputs["Anisotropy"].default_value = g
        tree.links.new(sigma, scatter.inputs["Density"])
        add = tree.nodes.new("ShaderNodeAddShader")
        tree.links.new(total, add.inputs[0])
        tree.links.new(scatter.outputs[0], add.inputs[1])
        total = add.outputs[0]
    output = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    tree.links.new(total, output.inputs["Volume"])


CLOSURE_NODES = {
    "ShaderNodeVolumeAbsorption",
    "ShaderNodeVolumeScatter",
    "ShaderNodeVolumePrincipled",
    "ShaderNodeAddShader",
}


def test_a_two_lobe_volume_renders_as_written_in_two_closure_nodes(blender, tmp_path, capfd):
    """A two-lobe HG volume (albedo 0.9 / 0.6 / 0.3, w = 0.7, g = 0.6, g2 = -0.4) over
    a uniform light: Principled Volume + one Volume Scatter (two closure nodes, no
    "closures exceeded" warning) renders the same mean colour as the three-node
    translation, within 4 standard errors of the difference of means (estimated
    from two seeds of each)."""
    from fibercloth_addon.core.optics.phase import Phase

    bpy = blender
    albedo, phase = (0.9, 0.6, 0.3), Phase("hg2", 0.6, g2=-0.4, weight=0.7)
    grid = uniform_slab(4e4, 0.0, 0.0)
    path = volume.write_vdb(grid, tmp_path / "slab.vdb", volume.grids_read("beer_lambert", False))
    obj = volume.volume_object(path, "Slab")
    bpy.context.view_layer.update()
    setup_backlit([obj], resolution=16, samples=16, crop=0.3)
    means = {}
    for variant in ("two nodes", "three nodes"):
        material = volume.volume_material(variant, H, "beer_lambert", False, albedo, phase, "svm")
        if variant == "three nodes":
            reference_two_lobe(material, albedo, phase)
        else:
            kinds = [n.bl_idname for n in material.node_tree.nodes]
            assert sum(k in CLOSURE_NODES - {"ShaderNodeAddShader"} for k in kinds) == 2
        obj.data.materials.clear()
        obj.data.materials.append(material)
        capfd.readouterr()
        runs = []
        for seed in (1, 2):
            bpy.context.scene.cycles.seed = seed
            runs.append(render_linear()[..., :3].reshape(-1, 3).mean(axis=0))
        log = capfd.readouterr().err
        if variant == "two nodes":
            assert "closures exceeded" not in log, log[-500:]
        means[variant] = np.array(runs)
    difference = means["two nodes"].mean(axis=0) - means["three nodes"].mean(axis=0)
    spread = np.abs(np.diff(means["two nodes"], axis=0)) + np.abs(
        np.diff(means["three nodes"], axis=0)
    )
    error = spread[0] / math.sqrt(2)  # the standard error of each two-seed mean, at most
    # (Measured: differences ~1e-6 against errors ~1e-3 - both graphs draw the same
    # lobes from the same seeds; dropping the absorption colour made it 0.13.)
    assert np.all(np.abs(difference) <= 4 * error), (difference, error)
    assert means["two nodes"].mean() > 0.05  # light passes and scatters
