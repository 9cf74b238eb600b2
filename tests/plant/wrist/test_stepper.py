"""The Exudyn wrist stepped from outside (plant.wrist.stepper.WristStepper)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import wrist_probes as probes

from plant import wrist as w
from plant.wrist.exudyn_model import build_exudyn, import_exudyn
from plant.wrist.stepper import simulation_settings

H = 1e-3


def torque_history(k: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """Generalized (RUD, FE) and actuator torques held over step k (a smooth, rich history)."""
    t = k * H
    tau_q = (0.15 * math.sin(2.1 * t), 0.1 * math.cos(3.3 * t))
    tau_e = (0.4 * math.sin(5.0 * t + 0.3), 0.3 * math.sin(1.7 * t) - 0.1)
    return tau_q, tau_e


def staggered_history(k: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """Inputs that change at different rates, as in a co-simulation: the generalized torque
    every step, actuator 1 every 4 steps (a 250 Hz controller), actuator 2 never."""
    t, t4 = k * H, 4 * (k // 4) * H
    return ((0.15 * math.sin(2.1 * t), 0.1 * math.cos(3.3 * t)),
            (0.4 * math.sin(5.0 * t4 + 0.3), -0.1))


def run_stepper(stepper: w.WristStepper, n: int, history=torque_history) -> np.ndarray:
    out = np.empty((n, 4))
    for k in range(n):
        tau_q, tau_e = history(k)
        stepper.set_torques(tau_q, tau_e)
        stepper.step(H)
        out[k] = stepper.coordinates()[0]
    return out


@pytest.mark.parametrize("history", [torque_history, staggered_history])
def test_stepped_equals_uninterrupted_solve_dynamic(history):
    p = w.WristParams(axis_offset_m=0.004)
    q0, qd0 = (0.1, 0.3), (-0.2, 0.5)
    n = 2000
    # tight Newton tolerances: with loose ones a round-off difference in t can flip Newton's
    # stopping decision at some step, which then shows as a difference of the tolerance's size
    settings = w.StepperSettings(restart_on_input_change=False, newton_rel_tol=1e-10,
                                 newton_abs_tol=1e-12)
    with w.WristStepper(p, q0, qd0, settings) as stepper:
        stepped = run_stepper(stepper, n, history)

    # the same system, one SolveDynamic over 2 s; a pre-step function sets the same torques
    system = build_exudyn(p, q0, qd0)
    log: list[np.ndarray] = []

    def pre_step(mbs, t):
        k = round(t / H) - 1          # Exudyn calls it with the end time of the step
        if k > 0:
            log.append(mbs.systemData.GetODE2Coordinates())
        probes.apply_torques(system, *history(k))   # every input, every step
        return True

    probes.apply_torques(system, *history(0))
    system.mbs.SetPreStepUserFunction(pre_step)
    assert system.mbs.SolveDynamic(simulation_settings(settings, n * H, n))
    log.append(system.mbs.systemData.GetODE2Coordinates())
    uninterrupted = np.array(log)

    assert uninterrupted.shape == stepped.shape
    # Exudyn's uninterrupted run accumulates t += h while the stepper lands exactly on every
    # communication point, so the two differ by round-off only
    assert np.max(np.abs(stepped - uninterrupted)) < 1e-12
    assert np.max(np.abs(stepped[-1] - stepped[0])) > 0.05   # it moved


def test_full_restarts_equal_one_solve_dynamic_per_input_change():
    """With full restarts each communication step is a new initial value problem: the same as
    a fresh SolveDynamic from the state reached, with consistent accelerations."""
    p = w.WristParams()
    q, qd = np.array([0.1, 0.3]), np.array([-0.2, 0.5])
    with w.WristStepper(p, q, qd, w.StepperSettings(full_restart=True)) as stepper:
        stepped = run_stepper(stepper, 5)
        settings = stepper.settings
    state = None
    for k in range(5):
        system = build_exudyn(p, q, qd)
        if state is not None:   # also carry the stop and algebraic data across the restart
            initial = import_exudyn().ConfigurationType.Initial
            system.mbs.systemData.SetSystemState(state, initial)
        probes.apply_torques(system, *torque_history(k))
        ss = simulation_settings(settings, H, 1)
        assert system.mbs.SolveDynamic(ss)
        state = system.mbs.systemData.GetSystemState()
        c, cd = state[0], state[1]
        q, qd = c[[1, 0]], cd[[1, 0]]
        np.testing.assert_allclose(c, stepped[k], rtol=0, atol=1e-14)


def test_long_communication_step_is_split_into_internal_steps():
    p = w.WristParams()
    # tight Newton tolerances, as in the SolveDynamic test: with the default ones a round-off
    # difference in the internal step can flip Newton's stopping decision at some step
    tight = w.StepperSettings(newton_rel_tol=1e-10, newton_abs_tol=1e-12)
    with (w.WristStepper(p, (0.05, -0.2), settings=tight) as one_ms,
          w.WristStepper(p, (0.05, -0.2), settings=tight) as three_ms):
        for k in range(300):
            tau_q, tau_e = torque_history(3 * (k // 3))   # held over 3 ms
            one_ms.set_torques(tau_q, tau_e)
            one_ms.step(H)
            if k % 3 == 2:
                three_ms.set_torques(tau_q, tau_e)
                three_ms.step(3 * H)
        assert three_ms.time == pytest.approx(0.3, abs=1e-15)
        np.testing.assert_allclose(three_ms.coordinates()[0], one_ms.coordinates()[0],
                                   rtol=0, atol=1e-12)


def test_any_step_size_lands_on_the_communication_points():
    with w.WristStepper(w.WristParams(), (0.0, 0.2)) as s:
        for h in (0.7e-3, 2.3e-3, 1e-4):
            for _ in range(7):
                s.step(h)
        t_expected = 7 * (0.7e-3 + 2.3e-3 + 1e-4)
        assert s.time == pytest.approx(t_expected, abs=1e-14)
        assert s._it.currentTime == pytest.approx(t_expected, abs=1e-14)
        s.advance_to(0.05)
        assert s.time == 0.05
        assert np.all(np.isfinite(s.coordinates()[0]))


def test_loop_closure_below_1e9_under_large_motion():
    p = w.WristParams()
    lim = p.torque_limit_nm
    worst_exudyn = worst_geometry = 0.0
    with w.WristStepper(p, (0.0, 0.0)) as s:
        for k in range(2000):
            t = k * H
            # full actuator torque, alternating, drives the wrist through its range and stops
            s.set_inputs([lim * math.copysign(1, math.sin(3 * t)),
                          lim * math.copysign(1, math.sin(2 * t + 1)), 0.0, 0.0, 0.0, 0.0,
                          0.0, 0.0])
            s.step(H)
            q, _, theta, _ = s.state()
            worst_exudyn = max(worst_exudyn, s.constraint_error())
            # independent check with the closed-form geometry of the mechanism
            worst_geometry = max(worst_geometry,
                                 float(np.max(np.abs(probes.loop_closure_residual(p, q, theta)))))
    assert worst_exudyn < 1e-9
    assert worst_geometry < 1e-9


def test_torque_limit_clips_actuator_torques():
    p = w.WristParams(torque_limit_nm=0.5)
    with w.WristStepper(p) as s:
        s.set_inputs([3.0, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        np.testing.assert_array_equal(s.applied_tau_exo, [0.5, -0.2])


def test_first_inputs_give_consistent_initial_accelerations():
    """A constant torque applied from t = 0 must give the same result whether it was set
    before or after the stepper was built (the solver re-initialises before the first step)."""
    p = w.WristParams()
    with w.WristStepper(p) as a, w.WristStepper(p) as b:
        b.set_torques((0.0, 0.0), (0.3, 0.3))
        b._push_inputs()          # as if the torque had been there at initialisation
        b._initialize()
        for s in (a, b):
            s.set_torques((0.0, 0.0), (0.3, 0.3))
            for _ in range(50):
                s.step(H)
        np.testing.assert_array_equal(a.coordinates()[0], b.coordinates()[0])


@pytest.mark.parametrize("bad", [[1.0], [0.0] * 9, [0.0] * 6 + [np.nan, 0.0],
                                 [math.inf] + [0.0] * 7])
def test_bad_inputs_are_named(bad):
    with w.WristStepper() as s, pytest.raises(w.WristParameterError,
                                              match=r"set_inputs needs 8 finite numbers "
                                                    r"\(tau_exo\[1..2\], tau_human"):
        s.set_inputs(bad)


def test_flat_inputs_are_summed_into_the_generalized_torque():
    """set_inputs (the FMU's order) equals set_torques with human + tremor + disturbance."""
    u = [0.3, -0.2, 0.05, -0.03, 0.01, 0.02, -0.004, 0.006]
    with w.WristStepper() as a, w.WristStepper() as b:
        a.set_inputs(u)
        b.set_torques((0.05 + 0.01 - 0.004, -0.03 + 0.02 + 0.006), (0.3, -0.2))
        for s in (a, b):
            for _ in range(20):
                s.step(H)
        np.testing.assert_allclose(a.outputs(), b.outputs(), rtol=0, atol=1e-15)
        assert a.outputs()[:4] == [*a.state()[0], *a.state()[1]]


def test_bad_steps_are_refused():
    with w.WristStepper() as s:
        with pytest.raises(w.WristSolverError, match="step size must be > 0"):
            s.step(0.0)
        s.step(H)
        with pytest.raises(w.WristSolverError, match="end must be later"):
            s.advance_to(0.5 * H)
    with pytest.raises(w.WristSolverError, match="closed"):
        s.step(H)


def test_bad_initial_state_is_named():
    with pytest.raises(w.WristParameterError, match="q0 must be 2 finite numbers"):
        w.WristStepper(q0=(0.1, 0.2, 0.3))
    with pytest.raises(w.WristParameterError, match="cannot close"):
        w.WristStepper(q0=(1.4, 0.0))


@pytest.mark.parametrize("change, match", [
    (dict(max_step_s=0.0), r"max_step_s: must be > 0"),
    (dict(spectral_radius=1.0), r"spectral_radius: must be in \[0, 1\)"),
    (dict(newton_rel_tol=-1.0), r"newton_rel_tol: must be > 0"),
    (dict(full_restart="yes"), r"full_restart: must be True or False, found 'yes'"),
])
def test_bad_settings_are_named(change, match):
    with pytest.raises(w.WristParameterError, match=match):
        w.StepperSettings(**change)
