"""Eq. (16)-(19) in closed loop with the Exudyn arm (plant.sea_arm.stepper), no wearer.

* F6: with an exact model (the plant without friction is the known model) z -> 0: from an
  initial error, |z| < 1e-3 rad/s after 2 s while holding a pose. Along a moving reference z
  stays at the SEA's singular-perturbation term: adding Eq. (1) and (2) gives
  (M + B) zdot + (C + K_z) z = -K_v (thetad - qd) - B (thetadd - qdd), which the recorded
  rotor and link states predict.
* F2: friction compensation (Table II's psi, as identified) at least halves the mean tracking
  error of the identification task (paper: 0.068 -> 0.034 rad).
"""

from __future__ import annotations

import numpy as np
import pytest

from plant.sea_arm.model import SeaArmModel

TABLE_II = SeaArmModel().psi.tolist()
ID_GAINS = {"C_d": 5.0, "K_d": 50.0}          # C_d^-1 K_d = alpha = 10 /s (Step 2)


@pytest.mark.parametrize("washout_hz", [None, 1.0])
def test_z_vanishes_while_holding_a_pose_F6(sea_loop, washout_hz):
    q_d = np.array([0.5, 0.7, 1.0])
    loop = sea_loop(plant_friction=False, q0=q_d + [0.08, -0.06, 0.1],
                    controller={"K_v_washout_hz": washout_hz})
    r = loop.run(3.0, lambda t: (q_d, np.zeros(3), np.zeros(3)), record=("t", "z", "q"))
    z, t = np.abs(r["z"]), r["t"]
    print(f"washout {washout_hz}: |z| max {z.max():.3f} at first, after 2 s "
          f"{z[t >= 2.0].max():.2e} rad/s")
    assert z[t < 0.1].max() > 0.05                      # it did start away from z = 0
    assert z[t >= 2.0].max() < 1e-3
    assert np.abs(r["q"][-1] - q_d).max() < 1e-3        # and the impedance pulled q to q_d


def test_z_along_a_reach_is_the_sea_term(sea_loop, reach):
    loop = sea_loop(plant_friction=False)
    r = loop.run(12.0, reach, record=("t", "z", "qd", "thetad"))
    T = loop.ctrl.period_s
    dd = r["thetad"] - r["qd"]
    pred = -(22.0 * dd + 0.25 * np.gradient(dd, T, axis=0)) / 15.0   # quasi-static z
    sel = r["t"] > 2.0
    z = r["z"][sel]
    rel = np.sqrt(((z - pred[sel]) ** 2).mean(0) / (z ** 2).mean(0))
    print(f"max |z| after 2 s {np.abs(z).max(0)} rad/s; unexplained share {rel}")
    assert np.all(rel < 0.25)
    assert np.abs(z).max() < 0.02


def test_friction_compensation_halves_the_error_F2(sea_loop, excitation):
    errors = {}
    for name, psi in (("off", [0.0] * 9), ("on", TABLE_II)):
        loop = sea_loop(controller={**ID_GAINS, "K_v_washout_hz": 1.0},
                        friction={"psi0": psi, "update": False,
                                  "regressor_velocity": "reference"})
        r = loop.run(40.0, excitation, record=("t", "q", "q_d"))
        sel = r["t"] >= 10.0
        errors[name] = float(np.abs(r["q"][sel] - r["q_d"][sel]).mean())
    ratio = errors["on"] / errors["off"]
    print(f"mean |q - q_d|: without compensation {errors['off']:.4f} rad, with "
          f"{errors['on']:.4f} rad (ratio {ratio:.3f}; paper 0.068 -> 0.034, 0.50)")
    assert ratio <= 0.5
    assert 0.002 < errors["off"] < 0.2
