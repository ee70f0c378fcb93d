"""Structured fiber volumes in Blender: OpenVDB grids, a Volume object, and gamma-law
shading as an OSL script (internal text block) or as native nodes (SVM, GPU-ready)."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import bpy
import numpy as np

from ..core.base import storage
from ..core.base.cache_entries import discard_entry
from ..core.base.errors import InputError
from ..core.base.options import VOLUME_LAWS
from ..core.optics.phase import Phase
from ..core.volume.shares import dilated_shares, voxel_looks
from ..core.volume.transmittance import SERIES_CUTOFF, effective_extinction
from ..core.volume.vdb_format import FloatGrid, read_vdb_metadata, write_vdb_file
from ..core.volume.voxelize import ORIENTATION_COMPONENTS, VoxelGrid
from .compat import has_phase_functions
from .fiber_shaders import fresh_material
from .osl import script_node

MEAN, VAR, EFFECTIVE = "sigma_mean", "sigma_var", "sigma_eff"
ORIENT = tuple(f"orient_{c}" for c in ORIENTATION_COMPONENTS)  # orient_xx ... orient_yz
# The precomputed effective extinction enters the OSL shader as its Mean (UseGamma off).
OSL_SOCKETS = {
    MEAN: "Mean",
    EFFECTIVE: "Mean",
    VAR: "Variance",
    **{g: f"M{g[-2:]}" for g in ORIENT},
}
# A designed cloth's look per voxel (``core.volume.shares``): its albedo and HG mean cosine.
LOOK_GRIDS = ("look_albedo_r", "look_albedo_g", "look_albedo_b", "look_g")
SHADER_FILE = Path(__file__).resolve().parent.parent / "shaders" / "gamma_volume.osl"
SHADER_TEXT = "fibercloth_gamma_volume.osl"


def grids_read(law: str, directional: bool) -> tuple[str, ...]:
    """Names of the grids the shader reads for ``law`` (only these are written).

    Without direction the gamma law is precomputed per voxel in float64
    (``transmittance.effective_extinction`` at the voxel size) into one grid, so the
    shader only scales what it reads: Cycles 5.0 reads volume attributes by one-tap
    stochastic interpolation (OSL always; SVM unless only linear maths follows), and
    nonlinear maths on such reads is biased. The directional law still combines mean,
    variance and tensor nonlinearly in the shader."""
    if law not in VOLUME_LAWS:
        raise InputError(f"law must be one of {sorted(VOLUME_LAWS)}, got {law!r}")
    if not directional:
        return (EFFECTIVE,) if law == "gamma" else (MEAN,)
    return ((MEAN, VAR) if law == "gamma" else (MEAN,)) + ORIENT


def write_vdb(
    grid: VoxelGrid,
    filepath: "str | os.PathLike",
    names: Sequence[str],
    metadata: "dict[str, object] | None" = None,
    looks: "tuple[Sequence, Sequence, float] | None" = None,
) -> Path:
    """Write the named grids of ``grid`` to an OpenVDB file (atomically: a temporary
    file renamed into place) with ``core.volume.vdb_format``: one writer on every Blender,
    whether or not its build bundles an OpenVDB Python module (the bpy 4.2 wheel has
    none; 4.5's stores Python floats as 32-bit metadata: a 1e-6 m voxel came back as
    9.99999997e-07), every metadata value stored at its own type (voxel size as a
    double). Only occupied voxels are
    written (8^3 leaves); the tests read the files back with Blender's own OpenVDB
    module where it has one, and render them with Cycles.

    The grids are stored in voxel index space (unit transform); ``volume_object``
    places them with an object transform (scale = voxel size, location = the centre
    of voxel (0, 0, 0)). Cycles offsets the bounding mesh of a VDB volume by up to
    0.1 / (grid dimension) in the grid's own space (``face_overlap_avoidance``): with
    a metre-based transform and micrometre voxels that moves the mesh off the fibers
    and the volume renders empty; in index space it is a fraction of a voxel.
    Metadata names the units, the voxel size and origin and the voxelization.
    ``looks`` (a designed cloth: each look's albedo and HG mean cosine, and their
    intimacy) adds the ``LOOK_GRIDS`` over the fibers' voxels and the ring around them
    (``core.volume.shares``).
    """
    h = grid.voxel_size_m
    arrays = {
        MEAN: (grid.sigma_mean, "1/m", "mean extinction perpendicular to the fibers"),
        VAR: (grid.sigma_var, "1/m^2", "variance of the sub-voxel extinction"),
        EFFECTIVE: (
            effective_extinction(grid.sigma_mean, grid.sigma_var, h)
            if EFFECTIVE in names
            else None,
            "1/m",
            "gamma-law effective extinction over one voxel, perpendicular to the fibers",
        ),
        **{
            g: (grid.orientation[:, i], "1", f"orientation tensor M{c}")
            for i, (g, c) in enumerate(zip(ORIENT, ORIENTATION_COMPONENTS, strict=True))
        },
    }
    shared = {
        "voxel_size_m": float(h),
        "origin_m": ",".join(f"{x:.9e}" for x in grid.origin_m),
        "subvoxels": int(grid.subvoxels),
        **(metadata or {}),
    }
    grids = [
        FloatGrid(
            name,
            grid.ijk,
            arrays[name][0].astype(np.float32),
            {"units": arrays[name][1], "meaning": arrays[name][2], **shared},
        )
        for name in names
        if name not in LOOK_GRIDS
    ]
    if looks is not None:
        albedos, anisotropies, intimacy = looks
        ijk, shares = dilated_shares(grid, len(albedos))
        albedo, g = voxel_looks(shares, albedos, anisotropies, intimacy)
        values = [albedo[:, 0], albedo[:, 1], albedo[:, 2], g]
        meanings = [
            f"albedo, {c} (looks mixed in reflectance, intimacy {intimacy:.3f})" for c in "RGB"
        ] + ["HG mean cosine (looks mixed by share)"]
        grids += [
            FloatGrid(name, ijk, v.astype(np.float32), {"units": "1", "meaning": m, **shared})
            for name, v, m in zip(LOOK_GRIDS, values, meanings, strict=True)
        ]
    return write_vdb_file(filepath, grids)


def volume_folder(directory: "str | None", cache_dir: "str | None") -> Path:
    """Where VDBs go: ``directory`` when given, else ``//fibercloth_volumes`` beside a
    saved .blend, else the cache folder's ``volumes``."""
    if directory:
        return Path(bpy.path.abspath(directory))
    if bpy.data.filepath:
        return Path(bpy.path.abspath("//fibercloth_volumes"))
    return storage.cache_dir(cache_dir) / "volumes"


def grid_metadata(filepath: "str | os.PathLike") -> dict[str, dict]:
    """Each grid's metadata by grid name, read without loading the voxels (the file's
    headers, ``core.volume.vdb_format``: the same with or without an OpenVDB module)."""
    return read_vdb_metadata(filepath)


def read_placement(filepath: "str | os.PathLike") -> tuple[np.ndarray, float]:
    """(origin_m, voxel_size_m) recorded by ``write_vdb`` in the file's metadata."""
    grids = list(grid_metadata(filepath).values())
    if not grids or "voxel_size_m" not in grids[0]:
        raise InputError(f"{filepath} was not written by FiberCloth (no voxel_size_m metadata)")
    meta = grids[0]
    origin = np.array([float(x) for x in str(meta["origin_m"]).split(",")])
    return origin, float(meta["voxel_size_m"])


def volume_object(
    filepath: "str | os.PathLike", name: str, collection: "bpy.types.Collection | None" = None
) -> bpy.types.Object:
    """A Volume object reading ``filepath`` (written by ``write_vdb``), placed over the
    fibers it came from by the file's own metadata; densities are per world metre
    (render space WORLD). The path is made ``//``-relative when the .blend is saved.
    Its grids are loaded to check the file; on failure nothing is left behind."""
    origin, h = read_placement(filepath)
    data = bpy.data.volumes.new(name)
    path = str(filepath)
    if bpy.data.filepath:
        try:
            path = bpy.path.relpath(path)
        except ValueError:
            pass
    data.filepath = path
    if not data.grids.load():
        bpy.data.volumes.remove(data)
        raise RuntimeError(f"Blender could not load the VDB grids of {filepath}")
    data.render.space = "WORLD"
    data.render.clipping = 0.0
    obj = bpy.data.objects.new(name, data)
    obj.location = tuple(float(x) for x in origin + 0.5 * h)
    obj.scale = (h, h, h)
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def volume_sequence_object(
    filepaths: Sequence[Path], first_frame: int, name: str
) -> bpy.types.Object:
    """A Volume object reading ``filepaths`` (one VDB per frame, numbered 1, 2, ... at
    the end of their names, written by ``write_vdb``) as a sequence from
    ``first_frame`` (the ends held before and after it), placed at each frame by that
    file's own origin (a location key per frame, constant between keys) - all
    Blender's own data, rendered without the add-on."""
    obj = volume_object(filepaths[0], name)
    data = obj.data
    data.is_sequence = True
    data.frame_start = first_frame
    data.frame_duration = len(filepaths)
    data.sequence_mode = "EXTEND"
    edit = bpy.context.preferences.edit
    interpolation = edit.keyframe_new_interpolation_type
    edit.keyframe_new_interpolation_type = "CONSTANT"
    try:
        for frame, path in enumerate(filepaths, first_frame):
            origin, h = read_placement(path)
            obj.location = tuple(float(x) for x in origin + 0.5 * h)
            obj.keyframe_insert("location", frame=frame)
    finally:
        edit.keyframe_new_interpolation_type = interpolation
    return obj


def sequence_files(data: bpy.types.Volume) -> list[Path]:
    """The files a Volume datablock reads: its file, or each of its sequence's frames
    (the number at the end of the file's name counted up ``frame_duration`` times)."""
    path = Path(bpy.path.abspath(data.filepath, library=data.library))
    number = re.search(r"(\d+)$", path.stem)
    if not data.is_sequence or number is None:
        return [path]
    first, digits = int(number.group(1)), len(number.group(1))
    head = path.stem[: number.start()]
    return [
        path.with_name(f"{head}{first + k:0{digits}d}{path.suffix}")
        for k in range(max(1, data.frame_duration))
    ]


def _attribute(tree: bpy.types.NodeTree, grid_name: str, y: float) -> bpy.types.Node:
    node = tree.nodes.new("ShaderNodeAttribute")
    node.attribute_name = grid_name
    node.attribute_type = "GEOMETRY"
    node.label = grid_name
    node.location = (-700, y)
    return node


def volume_material(
    name: str,
    voxel_size_m: float,
    law: str = "gamma",
    directional: bool = True,
    albedo: Sequence[float] = (0.0, 0.0, 0.0),
    phase: "Phase | float" = 0.0,
    shading: str = "svm",
    per_voxel_look: bool = False,
) -> bpy.types.Material:
    """A volume material applying ``law`` ('gamma' or 'beer_lambert') to the fiber
    grids, as an OSL script node (``shading='osl'``) or native nodes ('svm'). Albedo
    (RGB) and the phase function (a ``core.optics.phase.Phase``, or a Henyey-Greenstein g)
    shape the scattering: the nodes build HG, Draine or a two-lobe HG (Draine needs
    Blender 4.3+; before, its mean cosine as HG); the OSL shader uses HG with the
    phase's mean cosine. With ``per_voxel_look`` (a designed cloth) the albedo and an
    HG mean cosine are read per voxel from the ``LOOK_GRIDS`` instead (``albedo`` and
    ``phase`` unused): read and combined linearly, so SVM reads stay exact.

    The material of that name is rebuilt if it exists.
    """
    if shading not in ("svm", "osl"):
        raise InputError(f"shading must be 'svm' or 'osl', got {shading!r}")
    phase = phase if isinstance(phase, Phase) else Phase("hg", float(phase))
    names = grids_read(law, directional)
    material, tree = fresh_material(name)
    attrs = {grid: _attribute(tree, grid, 300 - 150 * i) for i, grid in enumerate(names)}
    look = _look_sockets(tree, len(names)) if per_voxel_look else None
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (500, 0)
    if shading == "osl":
        node = script_node(tree, SHADER_FILE, SHADER_TEXT, "Volume")
        for grid, attr in attrs.items():
            tree.links.new(attr.outputs["Fac"], node.inputs[OSL_SOCKETS[grid]])
        node.inputs["VoxelSize"].default_value = voxel_size_m
        node.inputs["SeriesCutoff"].default_value = SERIES_CUTOFF
        node.inputs["UseGamma"].default_value = int(law == "gamma" and directional)
        node.inputs["Directional"].default_value = int(directional)
        if look is None:
            node.inputs["Albedo"].default_value = (*albedo, 1.0)
            node.inputs["Anisotropy"].default_value = phase.mean_cosine()
        else:
            tree.links.new(look[0], node.inputs["Albedo"])
            tree.links.new(look[1], node.inputs["Anisotropy"])
        tree.links.new(node.outputs["Volume"], output.inputs["Volume"])
    else:
        group = tree.nodes.new("ShaderNodeGroup")
        group.node_tree = extinction_node_group(law, directional)
        for grid, attr in attrs.items():
            tree.links.new(attr.outputs["Fac"], group.inputs[grid])
        group.inputs["voxel_size"].default_value = voxel_size_m
        if look is None:
            closure = _svm_closure(tree, group.outputs["extinction"], albedo, phase)
        else:
            closure = _svm_look_closure(tree, group.outputs["extinction"], *look)
        tree.links.new(closure, output.inputs["Volume"])
    material["fibercloth_volume"] = {
        "law": law,
        "directional": directional,
        "shading": shading,
        "voxel_size_m": voxel_size_m,
        "grids": list(names) + (list(LOOK_GRIDS) if per_voxel_look else []),
        "per_voxel_look": per_voxel_look,
        "albedo": [float(a) for a in albedo],
        "phase": {k: v for k, v in phase.__dict__.items()},
    }
    return material


def _look_sockets(tree: bpy.types.NodeTree, after: int) -> tuple:
    """The designed cloth's per-voxel albedo (a vector of the three albedo grids) and
    HG mean cosine sockets, from Attribute nodes of the ``LOOK_GRIDS``."""
    reads = [
        _attribute(tree, g, -150 * (after + i)).outputs["Fac"] for i, g in enumerate(LOOK_GRIDS)
    ]
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    for k in range(3):
        tree.links.new(reads[k], combine.inputs[k])
    return combine.outputs[0], reads[3]


def _svm_look_closure(
    tree: bpy.types.NodeTree,
    extinction: bpy.types.NodeSocket,
    albedo: bpy.types.NodeSocket,
    anisotropy: bpy.types.NodeSocket,
) -> bpy.types.NodeSocket:
    """Volume Absorption (sigma (1 - albedo)) plus an HG Volume Scatter (sigma albedo)
    of the per-voxel ``albedo`` and ``anisotropy`` sockets: two closure nodes."""
    absorb = tree.nodes.new("ShaderNodeVolumeAbsorption")
    scatter = tree.nodes.new("ShaderNodeVolumeScatter")
    for node in (absorb, scatter):
        tree.links.new(albedo, node.inputs["Color"])
        tree.links.new(extinction, node.inputs["Density"])
    tree.links.new(anisotropy, scatter.inputs["Anisotropy"])
    return _added(tree, absorb.outputs[0], scatter.outputs[0])


def _added(
    tree: bpy.types.NodeTree, first: bpy.types.NodeSocket, second: bpy.types.NodeSocket
) -> bpy.types.NodeSocket:
    """An Add Shader of two closures."""
    add = tree.nodes.new("ShaderNodeAddShader")
    add.location = (300, 0)
    tree.links.new(first, add.inputs[0])
    tree.links.new(second, add.inputs[1])
    return add.outputs[0]


def _svm_closure(
    tree: bpy.types.NodeTree,
    extinction: bpy.types.NodeSocket,
    albedo: Sequence[float],
    phase: Phase,
) -> bpy.types.NodeSocket:
    """Extinction ``sigma`` with scattering ``sigma albedo`` in ``phase``, in at most
    two volume closure nodes: Cycles counts every volume closure node as
    VOLUME_STACK_SIZE (32) closures against its limit of 64 (``ShaderGraph::
    get_num_closures``), and warns past it. One lobe: Volume Absorption (sigma
    (1 - albedo)) plus Volume Scatter (HG, or Draine on 4.3+). Two HG lobes of weights
    w and 1 - w: Principled Volume for the first (``two_lobe_principled``) and a
    Volume Scatter of colour (1 - w) albedo for the second."""
    if phase.kind == "hg2":
        first, absorption = two_lobe_principled(albedo, phase.weight)
        principled = tree.nodes.new("ShaderNodeVolumePrincipled")
        principled.inputs["Color"].default_value = (*first, 1.0)
        principled.inputs["Absorption Color"].default_value = (*absorption, 1.0)
        principled.inputs["Anisotropy"].default_value = phase.g
        principled.inputs["Density Attribute"].default_value = ""
        tree.links.new(extinction, principled.inputs["Density"])
        head = principled.outputs[0]
        lobe = _scatter(tree, extinction, [(1.0 - phase.weight) * a for a in albedo], phase.g2)
    else:
        absorb = tree.nodes.new("ShaderNodeVolumeAbsorption")
        absorb.inputs["Color"].default_value = (*albedo, 1.0)  # absorbs density * (1 - color)
        tree.links.new(extinction, absorb.inputs["Density"])
        head = absorb.outputs[0]
        lobe = _scatter(tree, extinction, albedo, phase.g)
        if phase.kind == "draine":
            if has_phase_functions():
                lobe.node.phase = "DRAINE"
                lobe.node.inputs["Alpha"].default_value = phase.alpha
            else:  # Blender 4.2: HG of the same mean cosine
                lobe.node.inputs["Anisotropy"].default_value = phase.mean_cosine()
    return _added(tree, head, lobe)


def _scatter(
    tree: bpy.types.NodeTree, extinction: bpy.types.NodeSocket, colour: Sequence[float], g: float
) -> bpy.types.NodeSocket:
    """A Volume Scatter node (HG, anisotropy ``g``) of ``colour`` x ``extinction``."""
    scatter = tree.nodes.new("ShaderNodeVolumeScatter")
    scatter.location = (100, -150)
    scatter.inputs["Color"].default_value = (*colour, 1.0)
    scatter.inputs["Anisotropy"].default_value = g
    tree.links.new(extinction, scatter.inputs["Density"])
    return scatter.outputs[0]


def two_lobe_principled(
    albedo: Sequence[float], weight: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Colour and Absorption Color of a Principled Volume that, at density sigma,
    scatters the first lobe, w albedo sigma, and absorbs so that with a Volume Scatter
    of (1 - w) albedo sigma added the extinction is sigma: Cycles' Principled Volume
    has extinction (C + (1 - C)(1 - sqrt(A))) sigma (``svm_node_principled_volume``),
    so C = w a and sqrt(A) = a (1 - w) / (1 - w a)."""
    colour = tuple(weight * a for a in albedo)
    root = tuple(a * (1.0 - weight) / max(1.0 - weight * a, 1e-9) for a in albedo)
    return colour, tuple(min(max(r, 0.0), 1.0) ** 2 for r in root)


def extinction_node_group(law: str, directional: bool) -> bpy.types.ShaderNodeTree:
    """Native-node equivalent of the OSL shader's extinction (see gamma_volume.osl):
    inputs the grids and the voxel size, output ``extinction`` (1/m). Built once per
    (law, directional) and reused."""
    name = f"FC {law} extinction{' directional' if directional else ''}"
    existing = bpy.data.node_groups.get(name)
    if existing:
        return existing
    group = bpy.data.node_groups.new(name, "ShaderNodeTree")
    iface = group.interface
    for grid in grids_read(law, directional):
        iface.new_socket(grid, in_out="INPUT", socket_type="NodeSocketFloat")
    iface.new_socket("voxel_size", in_out="INPUT", socket_type="NodeSocketFloat")
    iface.new_socket("extinction", in_out="OUTPUT", socket_type="NodeSocketFloat")
    nodes, links = group.nodes, group.links
    inp = nodes.new("NodeGroupInput")
    out = nodes.new("NodeGroupOutput")

    def math(op: str, a, b=None, c=None) -> bpy.types.NodeSocket:
        node = nodes.new("ShaderNodeMath")
        node.operation = op
        for i, value in enumerate((a, b, c)):
            if value is None:
                continue
            if isinstance(value, (int, float)):
                node.inputs[i].default_value = value
            else:
                links.new(value, node.inputs[i])
        return node.outputs[0]

    if EFFECTIVE in grids_read(law, directional):  # precomputed: the reads stay linear
        links.new(math("MAXIMUM", inp.outputs[EFFECTIVE], 0.0), out.inputs["extinction"])
        return group
    mean = inp.outputs[MEAN]
    s = None
    if directional:
        sep = nodes.new("ShaderNodeSeparateXYZ")  # Incoming is a unit vector
        links.new(nodes.new("ShaderNodeNewGeometry").outputs["Incoming"], sep.inputs[0])
        x, y, z = sep.outputs
        # q = w.M.w = sum_a w_a^2 M_aa + 2 sum_{a<b} w_a w_b M_ab
        weights = {
            "xx": math("MULTIPLY", x, x),
            "yy": math("MULTIPLY", y, y),
            "zz": math("MULTIPLY", z, z),
            "xy": math("MULTIPLY", 2.0, math("MULTIPLY", x, y)),
            "xz": math("MULTIPLY", 2.0, math("MULTIPLY", x, z)),
            "yz": math("MULTIPLY", 2.0, math("MULTIPLY", y, z)),
        }
        quad = None
        for component, weight in weights.items():
            term = math("MULTIPLY", weight, inp.outputs[f"orient_{component}"])
            quad = term if quad is None else math("ADD", quad, term)
        s = math("SQRT", math("MAXIMUM", math("SUBTRACT", 1.0, quad), 0.0))
        mean_w = math("MULTIPLY", math("MAXIMUM", mean, 0.0), s)
    else:
        mean_w = math("MAXIMUM", mean, 0.0)
    sigma = mean_w
    if law == "gamma":
        # x = v s h / m (Math DIVIDE returns 0 for m = 0, so empty voxels give 0).
        var_h = math("MULTIPLY", inp.outputs[VAR], inp.outputs["voxel_size"])
        if s is not None:
            var_h = math("MULTIPLY", var_h, s)
        x = math("MAXIMUM", math("DIVIDE", var_h, mean), 0.0)
        series = math(
            "MULTIPLY_ADD", x, math("MULTIPLY_ADD", x, 1.0 / 3.0, -0.5), 1.0
        )  # 1 - x/2 + x^2/3
        exact = math("DIVIDE", math("LOGARITHM", math("ADD", x, 1.0), 2.718281828459045), x)
        small = math("LESS_THAN", x, SERIES_CUTOFF)
        ratio = math(
            "ADD",
            math("MULTIPLY", small, series),
            math("MULTIPLY", math("SUBTRACT", 1.0, small), exact),
        )
        sigma = math("MULTIPLY", mean_w, ratio)
    links.new(sigma, out.inputs["extinction"])
    return group


def verified_vdb(path: Path, key: str, names: Sequence[str]) -> bool:
    """True when ``path`` is this key's VDB with exactly the grids the shader reads and
    its bytes match the checksum written beside it; an unreadable, damaged (a few
    bytes cut off its end leave the headers readable) or foreign file is reported
    and removed."""
    if not path.exists():
        return False
    try:
        metadata = grid_metadata(path)
        intact = storage.matches_checksum(path)
    except (OSError, RuntimeError, ValueError, KeyError) as error:
        discard_entry(path, f"{path.name}: unreadable VDB ({error})")
        return False
    if not intact:
        why = "no checksum beside it" if intact is None else "its bytes fail its checksum"
        discard_entry(path, f"{path.name}: {why}")
        return False
    found = {grid: meta.get("fibercloth_key") for grid, meta in metadata.items()}
    if set(found) != set(names) or set(found.values()) != {key}:
        discard_entry(
            path,
            f"{path.name}: holds grids {sorted(found)} of key "
            f"{sorted(set(map(str, found.values())))}, not {key}",
        )
        return False
    return True


def volume_file_problems(scene: bpy.types.Scene, read_bytes: bool = True) -> list[str]:
    """What stops the scene's volume objects from rendering their cloth: a VDB file
    missing, unreadable, or (``read_bytes``: each file hashed, as a render checks; the
    panel checks only that the files are there) failing the checksum written beside
    it. One line per file, naming the object and the file; empty when all are fine."""
    problems = []
    seen = set()
    for obj in scene.objects:
        if obj.type != "VOLUME" or obj.hide_render or obj.data.filepath in seen:
            continue
        seen.add(obj.data.filepath)
        for path in sequence_files(obj.data):
            problem = _file_problem(path, read_bytes)
            if problem:
                problems.append(f"volume {obj.name!r}: {path} {problem}")
    return problems


def _file_problem(path: Path, read_bytes: bool) -> "str | None":
    """Why ``path`` cannot give its volume (missing, unreadable, failing its checksum
    when ``read_bytes``), or None."""
    if not path.is_file():
        return "is missing"
    if not os.access(path, os.R_OK):
        return "cannot be read (permission denied)"
    if not read_bytes:
        return None
    try:
        intact = storage.matches_checksum(path)
    except OSError as error:
        return f"cannot be read ({error.strerror or error})"
    return "is damaged (its bytes fail its checksum)" if intact is False else None
