"""The wrist's closed-form geometry (plant.wrist.geometry): the loop closure that gives the
actuator angles, against the mechanism's vector geometry and the reduced model."""

from __future__ import annotations

import numpy as np
import pytest
import wrist_probes as probes

from plant import wrist as w
from plant.wrist import geometry as g

P = w.WristParams(axis_offset_m=0.005)


def configurations(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(P.rom_rud_min_rad, P.rom_rud_max_rad, n),
                            rng.uniform(P.rom_fe_min_rad, P.rom_fe_max_rad, n)])


def test_crank_angles_close_both_loops_and_are_zero_at_the_neutral_pose():
    np.testing.assert_allclose(g.crank_angles(P, (0.0, 0.0)), 0.0, atol=1e-15)
    for q in configurations(20, seed=1):
        theta = g.crank_angles(P, q)
        assert np.max(np.abs(probes.loop_closure_residual(P, q, theta))) < 1e-15
        # the linkage turns rigidly with FE: theta_i(q) = psi_i(q_RUD) + q_FE
        np.testing.assert_allclose(theta - q[1], g.crank_angles(P, (q[0], 0.0)), atol=1e-14)


def test_crank_rates_are_the_reduced_models_jacobian():
    model = w.WristModel(P, backend="python")
    rng = np.random.default_rng(2)
    for q in configurations(10, seed=3):
        qd = rng.normal(size=2)
        np.testing.assert_allclose(g.crank_rates(P, q, qd), model.J_ue(q) @ qd, rtol=0,
                                   atol=1e-8 * max(1.0, float(np.max(np.abs(qd)))))


def test_a_linkage_out_of_reach_is_named():
    with pytest.raises(w.WristParameterError, match=r"singular or cannot close at RUD = .* "
                                                    r"crank_length_m"):
        g.check_linkage(_unchecked(crank_length_m=0.01))


def _unchecked(**changes: float) -> w.WristParams:
    """WristParams with ``changes`` and no __post_init__ checks (to call check_linkage)."""
    p = object.__new__(w.WristParams)
    for name, value in {**w.WristParams().as_dict(), **changes}.items():
        object.__setattr__(p, name, value)
    return p
