"""The reference trajectories of paper B's control experiments (controllers/trajectories.py):
derivatives against central differences, the reach's poses and timing, the fade-in."""

from __future__ import annotations

import numpy as np
import pydantic
import pytest

from controllers.trajectories import ExcitationTrajectory, ReachTrajectory


def sample(block, times):
    block.reset()
    out = []
    for t in times:
        block.step(t)
        out.append(np.concatenate([p.v for p in block.outputs.values()]))
    return np.array(out).reshape(len(times), 3, -1)


@pytest.mark.parametrize("block", [ExcitationTrajectory({}),
                                   ReachTrajectory({"start_s": 0.5, "pause_s": 1.0})])
def test_derivatives_are_consistent(block):
    h = 1e-5
    for t in np.linspace(0.1, 14.0, 37):
        y = sample(block, [t - h, t, t + h])
        assert np.allclose((y[2, 0] - y[0, 0]) / (2 * h), y[1, 1], atol=1e-6)
        assert np.allclose((y[2, 1] - y[0, 1]) / (2 * h), y[1, 2], atol=1e-4)


def test_excitation_starts_at_rest_at_the_offset_and_reaches_its_speeds():
    b = ExcitationTrajectory({})
    y = sample(b, np.arange(0.0, 100.0, 0.004))
    assert np.allclose(y[0, 0], b.p.offset_rad) and np.allclose(y[0, 1:], 0.0)
    speed = np.abs(y[:, 1]).max(0)
    assert np.all(speed > 1.2) and np.all(speed < 1.8)
    lo, hi = y[:, 0].min(0), y[:, 0].max(0)
    assert np.all(lo > -0.05) and np.all(hi < np.radians(120))       # inside the stops


def test_reach_poses_and_timing():
    rest, peak = [0.1, 0.2, 0.3], [0.5, 0.9, 1.8]
    b = ReachTrajectory({"rest_rad": rest, "peak_rad": peak, "start_s": 1.0, "pause_s": 2.0,
                         "repeats": 2})
    y = sample(b, [0.0, 1.0, 4.0, 7.0, 8.0, 12.0, 15.0, 16.0, 30.0])
    for i in (0, 1, 3, 4, 6, 7, 8):                        # before, between, after: at rest
        assert np.allclose(y[i, 0], rest) and np.allclose(y[i, 1:], 0.0)
    for i in (2, 5):                                       # T/2 into each reach: the peak
        assert np.allclose(y[i, 0], peak) and np.allclose(y[i, 1], 0.0)


def test_bad_shapes_are_located():
    with pytest.raises(pydantic.ValidationError, match="amplitude_rad.*3 rows"):
        ExcitationTrajectory({"amplitude_rad": [[0.1], [0.2]], "frequency_hz": [[1], [1]]})
    with pytest.raises(pydantic.ValidationError, match="frequency_hz.*> 0"):
        ExcitationTrajectory({"frequency_hz": [[0.2, 0.0], [0.2, 0.5], [0.2, 0.5]]})
    with pytest.raises(pydantic.ValidationError, match="peak_rad: expected 3"):
        ReachTrajectory({"peak_rad": [1.0, 2.0]})
