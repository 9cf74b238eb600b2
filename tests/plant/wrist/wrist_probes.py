"""Test-only helpers for the wrist plant: Exudyn's own matrices and marker positions of a
running :class:`plant.wrist.WristStepper`, the closed-form loop-closure residual, and setting
torques on a bare Exudyn wrist (for the SolveDynamic comparisons)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from plant.wrist.exudyn_model import ExudynWrist, import_exudyn
from plant.wrist.geometry import (
    coupler_length,
    crank_pivot,
    crank_tip_local,
    hand_attach_local,
    hand_pose,
    rot_y,
)
from plant.wrist.params import WristParams
from plant.wrist.stepper import WristStepper


def mass_matrix(s: WristStepper) -> np.ndarray:
    """Exudyn's mass matrix in its coordinates c, from the running solver (this does not
    reset the state, unlike ComputeLinearizedSystem)."""
    s.solver.ComputeMassMatrix(s.system.mbs)
    return np.array(s.solver.GetSystemMassMatrix())


def constraint_jacobian(s: WristStepper) -> np.ndarray:
    """d g / d c (2, 4) of the two distance constraints, from Exudyn."""
    solver, n = s.solver, 4
    # ComputeJacobianAE only adds: clear the system Jacobian first (ODE2 part times 0)
    solver.ComputeJacobianODE2RHS(s.system.mbs, 0.0, 0.0, 0.0)
    solver.ComputeJacobianAE(s.system.mbs, 1.0, 0.0, 1.0, False)
    jac = np.array(solver.GetSystemJacobian())
    return jac[n:n + 2, :n]


def com_positions(s: WristStepper) -> np.ndarray:
    """Positions (3, 3) of the CoMs of the hand link and the two cranks, forearm axes."""
    mbs = s.system.mbs
    pos = import_exudyn().OutputVariableType.Position
    return np.array([mbs.GetMarkerOutput(m, pos) for m in s.system.com_markers])


def loop_closure_residual(p: WristParams, q: Sequence[float], theta: Sequence[float]
                          ) -> np.ndarray:
    """|C_i - B_i| - L_i for both loops, in m, from the mechanism's vector geometry."""
    rh, oh = hand_pose(p, q)
    res = np.empty(2)
    for i in range(2):
        ci = oh + rh @ hand_attach_local(p, i)
        bi = crank_pivot(p, i) + rot_y(theta[i]) @ crank_tip_local(p)
        res[i] = np.linalg.norm(ci - bi) - coupler_length(p, i)
    return res


def apply_torques(system: ExudynWrist, tau_q: Sequence[float], tau_exo: Sequence[float]) -> None:
    """Set the generalized torques (RUD, FE) and the actuator torques (crank 1, 2) of a bare
    Exudyn wrist; they act until changed (no torque limit here)."""
    mbs = system.mbs
    mbs.SetObjectParameter(system.hand_tree, "jointForceVector", [tau_q[1], tau_q[0]])
    mbs.SetObjectParameter(system.crank_trees[0], "jointForceVector", [tau_exo[0]])
    mbs.SetObjectParameter(system.crank_trees[1], "jointForceVector", [tau_exo[1]])
