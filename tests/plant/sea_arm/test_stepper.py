"""The Exudyn SEA arm stepped from outside, against independent oracles and physical laws."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParameterError, SeaArmParams, SeaArmSolverError
from plant.sea_arm.stepper import SeaArmStepper, StepperSettings

H = 1e-3
#: no spring damping, so the fast SEA mode rings and the test is hard for the integrator
UNDAMPED = SeaArmParams(sea_damping_nms_per_rad=(0.0,) * 5)


def torque_history(n_steps: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Motor torques (smooth, 2-4 N.m) and a white-noise wearer torque (0.5 N.m), per 1 ms."""
    t = H * np.arange(n_steps)
    u = np.stack([4 * np.sin(2 * t), 4 * np.sin(3 * t), 2 * np.sin(1.5 * t)], axis=1)
    tau_e = 0.5 * np.random.default_rng(seed).standard_normal((n_steps, 3))
    return u, tau_e


def run(stepper: SeaArmStepper, u: np.ndarray, tau_e: np.ndarray) -> np.ndarray:
    out = []
    for k in range(len(u)):
        stepper.set_inputs([*u[k], *tau_e[k], 0.0, 0.0, 0.0])
        stepper.step(H)
        out.append(stepper.outputs())
    return np.array(out)


def zoh_oracle(params: SeaArmParams, u: np.ndarray, tau_e: np.ndarray, friction: bool,
               method: str, tol: float) -> np.ndarray:
    """The exact zero-order-hold solution of Eq. (1)-(2): the reduced model integrated by scipy
    over every 1 ms interval with that interval's inputs held."""
    m = SeaArmModel(params, backend="numba")
    x = np.zeros(12)
    q = []
    for k in range(len(u)):
        sol = solve_ivp(lambda t, x, uk=u[k], ek=tau_e[k]: m.rhs(t, x, uk, ek,
                                                                  friction=friction),
                        (k * H, (k + 1) * H), x, method=method, rtol=tol, atol=tol)
        x = sol.y[:, -1]
        q.append(x[:3])
    return np.array(q)


@pytest.mark.slow
def test_trajectory_equals_the_exact_zero_order_hold_solution_without_friction():
    """2 s of the torque history: within 1e-6 rad at 10 us internal steps (second order:
    at 1 ms the same history is about 3e-3 rad off, see the convergence test)."""
    u, tau_e = torque_history(2000)
    ref = zoh_oracle(UNDAMPED, u, tau_e, friction=False, method="DOP853", tol=1e-12)
    settings = StepperSettings(max_step_s=1e-5)
    with SeaArmStepper(UNDAMPED, settings=settings, friction=False, stops=False) as st:
        q = run(st, u, tau_e)[:, :3]
    assert np.abs(ref).max() > 0.5          # the arm really moves
    assert np.abs(q - ref).max() < 1e-6


def _errors(steps: tuple[float, ...], u: np.ndarray, tau_e: np.ndarray, ref: np.ndarray,
            shift: bool) -> np.ndarray:
    errors = []
    for h_max in steps:
        s = StepperSettings(max_step_s=h_max, shift_on_input_change=shift)
        with SeaArmStepper(UNDAMPED, settings=s, friction=False, stops=False) as st:
            errors.append(np.abs(run(st, u, tau_e)[:, :3] - ref).max())
    return np.array(errors)


def test_second_order_with_the_acceleration_shift_first_order_without():
    """The inputs jump every 1 ms. Shifting the carried accelerations by the exact jump makes
    the integrator second order in its internal step; integrating through the jumps leaves a
    first-order error (slopes fitted over the internal steps, pathsim style)."""
    u, tau_e = torque_history(300)
    ref = zoh_oracle(UNDAMPED, u, tau_e, friction=False, method="DOP853", tol=1e-12)
    steps = (2e-4, 1e-4, 5e-5)
    slope_shift = np.polyfit(np.log(steps), np.log(_errors(steps, u, tau_e, ref, True)), 1)[0]
    slope_through = np.polyfit(np.log(steps), np.log(_errors(steps, u, tau_e, ref, False)), 1)[0]
    assert 1.8 < slope_shift < 2.3
    assert 0.8 < slope_through < 1.3


@pytest.mark.slow
def test_with_friction_against_a_stiff_oracle():
    """Table II friction, regularized over 5 mm/s, is stiff (J4: 1227 N.m.s/rad). Against
    Radau over 0.3 s: 0.1 ms internal steps are within 5e-6 rad; the default 1 ms step,
    whose step is longer than the friction's time constant M/1227 (0.05-0.5 ms), resolves the
    sticking transients only roughly, within 1e-3 rad (analysis in plant/sea_arm/stepper.py)."""
    u, tau_e = torque_history(300)
    u = 3 * u                                # overcome the 2-6 N.m Coulomb levels
    ref = zoh_oracle(UNDAMPED, u, tau_e, friction=True, method="Radau", tol=1e-10)
    errors = {}
    for h_max in (1e-4, 1e-3):
        s = StepperSettings(max_step_s=h_max)
        with SeaArmStepper(UNDAMPED, settings=s, friction=True, stops=False) as st:
            errors[h_max] = np.abs(run(st, u, tau_e)[:, :3] - ref).max()
    assert np.abs(ref).max() > 0.05
    assert errors[1e-4] < 5e-6
    assert errors[1e-3] < 1e-3


def _energy(st: SeaArmStepper, m: SeaArmModel) -> float:
    c, cd = st.coordinates()
    q, qd, th, thd = c[:3], cd[:3], c[3:], cd[3:]
    return float(0.5 * qd @ m.M(q) @ qd + 0.5 * np.sum(m.B * thd ** 2)
                 + 0.5 * np.sum(m.K * (th - q) ** 2) + m.potential_energy(q)
                 - m.potential_energy(np.zeros(3)))


def test_energy_is_conserved_without_friction_damping_and_stops():
    """10 s of free swinging from a lifted, moving pose (about 9 J above the hanging rest):
    the total energy (links, rotors, springs, gravity) drifts by less than 1e-6 relative at
    0.1 ms internal steps with the trapezoidal rule (spectral radius 1)."""
    p = SeaArmParams(sea_damping_nms_per_rad=(0.0,) * 5)
    m = SeaArmModel(p)
    s = StepperSettings(max_step_s=1e-4, spectral_radius=1.0, newton_rel_tol=1e-12,
                        newton_abs_tol=1e-14)
    with SeaArmStepper(p, q0=[0.6, 0.9, 1.2], qd0=[0.5, -0.5, 1.0], settings=s,
                       friction=False, stops=False) as st:
        e0 = _energy(st, m)
        energies = []
        for k in range(10000):
            st.step(H)
            if k % 50 == 0:
                energies.append(_energy(st, m))
    assert e0 > 5.0
    assert np.abs(np.array(energies) - e0).max() < 1e-6 * e0


def test_sea_mode_frequency():
    """One joint (the elbow; the others locked), no gravity, friction or damping: after a
    torque pulse the spring deflection theta - q rings at sqrt(K (1/B + 1/M)) (two inertias on
    a spring), within 1 %."""
    p = SeaArmParams(active_joints=(4,), gravity_mps2=0.0, sea_damping_nms_per_rad=(0.0,) * 5)
    m = SeaArmModel(p)
    omega = np.sqrt(m.K[0] * (1.0 / m.B[0] + 1.0 / m.M(np.zeros(1))[0, 0]))
    with SeaArmStepper(p, settings=StepperSettings(max_step_s=1e-4), friction=False,
                       stops=False) as st:
        st.set_inputs([2.0, 0.0, 0.0])
        st.step(H)
        st.set_inputs([0.0, 0.0, 0.0])
        tau_o = []
        for _ in range(1000):
            st.step(H)
            tau_o.append(st.outputs()[4])
    tau_o = np.array(tau_o)
    up = np.flatnonzero((tau_o[:-1] < 0) & (tau_o[1:] >= 0))
    # sub-sample crossing times, then the mean period over all full cycles
    t_cross = (up + tau_o[up] / (tau_o[up] - tau_o[up + 1])) * H
    period = (t_cross[-1] - t_cross[0]) / (len(t_cross) - 1)
    assert 2 * np.pi / period == pytest.approx(omega, rel=0.01)
    assert 50 < omega < 300


def test_friction_torque_equals_table_ii_at_a_sweep_of_velocities():
    """Exudyn's friction connectors at set velocities give Table II's curve (odd reading:
    -(a sgn + b v + c v|v|), sgn regularized by tanh(v / 5 mm/s)), written out here; zero
    where the fit would push along the motion (J2 beyond 1.85 rad/s)."""
    import exudyn as exu

    table2 = {1: (4.014, -1.012, 0.311), 2: (2.251, 0.848, -1.118), 4: (6.136, -18.632, 16.428)}
    with SeaArmStepper(SeaArmParams(), stops=False) as st:
        mbs = st.system.mbs
        items = st.system.joint_forces
        for v in (-2.5, -1.5, -0.6, -0.05, -0.002, 0.0, 0.003, 0.1, 0.57, 1.2, 2.5):
            mbs.systemData.SetODE2Coordinates_t([v, v, v, 0.0, 0.0, 0.0],
                                                exu.ConfigurationType.Current)
            for (j, (a, b, c)), item in zip(table2.items(), items):
                force = mbs.GetObjectOutput(item, exu.OutputVariableType.Force)
                expect = a * np.tanh(v / 0.005) + b * v + c * v * abs(v)
                if expect * v < 0:       # J2's fit beyond 1.85 rad/s: no friction, not thrust
                    assert j == 2 and abs(v) > 1.85
                    expect = 0.0
                assert float(force) == pytest.approx(expect, rel=1e-12, abs=1e-12), (j, v)


def test_stops_hold_the_range_under_the_full_motor_torque():
    """The elbow driven into its upper stop (145 deg) with the full 48 N.m: the stop (2000
    N.m/rad beyond it) holds it within 2 deg of the limit."""
    p = SeaArmParams()
    with SeaArmStepper(p, q0=[0.0, 0.0, 2.4]) as st:
        peak = 0.0
        for _ in range(1500):
            st.set_inputs([0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # clipped to 48
            st.step(H)
            peak = max(peak, st.outputs()[2])
        assert st.applied_u[2] == 48.0
    assert p.stop_upper_rad[3] < peak < p.stop_upper_rad[3] + np.deg2rad(2.0)


def test_bad_settings_and_inputs_are_named():
    with pytest.raises(SeaArmParameterError, match="max_step_s"):
        StepperSettings(max_step_s=0.0)
    with pytest.raises(SeaArmParameterError, match="spectral_radius"):
        StepperSettings(spectral_radius=1.5)
    with pytest.raises(SeaArmParameterError, match="q0"):
        SeaArmStepper(SeaArmParams(), q0=[0.0, 0.1])
    with SeaArmStepper(SeaArmParams()) as st:
        with pytest.raises(SeaArmParameterError, match="expected 9 inputs"):
            st.set_inputs([0.0] * 6)
        with pytest.raises(SeaArmSolverError, match="must be later"):
            st.advance_to(0.0)
