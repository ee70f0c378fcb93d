"""Phase functions of fiber volumes: normalization, fits, and the table's phase (no bpy)."""

import math

import numpy as np
import pytest

from fibercloth_addon.core.optics import phase
from fibercloth_addon.core.optics.baking import BakeInputs, bake
from fibercloth_addon.core.optics.quality import Quality
from fibercloth_addon.core.optics.volume_scattering import volume_scattering

MU, DMU = np.linspace(-1.0, 1.0, 200_001, retstep=True)


@pytest.mark.parametrize(
    "candidate",
    [
        phase.Phase("hg", 0.7),
        phase.Phase("hg", -0.3),
        phase.Phase("draine", 0.6, alpha=2.5),
        phase.Phase("hg2", 0.8, g2=-0.4, weight=0.7),
    ],
)
def test_every_phase_integrates_to_one_and_has_its_mean_cosine(candidate):
    values = candidate(MU)
    assert np.trapz(values, dx=DMU) * 2 * math.pi == pytest.approx(1.0, abs=1e-6)
    if candidate.kind != "draine":  # HG's mean cosine is g, analytically
        assert np.trapz(MU * values, dx=DMU) * 2 * math.pi == pytest.approx(
            candidate.mean_cosine(), abs=1e-6
        )


@pytest.mark.parametrize(
    "truth",
    [
        phase.Phase("hg", 0.55),
        phase.Phase("hg2", 0.85, g2=-0.3, weight=0.75),
        phase.Phase("draine", 0.4, alpha=3.0),
    ],
)
def test_fit_recovers_a_phase_from_its_own_binned_density(truth):
    edges = phase.bin_edges()
    density = np.array(
        [np.mean(truth(np.linspace(a, b, 65))) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    )
    best, errors = phase.fit_phase(density)
    assert best.error < 0.01 and best.error <= min(errors.values()) + 1e-12
    assert best.mean_cosine() == pytest.approx(truth.mean_cosine(), abs=0.01)


def test_table_phase_is_normalized_and_its_mean_cosine_is_the_tables_g(tmp_path):
    """Two computations of the same average: the binned phase's first moment equals
    ``volume_scattering``'s g to the bin quantization."""
    table = bake(
        BakeInputs(
            "silk", "disperse_orange_3", 0.01, quality=Quality(8, 16, 2, 4000), cache_dir=tmp_path
        ),
        workers=1,
    )
    density = phase.table_phase(table)
    edges = phase.bin_edges()
    width = edges[1] - edges[0]
    assert np.sum(density) * 2 * math.pi * width == pytest.approx(1.0, abs=1e-12)
    assert np.all(density >= 0)
    centres = 0.5 * (edges[1:] + edges[:-1])
    mean_cos = np.sum(centres * density) * 2 * math.pi * width
    assert mean_cos == pytest.approx(volume_scattering(table)[1], abs=width)
    best, errors = phase.fit_phase(density)
    assert best.error <= errors["hg_moment"]
