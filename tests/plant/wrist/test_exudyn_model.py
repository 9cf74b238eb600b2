"""Physical laws the Exudyn wrist (plant.wrist.exudyn_model, stepped by plant.wrist.stepper)
must obey: energy conservation and the range-of-motion stops."""

from __future__ import annotations

import numpy as np
import pytest
import wrist_probes as probes

from plant import wrist as w
from plant.wrist import WristModel


def exudyn_energy(s: w.WristStepper, p: w.WristParams) -> tuple[float, float]:
    """Total and kinetic energy from Exudyn's own quantities: 1/2 cdot^T M_c cdot with its mass
    matrix, gravity from the CoM markers, and the joint springs 1/2 q^T K q."""
    c, cd = s.coordinates()
    kinetic = 0.5 * float(cd @ probes.mass_matrix(s) @ cd)
    gravity = -sum(m * float(p.gravity @ x) for m, x in zip(s.system.link_masses,
                                                             probes.com_positions(s)))
    q = c[[1, 0]]
    return kinetic + gravity + 0.5 * float(q @ p.stiffness @ q), kinetic


def test_energy_is_conserved_without_damping_and_stops():
    """Free motion for 2 s with gravity and springs, damping and stops off. The energy error of
    generalized-alpha is second order in the step and bounded; at 0.1 ms internal steps it stays
    below 1e-6 of the motion's kinetic energy scale over the whole run."""
    p = w.WristParams(axis_offset_m=0.004, damping_rud_nms_per_rad=0.0,
                      damping_fe_nms_per_rad=0.0, stop_stiffness_nm_per_rad=0.0,
                      stop_damping_nms_per_rad=0.0)
    settings = w.StepperSettings(max_step_s=1e-4, newton_rel_tol=1e-10, newton_abs_tol=1e-12)
    with w.WristStepper(p, (0.1, 0.4), (1.0, -2.0), settings) as s:
        e0, k0 = exudyn_energy(s, p)
        energies, kinetic = [e0], [k0]
        for _ in range(200):
            s.step(0.01)
            e, k = exudyn_energy(s, p)
            energies.append(e)
            kinetic.append(k)
    energies = np.array(energies)
    scale = max(kinetic)
    assert min(kinetic) < 0.2 * scale            # it really oscillated, exchanging energy
    assert np.max(np.abs(energies - e0)) < 1e-6 * scale
    # the reduced model gives the same energy from q, qd (Exudyn satisfies the loop constraints
    # on velocity level only to O(h^2) with index-3 constraints, hence the tolerance)
    model = WristModel(p)
    q, qd, _, _ = s.state()
    assert model.energy(q, qd) == pytest.approx(energies[-1], rel=1e-6)


@pytest.mark.parametrize("direction, axis, limit", [
    ((1.0, 1.0), 1, "rom_fe_max_rad"),      # both motors forward: flexion
    ((-1.0, -1.0), 1, "rom_fe_min_rad"),    # both backward: extension
    ((-1.0, 1.0), 0, "rom_rud_max_rad"),    # differential: radial deviation
    ((1.0, -1.0), 0, "rom_rud_min_rad"),    # ulnar deviation
])
def test_stops_hold_under_the_largest_actuator_torque(direction, axis, limit):
    """Full actuator torque into a stop: the wrist settles just beyond the limit, where the
    soft stop balances the torque (static equilibrium of the reduced model), and the linkage
    stays assembled."""
    p = w.WristParams()
    tau_e = p.torque_limit_nm * np.array(direction)
    model = WristModel(p)
    with w.WristStepper(p) as s:
        worst_closure = 0.0
        s.set_torques((0.0, 0.0), 3.0 * tau_e)      # beyond the limit: the plant clips it
        for _ in range(3000):
            s.step(1e-3)
            worst_closure = max(worst_closure, s.constraint_error())
        q, qd, _, _ = s.state()
    bound = getattr(p, limit)
    beyond = q[axis] - bound
    assert np.sign(beyond) == np.sign(bound)         # it reached the stop
    # the stop holds it a few degrees beyond the limit (20 N.m/rad against up to ~2.6 N.m)
    assert abs(beyond) < 8.0 * np.pi / 180.0
    assert np.max(np.abs(qd)) < 1e-4                 # at rest
    # static balance of the reduced model at Exudyn's final state: stop, springs and gravity
    # carry the actuator torque (several equilibria exist; this checks the one reached)
    residual = model.h(q, qd) - model.J_ue(q).T @ tau_e
    assert np.max(np.abs(residual)) < 1e-5
    assert worst_closure < 1e-9
