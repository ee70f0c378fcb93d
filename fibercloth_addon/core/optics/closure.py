"""Physical parameters of the Principled Hair BSDF (Huang model) for a dyed fiber.

This is the first, unfitted mapping from measured data to the closure (issue 6 fits the
closure to the traced BCSDF):
  * IOR: the mean of the two principal indices (the closure is isotropic);
  * roughness: the Beckmann RMS slope of the fiber's mean microfacet angle,
    m = tan(beta) [AL16];
  * aspect ratio: the cross-section's bounding-ellipse minor/major ratio;
  * absorption: the dye's RGB mu_a (1/m) times the fiber radius, because the closure
    measures its in-fiber chord in units of the fiber radius (Chiang et al. 2016,
    d'Eon et al. 2011: T = exp(-sigma * 2 cos(gamma_t) / cos(theta_t))).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..fiber.dyes import Dye, absorption_coefficient
from ..fiber.fibers import FiberSpec, get_fiber


@dataclass(frozen=True)
class HairClosureParams:
    """Inputs of Blender's Principled Hair BSDF (Huang) in its own units."""

    ior: float
    roughness: float
    aspect_ratio: float
    absorption: tuple[float, float, float]

    def as_dict(self) -> dict[str, object]:
        return {
            "ior": self.ior,
            "roughness": self.roughness,
            "aspect_ratio": self.aspect_ratio,
            "absorption": self.absorption,
        }


def physical_hair_params(
    fiber: "str | FiberSpec", dye: "str | Dye | None" = None, depth_of_shade: float = 0.0
) -> HairClosureParams:
    """Closure parameters from measured fiber data and a dye (None = undyed)."""
    spec = get_fiber(fiber)
    if dye is None:
        sigma = (0.0, 0.0, 0.0)
    else:
        rgb = absorption_coefficient(dye, depth_of_shade, spec).sigma_per_radius(spec.radius_m)
        sigma = tuple(float(x) for x in rgb)
    return HairClosureParams(
        ior=spec.ior_mean,
        roughness=spec.beckmann_roughness,
        aspect_ratio=spec.aspect_ratio,
        absorption=sigma,
    )
