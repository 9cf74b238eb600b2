"""Friction identification (paper B, Step 2) in closed loop with the Exudyn arm, shortened:
Eq. (15) with the settings of scenarios/paper_b/fig6_friction_id.yaml on a friction set other
than Table II, so the test shows adaptation rather than tuning. The oracle is the plant's own
friction law over the velocities the run visited. The full 600 s runs and Table II are in
tests/evals/test_paper_b_control.py (F1)."""

from __future__ import annotations

import numpy as np
import pytest

from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParams

pytestmark = pytest.mark.slow

SET_2 = {"friction_coulomb_nm": (3.0, 1.5, 0.0, 2.5, 0.0),
         "friction_viscous_nms_per_rad": (0.8, 1.2, 0.0, 2.0, 0.0),
         "friction_quadratic_nms2_per_rad2": (0.2, 0.3, 0.0, 1.0, 0.0)}
FIG6 = dict(controller={"C_d": 5.0, "K_d": 50.0, "K_v_washout_hz": 1.0},
            friction={"Gamma": [40.0, 20.0, 20.0], "regressor_velocity": "reference"})


def curve_error(model: SeaArmModel, psi_hat: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """max over the visited speeds of |tau_f(v) - Y(v) psi_hat| per joint, N.m."""
    v = np.linspace(qd.min(0), qd.max(0), 400)
    return np.abs(np.array([model.friction(x) - model.friction(x, psi_hat)
                            for x in v])).max(0)


def test_adaptation_learns_a_second_friction_set(sea_loop, excitation):
    params = SeaArmParams(**SET_2)
    model = SeaArmModel(params)
    loop = sea_loop(params=params, **FIG6)
    r = loop.run(150.0, excitation, record=("t", "qd", "psi_hat", "q", "q_d"))
    psi_hat = r["psi_hat"][-1]
    before = curve_error(model, np.zeros(9), r["qd"])
    after = curve_error(model, psi_hat, r["qd"])
    rel = (psi_hat - model.psi) / model.psi
    print(f"psi true {model.psi}\npsi_hat  {np.round(psi_hat, 3)}\nrelative {np.round(rel, 3)}"
          f"\ncurve error per joint {np.round(after, 3)} N.m (from {np.round(before, 2)})")
    assert np.all(after < 0.15 * before)
    assert np.all(np.abs(rel[[0, 3, 6]]) < 0.15)        # the Coulomb levels a
    e = np.abs(r["q"] - r["q_d"])[r["t"] > 100.0].mean()
    assert e < 0.002                                    # and the tracking error is small
