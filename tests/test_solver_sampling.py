"""Per-element maxima from sampled frames (``maxima_interval``) against every-step maxima.

The reference is built from the public API alone: an every-step solver whose output
interval is the frame interval, with an ``on_output`` hook that takes the maximum of
:meth:`Solver.strain_fields` over the output times (what a post-processor does with
a solver's field-output frames).
"""

import numpy as np
import pytest

from headimpact.errors import ParameterError
from headimpact.geometry import REGION_ID, voxels_to_mesh
from headimpact.loading import single_axis
from headimpact.materials import NeoHooke
from headimpact.solver import Solver

FRAME = 1e-3  # s
T_END = 0.012  # s: the pulse's peak strain rate and most of its strain


@pytest.fixture(scope="module")
def phantom():
    """A brain block in a rigid shell (the skull), 1 cm voxels: one material compiles fast."""
    vol = np.full((7, 7, 7), REGION_ID["skull"], dtype=np.int32)
    vol[1:-1, 1:-1, 1:-1] = REGION_ID["white_matter"]
    return voxels_to_mesh(vol, np.diag([0.01, 0.01, 0.01, 1.0]))


def _solver(mesh, **kw):
    pulse = single_axis("sagittal", n_cycles=1, peak=36.0, duration=0.010, rest=0.005)
    # one fixed step that divides the frame: both solvers take the same steps
    brain = {"white_matter": NeoHooke(mu=1.0e3, bulk=1.0e6, density=1040.0)}
    return Solver(mesh, brain, pulse, dtype="float32", dt=FRAME / 100, **kw)


@pytest.fixture(scope="module")
def runs(phantom):
    sampled = _solver(phantom, output_interval=4 * FRAME, maxima_interval=FRAME)
    state, hist = sampled.advance(sampled.init(), T_END)
    fields = sampled.cycle_fields(state)

    every = _solver(phantom, output_interval=FRAME)
    frames = []
    state_e, _ = every.advance(
        every.init(), T_END, on_output=lambda s: frames.append(every.strain_fields(s)) or {}
    )
    return fields, hist, frames, every.cycle_fields(state_e)


def test_sampled_maxima_are_the_maxima_over_the_frames(runs):
    fields, hist, frames, _ = runs
    assert len(hist["time"]) == 3  # outputs every 4 frames: the frame-only chunks left no record
    np.testing.assert_allclose(hist["time"], [0.004, 0.008, 0.012], rtol=1e-12)
    assert len(frames) == round(T_END / FRAME)
    for key in ("mps", "mpsr"):
        solid = np.isfinite(frames[0][key])
        ref = np.max(np.stack([f[key][solid] for f in frames]), axis=0)
        got = fields["c" + key]
        assert np.all(np.isfinite(got) == solid)
        # the same steps (a fixed step on the same frame grid), so the same numbers
        np.testing.assert_allclose(got[solid], ref, rtol=1e-6, atol=1e-9)


def test_frames_miss_the_peaks_that_every_step_sees(runs):
    fields, _, _, every = runs
    solid = np.isfinite(every["cmps"])
    for key in ("cmps", "cmpsr"):
        assert np.all(fields[key][solid] <= every[key][solid] * (1 + 1e-5) + 1e-7)
    # a 1 ms frame misses part of the strain-rate peak of a 10 ms pulse, not of the strain
    rate = np.percentile(fields["cmpsr"][solid], 95) / np.percentile(every["cmpsr"][solid], 95)
    strain = np.percentile(fields["cmps"][solid], 95) / np.percentile(every["cmps"][solid], 95)
    assert rate < 0.99 and 0.9 < strain <= 1.0


@pytest.mark.parametrize("bad", [-1e-3, float("nan"), 2.0, True])
def test_a_bad_interval_is_refused_with_its_unit(phantom, bad):
    with pytest.raises(ParameterError, match="maxima_interval"):
        _solver(phantom, maxima_interval=bad)
