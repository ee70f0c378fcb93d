"""Measured fiber properties and the validated ``FiberSpec`` record.

Source of every measured value below, unless a line says otherwise:
  [AL16] Aliaga, Castillo, Gutierrez, Otaduy, Lopez-Moreno, Jarabo. "A Fiber-Level
         Appearance Model for Cloth", SIGGRAPH 2016 poster, table "Measurements of the
         physical and optical properties", which compiles
  [HM08] Hearle and Morton, "Physical Properties of Textile Fibres", Elsevier 2008, and
  [GK81] Gillberg and Kemp, "Surface characterization of polyester fibers",
         J. Appl. Polym. Sci. 26(6), 1981.

The poster gives ranges; a preset takes the midpoint and keeps the range for reference.
IORs: eta_1 is the index for light polarised parallel to the fiber axis, eta_2
perpendicular to it (birefringence, [HM08] ch. 19).

Microfacet angle: the poster models the mean facet angle as beta = arctan(R_p / l)
(R_p peak-to-valley height, l profile length). Its table lists R_a with l; only the
cotton row satisfies arctan(R_a / l) = beta (12.5/50 -> 14.0 deg, 15.8/50 -> 17.5 deg,
against 14-17). Presets therefore use the tabulated beta column;
``microfacet_angle_from_profile`` offers arctan(R_p / l) for user-entered profiles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from ..base.errors import InputError
from ..base.validation import check_real, lookup

# Validation ranges: (low, high, low_open). Wide enough for any textile fiber, tight
# enough to catch unit slips (metres typed as micrometres, % typed as a fraction).
FIBER_FIELD_RANGES: dict[str, tuple[float, float, bool]] = {
    "diameter_um": (0.5, 200.0, False),
    "density_g_cm3": (0.5, 3.0, False),
    "ior_parallel": (1.0, 3.0, False),
    "ior_perpendicular": (1.0, 3.0, False),
    "roughness_ra_nm": (0.0, 1000.0, False),
    "profile_length_nm": (0.0, 10000.0, True),
    "microfacet_angle_deg": (0.0, 45.0, False),
    "aspect_ratio": (0.05, 1.0, False),
}


@dataclass(frozen=True)
class FiberSpec:
    """Physical and optical properties of one fiber type.

    Lengths in the unit their name says (um, nm); density in g/cm^3; angles in degrees.
    ``aspect_ratio`` is minor/major axis of the cross-section's bounding ellipse.
    """

    name: str
    diameter_um: float
    density_g_cm3: float
    ior_parallel: float
    ior_perpendicular: float
    roughness_ra_nm: float
    profile_length_nm: float
    microfacet_angle_deg: float
    aspect_ratio: float = 1.0
    source: str = field(default="user", compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InputError(f"name must be a non-empty string, got {self.name!r}")
        for f in fields(self):
            if f.name in FIBER_FIELD_RANGES:
                low, high, low_open = FIBER_FIELD_RANGES[f.name]
                value = check_real(f.name, getattr(self, f.name), low, high, low_open=low_open)
                object.__setattr__(self, f.name, value)

    @property
    def radius_m(self) -> float:
        """Fiber radius in metres."""
        return self.diameter_um * 0.5e-6

    @property
    def density_g_l(self) -> float:
        """Density in g/L (= kg/m^3), the unit of kappa = rho * zeta."""
        return self.density_g_cm3 * 1000.0

    @property
    def ior_mean(self) -> float:
        """Mean of the two principal indices, for closures that take one IOR."""
        return 0.5 * (self.ior_parallel + self.ior_perpendicular)

    @property
    def birefringence(self) -> float:
        """eta_parallel - eta_perpendicular (dimensionless)."""
        return self.ior_parallel - self.ior_perpendicular

    @property
    def beckmann_roughness(self) -> float:
        """Beckmann RMS slope m = tan(beta) for a mean microfacet angle beta."""
        return math.tan(math.radians(self.microfacet_angle_deg))

    def replace(self, **changes: object) -> "FiberSpec":
        """Return a validated copy with ``changes`` applied (source becomes 'user')."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        values["source"] = changes.get("source", "user")
        return FiberSpec(**values)


def microfacet_angle_from_profile(peak_to_valley_nm: float, profile_length_nm: float) -> float:
    """Mean microfacet angle beta = arctan(R_p / l) in degrees ([AL16], V-cavity model)."""
    rp = check_real("peak_to_valley_nm", peak_to_valley_nm, 0.0, 1e5)
    length = check_real("profile_length_nm", profile_length_nm, 0.0, 1e6, low_open=True)
    return math.degrees(math.atan2(rp, length))


@dataclass(frozen=True)
class MeasuredRow:
    """One row of the poster's table, as ranges (low, high)."""

    diameter_um: tuple[float, float]
    density_g_cm3: float
    ior: tuple[float, float]
    roughness_ra_nm: tuple[float, float]
    profile_length_nm: float
    microfacet_angle_deg: tuple[float, float]


# [AL16] table, row by row. Diameters: polyester 10, silk 5-10, cotton 17-20, wool 24-40.
MEASURED: dict[str, MeasuredRow] = {
    "polyester": MeasuredRow((10.0, 10.0), 1.39, (1.73, 1.54), (2.33, 5.0), 30.0, (2.7, 3.5)),
    "silk": MeasuredRow((5.0, 10.0), 1.34, (1.591, 1.538), (8.0, 9.0), 30.0, (6.0, 7.0)),
    "cotton": MeasuredRow((17.0, 20.0), 1.52, (1.578, 1.532), (12.5, 15.8), 50.0, (14.0, 17.0)),
    "wool": MeasuredRow((24.0, 40.0), 1.31, (1.553, 1.542), (6.0, 6.0), 40.0, (5.0, 5.0)),
}


def _midpoint(pair: tuple[float, float]) -> float:
    return 0.5 * (pair[0] + pair[1])


def _spec_from_row(name: str, row: MeasuredRow, aspect_ratio: float, source: str) -> FiberSpec:
    return FiberSpec(
        name=name,
        diameter_um=_midpoint(row.diameter_um),
        density_g_cm3=row.density_g_cm3,
        ior_parallel=row.ior[0],
        ior_perpendicular=row.ior[1],
        roughness_ra_nm=_midpoint(row.roughness_ra_nm),
        profile_length_nm=row.profile_length_nm,
        microfacet_angle_deg=_midpoint(row.microfacet_angle_deg),
        aspect_ratio=aspect_ratio,
        source=source,
    )


@dataclass(frozen=True)
class FiberType:
    """One registry row per fiber type: the measured ``spec``, its UI ``label``, its
    own cross-section (a ``crosssection.cross_sections()`` name; ``spec.aspect_ratio``
    is that profile's bounding-ellipse minor/major ratio, kept in step by a test) and
    its typical yarn construction (``YarnSpec`` keyword arguments)."""

    spec: FiberSpec
    label: str
    cross_section: str
    yarn: tuple[tuple[str, float], ...]


# Default yarn per fiber type. Counts, pitches and flyaway densities are chosen inside
# the ranges [ZLB16] fitted on CT scans of real cotton, rayon, silk and polyester
# yarns (3 plies x 33-75 fibers, eps 0-0.033, beta 0.2-0.46, rho_min 0.85-0.95); the
# silk thread is the poster's 3 x 90 [AL16]. Filament yarns (silk, polyester) have
# few flyaways; staple yarns (cotton, wool) are hairy; mercerizing under tension
# smooths cotton (fewer hairs, flatter migration). These are typical values, not a
# fit to one specific yarn.
def _fiber_type(
    name: str, row: str, label: str, section: str, aspect: float, source: str, **yarn: float
) -> FiberType:
    return FiberType(
        _spec_from_row(name, MEASURED[row], aspect, source), label, section, tuple(yarn.items())
    )


_TABLE = "[AL16] table (midpoints)"
# fmt: off
FIBER_TYPES: dict[str, FiberType] = {t.spec.name: t for t in (
    _fiber_type("polyester", "polyester", "Polyester", "polyester_round", 1.0, _TABLE,
                plies=3, fibers_per_ply=60, ply_pitch_m=3.0e-3, fiber_pitch_m=1.0e-3,
                density_epsilon=0.01, density_beta=0.25, migration_rho_min=0.95,
                loop_density_per_m=40.0, hair_density_per_m=10.0),
    _fiber_type("silk", "silk", "Silk", "silk_triangular", 0.85, _TABLE,
                plies=3, fibers_per_ply=90, ply_pitch_m=2.5e-3, fiber_pitch_m=0.8e-3,
                density_epsilon=0.02, density_beta=0.3, migration_rho_min=0.9,
                loop_density_per_m=60.0, hair_density_per_m=20.0),
    _fiber_type("cotton", "cotton", "Cotton (raw)", "cotton_bean", 0.57, _TABLE,
                plies=3, fibers_per_ply=50, ply_pitch_m=2.0e-3, fiber_pitch_m=0.7e-3,
                density_epsilon=0.03, density_beta=0.4, migration_rho_min=0.85,
                loop_density_per_m=300.0, hair_density_per_m=300.0, hair_reach=3.0),
    # Mercerized cotton is cotton (cellulose I -> II) treated in caustic soda: the
    # poster distinguishes it only by its rounder cross-section with a small lumen. No
    # separate optical measurements are given, so it inherits cotton's row.
    _fiber_type("cotton_mercerized", "cotton", "Cotton (mercerized)", "cotton_mercerized", 0.92,
                "[AL16] cotton row; cross-section per [AL16] figure",
                plies=3, fibers_per_ply=50, ply_pitch_m=2.0e-3, fiber_pitch_m=0.7e-3,
                density_epsilon=0.02, density_beta=0.35, migration_rho_min=0.9,
                loop_density_per_m=150.0, hair_density_per_m=120.0),
    _fiber_type("wool", "wool", "Wool", "wool", 0.9, _TABLE,
                plies=2, fibers_per_ply=40, ply_pitch_m=3.0e-3, fiber_pitch_m=1.2e-3,
                density_epsilon=0.033, density_beta=0.46, migration_rho_min=0.85,
                loop_density_per_m=400.0, hair_density_per_m=500.0, hair_reach=3.5,
                hair_length_m=1.5e-3),
)}
# fmt: on
FIBERS: dict[str, FiberSpec] = {name: t.spec for name, t in FIBER_TYPES.items()}


def fiber_type(name: "str | FiberSpec") -> FiberType:
    """The registry row of a fiber type (by name, or by a spec's name)."""
    return lookup("fiber", FIBER_TYPES, name.name if isinstance(name, FiberSpec) else name)


def own_cross_section(fiber: "str | FiberSpec") -> str:
    """The fiber type's own cross-section name (user specs use their type's)."""
    return fiber_type(fiber).cross_section


def get_fiber(fiber: "str | FiberSpec") -> FiberSpec:
    """Return the ``FiberSpec`` for a registry name, or ``fiber`` itself if it is one."""
    if isinstance(fiber, FiberSpec):
        return fiber
    return lookup("fiber", FIBERS, fiber)
