"""Dye absorption: depth of shade -> absorption coefficient mu_a per wavelength and RGB.

Model [AL16] (Aliaga et al. 2016 poster, "Absorption"):
    mu_a = kappa * c,   kappa = rho * zeta,   c = eps_m / w
with rho the fiber density (g/L), zeta the depth of shade (g dye per g fiber), so kappa
is the dye mass concentration in the fiber (g/L); eps_m the molar extinction, w the
dye's molar mass (g/mol), so c is the extinction per gram.

Units, written out. Tabulated molar extinction coefficients are decadic, in
L mol^-1 cm^-1 (absorbance A = eps * C[mol/L] * l[cm], transmittance 10^-A). The
natural absorption coefficient in 1/m is therefore
    mu_a [1/m] = ln(10) * eps [L/(mol cm)] * 100 [cm/m] * rho [g/L] * zeta / w [g/mol].

Spectra. For each dye only the band maximum (lambda_max, eps_max) is taken from the
literature; the band *shape* is modelled as a Gaussian in wavenumber with the stated
full width at half maximum (typical of the broad charge-transfer bands of azo and
anthraquinone dyes), not measured.

Sources:
  [MW]  molar masses: Reactive Black 5 991.8, Reactive Blue 19 626.5, Disperse Red 1
        314.3, Disperse Orange 3 242.2 g/mol (PubChem / Wikipedia compound pages, as
        collected in the design notes the project started from).
  [LMAX] band maxima as listed by the suppliers' catalogues (Sigma-Aldrich): RB5 597 nm,
        RB19 592 nm, DR1 502 nm, DO3 443 nm (aqueous for the reactive dyes, ethanol
        or methanol for the disperse dyes).
  [EPS] peak molar extinctions: representative literature magnitudes for these
        chromophores (bis-azo RB5 ~3e4, anthraquinone RB19 ~1e4, push-pull mono-azo
        DR1 ~3e4 and DO3 ~2e4 L/mol/cm). They were not checked against one primary
        measurement in this project: treat them as +-30 % and replace them with a
        measured spectrum when one is available.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..base.errors import InputError
from ..base.spread import log_uniform_factor
from ..base.validation import check_real, lookup
from .colour import spectral_absorption_to_rgb_over_paths, wavelengths_nm
from .fibers import FiberSpec, get_fiber

LN10 = math.log(10.0)
CM_PER_M = 100.0
DEPTH_OF_SHADE_RANGE = (0.0, 0.1)  # accepted by the API (fraction, 0.1 = 10 %)
DEPTH_OF_SHADE_UI_RANGE = (0.001, 0.04)  # the poster's pale-to-deep range, 0.1 %-4 %
DEFAULT_DEPTH_OF_SHADE = 0.01  # 1 %: a medium shade, where a newly chosen dye starts


def depth_of_shade_from_percent(percent: float, field: str) -> float:
    """A depth of shade in percent - the unit of the panel, the CLI and preset files - as
    the fraction the core computes with (1 % -> 0.01); outside the poster's range
    (``DEPTH_OF_SHADE_UI_RANGE``, 0.1 %-4 %) it is refused naming ``field``."""
    low, high = (100.0 * x for x in DEPTH_OF_SHADE_UI_RANGE)
    if not low <= percent <= high:
        raise InputError(f"{field} must be in [{low:g}, {high:g}] %, got {percent!r}")
    return percent / 100.0


def depth_of_shade_percent(fraction: float) -> float:
    """A depth of shade fraction in percent (0.01 -> 1), at the 6 decimals files keep."""
    return round(fraction * 100.0, 6)


@dataclass(frozen=True)
class AbsorptionBand:
    """One Gaussian band in wavenumber: peak wavelength (nm), decadic molar extinction at
    the peak (L mol^-1 cm^-1) and full width at half maximum (cm^-1)."""

    peak_nm: float
    peak_extinction: float
    fwhm_cm1: float


@dataclass(frozen=True)
class Dye:
    """A dye: class, molar mass (g/mol), absorption bands and the fibers it fixes on."""

    name: str
    label: str
    dye_class: str
    molar_mass_g_mol: float
    bands: tuple[AbsorptionBand, ...]
    substrates: tuple[str, ...]
    citation: str

    def molar_extinction(self, wavelength_nm: np.ndarray) -> np.ndarray:
        """Decadic molar extinction eps(lambda) in L mol^-1 cm^-1 (modelled band shape)."""
        nu = 1e7 / np.asarray(wavelength_nm, dtype=np.float64)  # wavenumber, 1/cm
        eps = np.zeros_like(nu)
        for band in self.bands:
            x = (nu - 1e7 / band.peak_nm) / band.fwhm_cm1
            eps += band.peak_extinction * np.exp(-4.0 * math.log(2.0) * x * x)
        return eps

    def suits(self, fiber: "str | FiberSpec") -> bool:
        """Whether this dye class fixes on the fiber in industrial practice."""
        spec = get_fiber(fiber)
        return spec.name in self.substrates or spec.name.split("_")[0] in self.substrates


_CITATION = "[MW] molar mass; [LMAX] band maximum; [EPS] peak extinction; band shape modelled"

# Reactive dyes bond covalently to cellulose (and to the amino groups of wool and silk);
# disperse dyes dissolve in hydrophobic polyester (and, weakly, in silk) [HM08].
# fmt: off
DYES: dict[str, Dye] = {
    "reactive_black_5": Dye(
        "reactive_black_5", "Reactive Black 5", "reactive", 991.8,
        (AbsorptionBand(597.0, 3.0e4, 3500.0),), ("cotton", "wool", "silk"), _CITATION),
    "reactive_blue_19": Dye(
        "reactive_blue_19", "Reactive Blue 19 (Remazol Brilliant Blue R)", "reactive", 626.5,
        (AbsorptionBand(592.0, 1.0e4, 4000.0),), ("cotton", "wool", "silk"), _CITATION),
    "disperse_red_1": Dye(
        "disperse_red_1", "Disperse Red 1", "disperse", 314.3,
        (AbsorptionBand(502.0, 3.0e4, 5000.0),), ("polyester", "silk"), _CITATION),
    "disperse_orange_3": Dye(
        "disperse_orange_3", "Disperse Orange 3", "disperse", 242.2,
        (AbsorptionBand(443.0, 2.0e4, 6000.0),), ("polyester", "silk"), _CITATION),
}
# fmt: on


def get_dye(dye: "str | Dye") -> Dye:
    """Return the ``Dye`` for a registry name, or ``dye`` itself if it is one."""
    if isinstance(dye, Dye):
        return dye
    return lookup("dye", DYES, dye)


def dye_name(dye: "str | Dye | None") -> "str | None":
    """The registry name of ``dye`` (None when undyed); names pass through."""
    if dye is None or isinstance(dye, str):
        return dye
    return dye.name


@dataclass(frozen=True)
class Absorption:
    """Absorption of a dyed fiber: spectral and RGB mu_a in 1/m."""

    wavelength_nm: np.ndarray
    spectral: np.ndarray
    rgb: np.ndarray
    rgb_path_length_m: float

    def sigma_per_radius(self, radius_m: float) -> np.ndarray:
        """Dimensionless RGB absorption mu_a * r, the unit hair closures expect
        (their chord length through the fiber is measured in fiber radii)."""
        return self.rgb * radius_m

    def transmitted_rgb(self) -> tuple[float, float, float]:
        """Linear RGB transmitted along the RGB path length: the dye's hue, for
        previews."""
        return tuple(float(x) for x in np.exp(-self.rgb * self.rgb_path_length_m))


def mean_chord_length_m(fiber: FiberSpec) -> float:
    """Mean chord of a disc of the fiber's diameter, 4A/P = pi d / 4 (Cauchy), in m:
    the average in-fiber path of light entering at a uniformly random offset."""
    return math.pi * fiber.diameter_um * 1e-6 / 4.0


def absorption_coefficient(
    dye: "str | Dye", depth_of_shade: float, fiber: "str | FiberSpec"
) -> Absorption:
    """mu_a = ln(10) * eps * 100 * rho * zeta / w, per wavelength and as RGB (1/m).

    ``depth_of_shade`` is a fraction (0.001 = 0.1 %), valid in [0, 0.1]. The RGB value
    reproduces, under D65 and in CIEDE2000, the colour of the spectral transmittance
    over 1 to 40 mean chords (``mean_chord_length_m``; ``colour.CHORD_COUNTS``): the
    path lengths light takes through the fibers of a yarn, not one fiber only.
    """
    zeta = check_real("depth_of_shade", depth_of_shade, *DEPTH_OF_SHADE_RANGE)
    return _absorption(get_dye(dye), zeta, get_fiber(fiber))


@lru_cache(maxsize=256)
def _absorption(dye_rec: Dye, zeta: float, fiber_rec: FiberSpec) -> Absorption:
    """``absorption_coefficient`` for validated records (cached: the colour fit takes
    ~20-50 ms and the panel asks on every redraw)."""
    lam = wavelengths_nm()
    kappa = fiber_rec.density_g_l * zeta  # g/L
    extinction_per_gram = dye_rec.molar_extinction(lam) / dye_rec.molar_mass_g_mol  # L/(g cm)
    spectral = LN10 * CM_PER_M * kappa * extinction_per_gram  # 1/m
    path = mean_chord_length_m(fiber_rec)
    rgb = spectral_absorption_to_rgb_over_paths(spectral, path)
    for array in (spectral, rgb):
        array.setflags(write=False)
    return Absorption(lam, spectral, rgb, path)


# A second uniform per fiber from its one random attribute u: frac(617 u) is uniform
# when u is, and nearly uncorrelated with it (u sets the roughness's jitter).
COLOUR_HASH = 617.0


def fiber_absorption_factor(u: object, spread: float) -> np.ndarray:
    """Per fiber, the factor on its absorption coefficient for a fiber-to-fiber spread
    of dye uptake and pigment (``spread``: the standard deviation of log absorption;
    mu_a = kappa c is linear in each fiber's concentration c): exp(a (2 v - 1)) a /
    sinh(a), a = sqrt(3) spread, v = frac(``COLOUR_HASH`` u) for the fiber's uniform
    ``u`` in [0, 1) - log-uniform with that standard deviation (the shader computes it
    from u with five maths nodes) and mean exactly 1, so the yarn holds its dye
    (``base.spread.log_uniform_factor``)."""
    v = np.mod(COLOUR_HASH * np.asarray(u, dtype=np.float64), 1.0)
    return log_uniform_factor(v, spread)
