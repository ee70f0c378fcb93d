"""Measured fiber table and FiberSpec validation (no bpy)."""

import math

import pytest

from fibercloth_addon.core.fiber import fibers
from fibercloth_addon.core.fiber.fibers import FIBERS, MEASURED, FiberSpec, get_fiber


def test_poster_table_values():
    # [AL16] table, transcribed independently of fibers.MEASURED.
    expected = {
        "polyester": (10.0, 1.39, 1.73, 1.54, 3.1),
        "silk": (7.5, 1.34, 1.591, 1.538, 6.5),
        "cotton": (18.5, 1.52, 1.578, 1.532, 15.5),
        "wool": (32.0, 1.31, 1.553, 1.542, 5.0),
    }
    for name, (d, rho, eta1, eta2, beta) in expected.items():
        spec = FIBERS[name]
        assert spec.diameter_um == pytest.approx(d)
        assert spec.density_g_cm3 == rho
        assert (spec.ior_parallel, spec.ior_perpendicular) == (eta1, eta2)
        assert spec.microfacet_angle_deg == pytest.approx(beta)


def test_all_five_fibers_present_and_mercerized_inherits_cotton_optics():
    assert set(FIBERS) == {"polyester", "silk", "cotton", "cotton_mercerized", "wool"}
    merc, raw = FIBERS["cotton_mercerized"], FIBERS["cotton"]
    assert merc.ior_parallel == raw.ior_parallel and merc.density_g_cm3 == raw.density_g_cm3
    assert merc.aspect_ratio > raw.aspect_ratio  # mercerization rounds the section


def test_only_cotton_row_satisfies_arctan_ra_over_l():
    """Erratum of the poster's table: arctan(Ra/l) agrees with the beta column for cotton only."""
    for name, row in MEASURED.items():
        lo = fibers.microfacet_angle_from_profile(row.roughness_ra_nm[0], row.profile_length_nm)
        hi = fibers.microfacet_angle_from_profile(row.roughness_ra_nm[1], row.profile_length_nm)
        overlaps = (
            lo <= row.microfacet_angle_deg[1] + 0.5 and hi >= row.microfacet_angle_deg[0] - 0.5
        )
        assert overlaps == (name == "cotton"), name


def test_microfacet_angle_from_profile_and_beckmann_roughness():
    assert fibers.microfacet_angle_from_profile(50.0, 50.0) == pytest.approx(45.0)
    assert FIBERS["cotton"].beckmann_roughness == pytest.approx(math.tan(math.radians(15.5)))


def test_units():
    silk = FIBERS["silk"]
    assert silk.radius_m == pytest.approx(3.75e-6)
    assert silk.density_g_l == pytest.approx(1340.0)
    assert silk.birefringence == pytest.approx(0.053)


@pytest.mark.parametrize(
    "field,value",
    [
        ("diameter_um", -1.0),
        ("diameter_um", 0.0),
        ("diameter_um", float("nan")),
        ("diameter_um", 1e4),
        ("density_g_cm3", 1390.0),
        ("ior_parallel", 0.9),
        ("microfacet_angle_deg", 60.0),
        ("profile_length_nm", 0.0),
        ("aspect_ratio", 1.5),
        ("roughness_ra_nm", float("inf")),
        ("density_g_cm3", "1.3"),
        ("diameter_um", True),
    ],
)
def test_fiberspec_rejects_out_of_range(field, value):
    with pytest.raises(ValueError) as info:
        FIBERS["silk"].replace(**{field: value})
    message = str(info.value)
    assert (
        field in message and repr(value) in message or field in message and "real number" in message
    )


def test_error_names_field_value_and_range():
    with pytest.raises(
        ValueError, match=r"diameter_um = -1\.0 is outside the allowed range \[0\.5, 200\]"
    ):
        FIBERS["silk"].replace(diameter_um=-1.0)


def test_get_fiber_by_name_record_and_unknown():
    assert get_fiber("wool") is FIBERS["wool"]
    custom = FIBERS["wool"].replace(diameter_um=20.0)
    assert get_fiber(custom) is custom and custom.source == "user"
    with pytest.raises(ValueError, match="unknown fiber 'nylon'; known: cotton"):
        get_fiber("nylon")
    with pytest.raises(ValueError):
        FiberSpec(
            name="",
            diameter_um=10,
            density_g_cm3=1,
            ior_parallel=1.5,
            ior_perpendicular=1.5,
            roughness_ra_nm=1,
            profile_length_nm=1,
            microfacet_angle_deg=1,
        )
