"""The transparent mode on the Exudyn SEA arm: the robot carries the arm's weight and its own
cable friction, so a small wearer torque moves the arm."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from controllers.transparent import TransparentController
from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParams
from plant.sea_arm.stepper import SeaArmStepper

H = 1e-3


def closed_loop(ctrl: TransparentController, tau_e, seconds: float, q0=(0.3, 0.5, 0.8)):
    """Controller at 250 Hz (every 4th 1 ms plant step), wearer torque tau_e(t) at 1 kHz."""
    out, tau_c = [], []
    with SeaArmStepper(SeaArmParams(), q0=q0) as st:
        y = np.array(st.outputs())
        u = np.zeros(3)
        for k in range(int(round(seconds / H))):
            if k % 4 == 0:
                ctrl.q.v[:], ctrl.qd.v[:] = y[0:3], y[3:6]
                ctrl.theta.v[:], ctrl.thetad.v[:] = y[6:9], y[9:12]
                ctrl.step(k * H)
                u = ctrl.u.v.copy()
            st.set_inputs([*u, *tau_e(k * H), 0.0, 0.0, 0.0])
            st.step(H)
            y = np.array(st.outputs())
            out.append(y)
            tau_c.append(ctrl.tau_c.v.copy())
    return np.array(out), np.array(tau_c)


def test_the_arm_holds_still_against_gravity_without_the_wearer():
    """Lifted arm, no wearer torque: the robot carries the weight (and friction holds), so the
    arm stays within 0.02 rad of where it started over 2 s, and the SEA torque equals the
    compensation torque within 0.05 N.m once the first 0.1 s are over."""
    ctrl = TransparentController()
    out, tau_c = closed_loop(ctrl, lambda t: np.zeros(3), 2.0)
    assert np.abs(out[:, :3] - [0.3, 0.5, 0.8]).max() < 0.02
    assert np.abs(out[100:, 12:15] - tau_c[100:]).max() < 0.05


def test_the_wearer_moves_the_arm_with_a_small_torque():
    """A 1 N.m wearer torque on the elbow. With friction and gravity compensated it moves the
    elbow; what the wearer still feels is the rotors' reflected inertia, which the torque loop
    reduces to about B / (1 + k_tau): the elbow turns by between that inertia's prediction and
    half of it, far less than a free forearm would (tau / M). Without friction compensation
    Table II's 6.1 N.m Coulomb level stops it."""
    m = SeaArmModel(SeaArmParams())
    q0 = np.array([0.3, 0.5, 0.8])
    push = lambda t: np.array([0.0, 0.0, 1.0])
    out, _ = closed_loop(TransparentController(), push, 0.3)
    moved = out[-1, 2] - q0[2]
    free = 0.5 * np.linalg.solve(m.M(q0), [0.0, 0.0, 1.0])[2] * 0.3 ** 2
    reflected = np.diag(m.B) / (1 + 2.0)
    loaded = 0.5 * np.linalg.solve(m.M(q0) + reflected, [0.0, 0.0, 1.0])[2] * 0.3 ** 2
    assert 0.5 * loaded < moved < 1.1 * loaded < free
    stuck, _ = closed_loop(TransparentController({"friction": False}), push, 0.3)
    assert abs(stuck[-1, 2] - q0[2]) < 0.1 * moved


def test_parameters_are_checked():
    with pytest.raises(ValidationError, match="K_v"):
        TransparentController({"K_v": -1.0})
    with pytest.raises(ValueError, match="psi"):
        TransparentController({"psi": [1.0, 2.0]})
    with pytest.raises(ValidationError, match="model_params"):
        TransparentController({"model_params": {"sea_stiffness_nm_per_rad[1]": 0.0}})
    assert [s.size for s in TransparentController.ports(
        TransparentController.Params(model_params={"active_joints": 12345}))] == [5] * 6
