"""SafeMPCPlanner's per-step fast paths give the values of the numpy calls they replace, bit for
bit: the band row (one interpolation for the 3n rows instead of np.interp per row), the phase
at one time (Python floats instead of one-element arrays) and the rest pose before the start."""

from __future__ import annotations

import numpy as np
import pytest

from planners.demos import healthy_demonstrations, resample, stack_phase
from planners.mpc import SafeMPCPlanner
from planners.promp import ProMP


@pytest.fixture(scope="module")
def promp_file(tmp_path_factory) -> str:
    demos = healthy_demonstrations(3, 4, seed=3)
    q, dq = stack_phase([resample(d) for d in demos][:7])
    return str(ProMP().fit(q, dq).save(tmp_path_factory.mktemp("band") / "promp.npz"))


def planner(promp_file: str, **params) -> SafeMPCPlanner:
    p = SafeMPCPlanner({"promp_file": promp_file, "start_s": 0.5, "duration_s": 6.0,
                        "band_sigma": 2.0, "solver": "clarabel", **params})
    p.reset()
    return p


def test_the_band_row_is_np_interp_bit_for_bit(promp_file):
    p = planner(promp_file)
    grid = p._band_z
    rng = np.random.default_rng(0)
    zs = np.concatenate([rng.uniform(0, 1, 3000), grid[::7], [0.0, 1.0, grid[-2]],
                         np.nextafter(grid[1:-1:11], 0.0), np.nextafter(grid[1:-1:13], 1.0)])
    for z in zs:
        ref = np.array([np.interp(z, grid, row) for row in p._band])
        np.testing.assert_array_equal(p._band_row(float(z)), ref)


@pytest.mark.parametrize("repeat", [False, True])
def test_the_phase_at_one_time_is_the_array_phase_bit_for_bit(promp_file, repeat):
    p = planner(promp_file, repeat=repeat)
    rng = np.random.default_rng(1)
    ts = np.concatenate([rng.uniform(0, 20, 2000), 0.004 * np.arange(5000),
                         [0.5, 6.5, 12.5, np.nextafter(0.5, 0), np.nextafter(6.5, 7)]])
    for t in ts:
        z, moving = p._phase(np.array([t]))
        z1, moving1 = p._phase_at(float(t))
        assert np.float64(z1).tobytes() == z[0].tobytes() and moving1 == moving[0], t


def test_the_rest_pose_before_the_start_is_the_reference_there(promp_file):
    p = planner(promp_file)
    for t in (0.0, 0.1, 0.496):
        for a, b in zip(p._at_rest, p._reference(np.array([t]))):
            np.testing.assert_array_equal(a, b)
    p.step(0.1)
    np.testing.assert_array_equal(p.q_d.v, p.promp.mean(np.array([0.0]), 6.0)[0][0])
    assert not p.qd_d.v.any() and not p.qdd_d.v.any()
