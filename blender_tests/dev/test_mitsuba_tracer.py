"""The tracer's yardstick (fibercloth_dev.mitsuba_tracer) does the tracer's work: on a
profile both represent exactly (a regular polygon), Mitsuba's paths take as many
segments as the numpy tracer's, so their segments per second compare."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from fibercloth_addon.core.optics.tracer import Optics, trace_incidence
from fibercloth_dev.mitsuba_tracer import polygon_section

ROOT = Path(__file__).resolve().parents[2]
SIDES, THETA_I, PSI, MU, RAYS, BATCHES = 7, 0.6, 0.3, 1.0, 4000, 8


def test_mitsuba_paths_take_as_many_segments_as_the_tracers():
    command = [sys.executable, "-m", "fibercloth_dev.mitsuba_tracer"]
    command += [str(v) for v in (SIDES, THETA_I, PSI, MU, RAYS, BATCHES)]
    run = subprocess.run(command, capture_output=True, check=True, cwd=ROOT)
    theirs = np.array(json.loads(run.stdout))
    optics = Optics(1.55, 1.55, 0.0, (MU,) * 3)
    section = polygon_section(SIDES)
    ours = np.array(
        [
            trace_incidence(section, optics, THETA_I, PSI, RAYS, np.random.default_rng(k))[
                1
            ].segments
            for k in range(BATCHES)
        ]
    )
    # Standard errors of the two means from the spread of their independent batches.
    sigma = np.hypot(ours.std(ddof=1), theirs.std(ddof=1)) / np.sqrt(BATCHES)
    assert abs(ours.mean() - theirs.mean()) <= 5 * sigma, (ours.mean(), theirs.mean(), sigma)
    assert ours.mean() > 2 * RAYS  # most paths enter and leave: the trace is not trivial
