"""A thread set's design (no bpy): the cloth's looks in slot order and the set's colour
sequence that lays them out, what the fiber builders and the Blender layer share.
Slots are the cloth's, not the set's: a look both sets use is one slot, one material
and one share of a volume voxel. A blend's yarn has no slot of its own: each of its
fibers takes its component's (``BlendFibers``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ...base.spread import yarn_hash
from ...fiber.fibers import FiberSpec, get_fiber
from ..yarn import FiberBundle, YarnSpec
from .looks import LEVEL_MARK, Blend, YarnLook
from .sequence import ColourSequence

BLEND_STREAM = 0xB1E9D  # a blend's fiber draws: their own random stream beside the yarn's


@dataclass(frozen=True)
class BlendFibers:
    """How a blended yarn's fibers take their components: each component's look
    ``slots``, share of the fiber ``counts`` and fiber ``radii`` (m), ``placement``
    (``looks.PLACEMENTS``) and ``radius_m``, the area-equivalent radius the yarn was
    built with."""

    slots: tuple[int, ...]
    counts: tuple[float, ...]
    radii: tuple[float, ...]
    placement: str
    radius_m: float

    def apply(self, bundle: FiberBundle, seed: int) -> FiberBundle:
        """``bundle`` with each fiber's component drawn: at random by count share, or
        for 'core_sheath' (regular fibers, not hairs) the innermost fibers - by their
        mean distance from the yarn's centroid - the first component's; each fiber's
        radius scaled to its component's."""
        n = bundle.fiber_count
        if self.placement == "core_sheath" and not np.all(bundle.flyaway == 2) and n > 1:
            points = bundle.points.astype(np.float64)
            radial = np.linalg.norm(points - points.mean(axis=0), axis=2).mean(axis=1)
            edges = np.round(np.cumsum(self.counts) * n).astype(int)
            component = np.searchsorted(edges, np.argsort(np.argsort(radial)), side="right")
        else:
            rng = np.random.default_rng([seed, BLEND_STREAM])
            component = rng.choice(len(self.slots), n, p=np.array(self.counts))
        scale = np.array(self.radii)[component] / self.radius_m
        return replace(
            bundle,
            radius_m=(bundle.radius_m * scale).astype(np.float32),
            look=np.array(self.slots, np.int32)[component],
        )


@dataclass(frozen=True)
class SetDesign:
    """``names`` and ``looks``: every look of the cloth with a material, slot k the
    k-th; ``sequence``: the set's; ``base_yarn``: the cloth's own (main) yarn, which
    builders resample per level; ``blends``: the blended looks its sequence names."""

    names: tuple[str, ...]
    looks: tuple[YarnLook, ...]
    sequence: ColourSequence
    base_yarn: YarnSpec
    blends: dict = field(default_factory=dict)
    levels: dict = field(default_factory=dict)  # look name -> its shade levels
    stream: int = 0  # the set's (0 warp, 1 weft): its yarns draw their shade levels apart

    def yarn_names(self, indices: "np.ndarray | list[int]") -> list[str]:
        """The look (or blend) the sequence lays at each yarn index of the set; a look
        with a shade spread as the level (``name~j``) the yarn's index draws
        (``shade_level``)."""
        names = self.sequence.names()
        laid = [names[k] for k in self.sequence.slots(indices).tolist()]
        if not self.levels:
            return laid
        drawn = {n: shade_level(indices, self.stream, count) for n, count in self.levels.items()}
        return [
            f"{n}{LEVEL_MARK}{drawn[n][i] + 1}" if n in drawn else n for i, n in enumerate(laid)
        ]

    def slot_of(self, name: str) -> int:
        """The slot of a look (a look with shade levels: its middle level's)."""
        if name in self.levels:
            name = f"{name}{LEVEL_MARK}{(self.levels[name] + 1) // 2}"
        return self.names.index(name)

    def slots(self, indices: "np.ndarray | list[int]") -> np.ndarray:
        """The cloth's slot of each yarn index of the set (-1 for a blend's yarn)."""
        return np.array(
            [-1 if n in self.blends else self.names.index(n) for n in self.yarn_names(indices)],
            np.int32,
        )

    def look_yarn(self, slot: int, yarn: YarnSpec) -> YarnSpec:
        """Look ``slot``'s yarn as a builder samples it: ``yarn`` is the base yarn as a
        level resampled it (fewer samples per pitch, stretched pitches), and a look
        of its own yarn gets the same ratios."""
        own = self.looks[slot].yarn
        base = self.base_yarn
        if own == base:
            return yarn
        return replace(
            own,
            samples_per_pitch=max(
                4, round(own.samples_per_pitch * yarn.samples_per_pitch / base.samples_per_pitch)
            ),
            ply_pitch_m=own.ply_pitch_m * yarn.ply_pitch_m / base.ply_pitch_m,
            fiber_pitch_m=own.fiber_pitch_m * yarn.fiber_pitch_m / base.fiber_pitch_m,
        )

    def blend_yarn(
        self, name: str, yarn: YarnSpec, counted: Callable[[FiberSpec, YarnSpec], YarnSpec]
    ) -> tuple[FiberSpec, YarnSpec, BlendFibers]:
        """A blend's yarn as a builder samples it: the first component's yarn with the
        fibers the components' mass fractions give (``counted(spec, yarn)``: a look's
        yarn with its fiber count, from the set's tex in a fabric), built with their
        area-equivalent radius, and how its fibers take their components. A mass
        fraction f of a fiber of density rho and radius r is a share of the count
        proportional to f / (rho r^2)."""
        blend: Blend = self.blends[name]
        slots = tuple(self.slot_of(n) for n, _ in blend.components)
        specs = [get_fiber(self.looks[k].fiber_type) for k in slots]
        fractions = np.array([f for _, f in blend.components])
        per_mass = fractions / np.array([s.density_g_cm3 * s.radius_m**2 for s in specs])
        counts = per_mass / per_mass.sum()
        radii = np.array([s.radius_m for s in specs])
        radius = math.sqrt(float(counts @ radii**2))
        own = self.look_yarn(slots[0], yarn)
        per_ply = sum(
            f * counted(spec, own).fibers_per_ply for f, spec in zip(fractions, specs, strict=True)
        )
        built = replace(own, fibers_per_ply=max(1, round(per_ply)))
        spec = specs[0].replace(diameter_um=2e6 * radius)
        fibers = BlendFibers(slots, tuple(counts), tuple(radii), blend.placement, radius)
        return spec, built, fibers


def shade_level(indices: "np.ndarray | list[int]", stream: int, count: int) -> np.ndarray:
    """Each yarn index's shade level in [0, count): a fixed hash (``base.spread.yarn_hash``,
    splitmix64) of the index and the set's stream, so a yarn keeps its shade wherever
    it is built and levels fall equally often."""
    return (yarn_hash(indices, stream) % np.uint64(count)).astype(np.int64)
