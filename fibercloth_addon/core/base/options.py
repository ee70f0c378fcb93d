"""The choices a cloth look is made of, one registry per choice (no bpy): the panel's
enum items, the CLI's choices and preset validation are all built from these."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError


@dataclass(frozen=True)
class Option:
    """One choice: its UI label and tooltip."""

    label: str
    description: str


REPRESENTATIONS = {
    "curves": Option("Fiber Curves", "Every fiber as a curve: close-ups"),
    "volume": Option("Volume", "Structured (gamma) volume: cloth at a distance"),
    "auto": Option("Automatic", "Volume when a fiber is under half a pixel from the scene camera"),
}
CLOSURES = {
    "fitted": Option(
        "Fitted to Bake", "Chiang closure fitted to the fiber's baked scattering table"
    ),
    "physical": Option("Physical", "Principled Hair from the measured values, no bake"),
}
FIBER_SHADINGS = {
    "svm": Option("Nodes", "Principled Hair (Chiang) nodes: CPU and GPU"),
    "osl": Option(
        "OSL", "The same closure as an OSL script (CPU and OptiX; switches the scene to OSL)"
    ),
}
VOLUME_LAWS = {
    "gamma": Option(
        "Gamma (structured)",
        "Mean and variance of extinction per voxel: fibers "
        "clump, so light passes gaps Beer-Lambert misses",
    ),
    "beer_lambert": Option("Beer-Lambert", "Mean extinction only (too opaque for fibers)"),
}
VOLUME_SHADINGS = {
    "svm": Option("Nodes", "Native shader nodes: fastest on CPU, runs on GPUs"),
    "osl": Option("OSL", "OSL script (CPU and OptiX; switches the scene to OSL)"),
}

# Render bounds: 16k pixels a side and 65 536 samples per pixel (far beyond a preview;
# raise them here for a poster print).
MAX_RESOLUTION = 16_384
MAX_SAMPLES = 65_536
# Pixels x samples one render may ask for: 1e11 is a 4K frame at ~12 000 spp, days of
# CPU time; more is almost surely a typo.
MAX_PIXEL_SAMPLES = 1e11


def check_render_budget(width: int, height: int, samples: int) -> None:
    """Refuse a render whose pixels x samples exceed ``MAX_PIXEL_SAMPLES``, saying what
    was asked and where the limit lives."""
    work = float(width) * float(height) * float(samples)
    if work > MAX_PIXEL_SAMPLES:
        raise InputError(
            f"a {width} x {height} render at {samples} samples is {work:.3g} "
            f"pixel samples, over the limit of {MAX_PIXEL_SAMPLES:.3g} "
            "(options.MAX_PIXEL_SAMPLES); lower the resolution or samples"
        )


def enum_items(registry: dict[str, Option]) -> list[tuple[str, str, str]]:
    """(identifier, label, description) rows for a Blender EnumProperty."""
    return [(name, option.label, option.description) for name, option in registry.items()]
