"""SafeMPCPlanner's safe region (the band about the ProMP mean) and its score rate closed
through the wearer (ds/dq + K_h ds/dtau_o), stepped directly with fixed inputs."""

from __future__ import annotations

import numpy as np
import pytest

from planners.demos import healthy_demonstrations, resample, stack_phase
from planners.mpc import SafeMPCPlanner
from planners.promp import ProMP

H = 0.004


@pytest.fixture(scope="module")
def promp_file(tmp_path_factory) -> str:
    demos = healthy_demonstrations(3, 4, seed=2)
    q, dq = stack_phase([resample(d) for d in demos][:7])
    return str(ProMP().fit(q, dq).save(tmp_path_factory.mktemp("band") / "promp.npz"))


def run(promp_file: str, steps: int = 600, s: float = 8.0, ds_dq=(3.0, -2.0, 4.0),
        ds_dtau=(0.0, 0.0, 0.0), **params) -> tuple[SafeMPCPlanner, np.ndarray]:
    p = SafeMPCPlanner({"promp_file": promp_file, "start_s": 0.2, "solver": "clarabel",
                        **params})
    p.reset()
    p.s.v[:], p.ds_dq.v[:], p.ds_dtau.v[:] = s, ds_dq, ds_dtau
    out = []
    for k in range(steps):
        p.step(k * H)
        out.append(p.q_d.v.copy())
    return p, np.array(out)


def test_the_band_keeps_the_plan_within_k_std_of_the_mean(promp_file):
    """A score held high with a steep gradient drives the unbounded MPC far from the ProMP's
    mean; with band_sigma = 1 the plan stays within mean +- 1 std at its phase."""
    free, q_free = run(promp_file)
    banded, q_band = run(promp_file, band_sigma=1.0)
    t = H * np.arange(len(q_band))          # q_d at step k: the state clipped at k h
    tr = banded.promp.trajectory(np.clip((t - 0.2) / 6.0, 0, 1), 6.0)
    dev_band = np.abs(q_band - tr["q"]) / tr["q_std"]
    dev_free = np.abs(q_free - tr["q"]) / tr["q_std"]
    assert dev_free.max() > 3.0              # without the band the plan leaves the region
    assert dev_band.max() <= 1.0 + 1e-3      # the band is interpolated on a phase grid


def test_the_wearer_closed_rate_is_the_printed_mpc_with_an_effective_gradient(promp_file):
    """wearer_stiffness K_h: the MPC's gradient is ds/dq + K_h ds/dtau; the same plan as the
    printed planner fed that gradient as ds/dq."""
    k_h, g, g_tau = 50.0, np.array([1.0, -0.5, 2.0]), np.array([0.02, 0.01, -0.03])
    _, closed = run(promp_file, ds_dq=g, ds_dtau=g_tau, wearer_stiffness_nm_per_rad=k_h)
    _, printed = run(promp_file, ds_dq=g + k_h * g_tau, ds_dtau=g_tau)
    _, plain = run(promp_file, ds_dq=g, ds_dtau=g_tau)
    np.testing.assert_array_equal(closed, printed)
    assert np.abs(closed - plain).max() > 1e-3
