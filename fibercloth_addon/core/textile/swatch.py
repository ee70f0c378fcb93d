"""A woven swatch from a preset: its weave, its fibers and its volume's voxel size
(no bpy). Curves and volumes of one swatch use the same fibers (the same seeds)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from typing import Optional

import numpy as np

from ..base.progress import Progress
from ..base.spread import yarn_uniform
from ..fiber.fibers import FiberSpec, get_fiber
from .design.sets import BlendFibers, SetDesign
from .fabric import Fabric, FabricSwatch, fabric_paths, fibers_in_yarn
from .weave import Weave
from .yarn import FiberBundle, YarnSpec
from .yarn_sets import yarn_set_bundles

# Seeds of the first warp and weft yarn (yarn i gets seed + i).
WARP_SEED, WEFT_SEED = 0, 10_000
# The warp's and the weft's designs (``schema.Preset.designs``); None: all one look.
Designs = tuple[Optional[SetDesign], Optional[SetDesign]]
NO_DESIGN: Designs = (None, None)
DIAMETER_SALT = 1  # ``base.spread.yarn_uniform``'s salt for the yarns' diameter draws


def swatch_weave(
    fiber: "str | FiberSpec", yarn: YarnSpec, warps: int = 4, wefts: int = 4, pattern: str = "plain"
) -> Weave:
    """A weave whose spacing and crimp follow the yarn's radius: yarns 1.75 yarn
    diameters apart, crimp amplitude 1.05 yarn radii (no interpenetration)."""
    r = yarn.yarn_radius_m(get_fiber(fiber).radius_m)
    return Weave(pattern=pattern, warps=warps, wefts=wefts, spacing_m=3.5 * r, crimp_m=1.05 * r)


def default_path(length_m: float = 5e-3, origin: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """A straight path along +x of ``length_m`` starting at ``origin`` (m)."""
    start = np.asarray(origin, dtype=np.float64)
    return np.stack([start, start + np.array([length_m, 0.0, 0.0])])


def swatch_bundles(
    fiber: "str | FiberSpec",
    yarn: YarnSpec,
    weave: "Weave | FabricSwatch",
    progress: Progress = None,
    designs: Designs = NO_DESIGN,
) -> tuple[list[FiberBundle], list[FiberBundle]]:
    """Warp and weft fiber bundles of a swatch, both generated before anything is built
    (a failure leaves nothing), each set's yarns of the looks its design lays out; a
    ``FabricSwatch`` goes through ``fabric_bundles``."""
    if isinstance(weave, FabricSwatch):
        return fabric_bundles(
            fiber, yarn, weave.fabric, weave.warps, weave.wefts, progress, designs
        )
    spec = get_fiber(fiber)

    def half(offset: float) -> Progress:
        return (lambda f: progress(offset + 0.5 * f)) if progress else None

    sets = []
    for k, (paths, seed) in enumerate(
        ((weave.warp_paths(), WARP_SEED), (weave.weft_paths(), WEFT_SEED))
    ):
        looks = set_looks(designs[k], range(len(paths)), yarn, lambda _, own: own)
        sets.append(yarn_set_bundles(paths, spec, yarn, seed, half(0.5 * k), looks=looks))
    return sets[0], sets[1]


def set_looks(
    design: Optional[SetDesign],
    indices: Sequence[int],
    yarn: YarnSpec,
    counted: Callable[[FiberSpec, YarnSpec], YarnSpec],
) -> "Optional[list[tuple[FiberSpec, YarnSpec, int | BlendFibers]]]":
    """Each yarn's fiber, yarn and look slot (or, for a blend, how its fibers take
    their components) in a set of ``design`` (None: the set is all the cloth's own
    look), for yarn ``indices``; ``yarn`` is the cloth's yarn as the builder samples
    it, ``counted`` gives a look's yarn its fiber count (from the set's tex in a
    fabric)."""
    if design is None:
        return None
    names = design.yarn_names(list(indices))
    kinds = {}
    for name in dict.fromkeys(names):
        if name in design.blends:
            kinds[name] = design.blend_yarn(name, yarn, counted)
            continue
        slot = design.names.index(name)  # a plain look or one shade level of it
        spec = get_fiber(design.looks[slot].fiber_type)
        kinds[name] = (spec, counted(spec, design.look_yarn(slot, yarn)), slot)
    return [kinds[name] for name in names]


def fabric_yarn(fabric: Fabric, fiber: "str | FiberSpec", yarn: YarnSpec, tex: float) -> YarnSpec:
    """``yarn`` with as many fibers per ply as ``tex`` holds (``fabric.fibers_in_yarn``)."""
    per_ply = max(1, round(fibers_in_yarn(tex, fiber) / yarn.plies))
    return replace(yarn, fibers_per_ply=per_ply)


def fabric_bundles(
    fiber: "str | FiberSpec",
    yarn: YarnSpec,
    fabric: Fabric,
    warps: int,
    wefts: int,
    progress: Progress = None,
    designs: Designs = NO_DESIGN,
) -> tuple[list[FiberBundle], list[FiberBundle]]:
    """Warp and weft fiber bundles of ``warps`` x ``wefts`` yarns of ``fabric``: paths
    from ``fabric_paths``, fibers from ``fabric_set_bundles``."""
    spec = get_fiber(fiber)
    warp_paths, weft_paths = fabric_paths(fabric, spec, warps, wefts)
    return fabric_set_bundles(fabric, spec, yarn, warp_paths, weft_paths, progress, designs=designs)


def fabric_set_bundles(
    fabric: Fabric,
    fiber: "str | FiberSpec",
    yarn: YarnSpec,
    warp_paths: Sequence[np.ndarray],
    weft_paths: Sequence[np.ndarray],
    progress: Progress = None,
    every: tuple[int, int] = (1, 1),
    designs: Designs = NO_DESIGN,
    indices: "tuple[Optional[Sequence[int]], Optional[Sequence[int]]]" = (None, None),
) -> tuple[list[FiberBundle], list[FiberBundle]]:
    """Warp and weft fiber bundles along the given (flat fabric) centrelines: each
    set's fiber count from its tex (``yarn``'s plies, twist and hair kept), its fibers
    squeezed into its section of ``fabric.geometry``, every ``every[set]``-th fiber
    only (``yarn.yarn_bundles``); an empty set gives no bundles. With a design, the
    yarn at set index ``indices[set][i]`` (default i) is of the look its sequence
    lays there: that look's fiber (its count from the set's tex) and yarn, the set's
    section (the geometry follows the cloth's own fiber)."""
    spec = get_fiber(fiber)
    geometry = fabric.geometry(spec)
    sets = []
    for k, (paths, tex, section, seed) in enumerate(
        (
            (warp_paths, fabric.warp_tex, geometry.warp_section, WARP_SEED),
            (weft_paths, fabric.weft_tex, geometry.weft_section, WEFT_SEED),
        )
    ):
        if not len(paths):
            sets.append([])
            continue
        numbers = range(len(paths)) if indices[k] is None else indices[k]
        looks = set_looks(
            designs[k],
            numbers,
            yarn,
            lambda own_spec, own, tex=tex: fabric_yarn(fabric, own_spec, own, tex),
        )
        sets.append(
            yarn_set_bundles(
                paths,
                spec,
                fabric_yarn(fabric, spec, yarn, tex),
                seed,
                (lambda f, k=k: progress(0.5 * (k + f))) if progress else None,
                section=(section.width_m, section.height_m),
                every=every[k],
                looks=looks,
                uniforms=yarn_uniform(list(numbers), k, DIAMETER_SALT),
            )
        )
    return sets[0], sets[1]


def volume_voxel_size(fiber: "str | FiberSpec", yarn: YarnSpec) -> float:
    """Default voxel size (m): a quarter of the yarn radius, and at least three fiber
    diameters so every voxel has sub-voxels for the variance (``subvoxels_for``)."""
    spec = get_fiber(fiber)
    return max(yarn.yarn_radius_m(spec.radius_m) / 4.0, 3.0 * 2.0 * spec.radius_m)


def preset_weave(preset) -> "Weave | FabricSwatch":
    """The swatch layout a ``schema.Preset`` describes: its fabric in textile units
    when it has one, else the weave that follows its yarn (``swatch_weave``)."""
    if preset.fabric is not None:
        return FabricSwatch(preset.fabric, preset.fiber_type, preset.warps, preset.wefts)
    return swatch_weave(preset.fiber_type, preset.yarn, preset.warps, preset.wefts, preset.weave)


def weave_record(weave: "Weave | FabricSwatch") -> list:
    """The layout's defining values, for content keys."""
    if isinstance(weave, FabricSwatch):
        return ["fabric", asdict(weave.fabric), weave.fiber, weave.warps, weave.wefts]
    return [
        weave.pattern,
        weave.warps,
        weave.wefts,
        weave.spacing_m,
        weave.crimp_m,
        weave.samples_per_crossing,
    ]
