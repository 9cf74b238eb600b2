"""How the wrist stepper starts each communication step afresh after an input jump:
plant.wrist.stepper.AccelerationJump (closed form, from the reduced model's M and psi') and
the shift of the generalized-alpha state."""

from __future__ import annotations

import math

import numpy as np
import pytest
import wrist_probes as probes
from scipy.integrate import solve_ivp

from plant import wrist as w
from plant.wrist import WristModel
from plant.wrist.geometry import crank_angles

#: a non-zero axis offset exercises every term of the hand's inertia
P = w.WristParams(axis_offset_m=0.006)
H = 1e-3


def random_states(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(P.rom_rud_min_rad, P.rom_rud_max_rad, n),
                         rng.uniform(P.rom_fe_min_rad, P.rom_fe_max_rad, n)])
    return [(qi, rng.normal(scale=2.0, size=2)) for qi in q]


def exudyn_jump(s: w.WristStepper, df: np.ndarray) -> np.ndarray:
    """delta cdd from Exudyn's own mass matrix and constraint Jacobian: the constrained system
    [[M, G^T], [G, 0]] [delta cdd, delta lambda] = [delta f, 0] (accelerations are affine in f)."""
    m, g = probes.mass_matrix(s), probes.constraint_jacobian(s)
    a = np.zeros((6, 6))
    a[:4, :4], a[:4, 4:], a[4:, :4] = m, g.T, g
    return np.linalg.solve(a, np.concatenate([df, np.zeros(2)]))[:4]


def test_acceleration_jump_matches_exudyns_constrained_system():
    jump = w.AccelerationJump(P)
    rng = np.random.default_rng(11)
    for q, qd in random_states(10, seed=10):
        with w.WristStepper(P, q, qd) as s:
            c = s.coordinates()[0]
            for _ in range(3):
                df = rng.normal(size=4)
                expected = exudyn_jump(s, df)
                np.testing.assert_allclose(jump(c.tolist(), df.tolist()), expected,
                                           rtol=1e-9, atol=1e-9 * np.max(np.abs(expected)))


def test_psi_prime_is_the_actuator_jacobian():
    """d theta_i / d q_RUD against the reduced model's J_ue (its own closed form, Eq. (2)) and
    against central differences of the loop closure."""
    jump, model, eps = w.AccelerationJump(P), WristModel(P), 1e-6
    for q, _ in random_states(12, seed=12):
        c = [q[1], q[0], *crank_angles(P, q)]
        psi = np.array(jump.psi_prime(c))
        j_ue = model.J_ue(q)
        np.testing.assert_allclose(psi, j_ue[:, 0], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(j_ue[:, 1], 1.0, rtol=1e-12)   # theta_i = psi_i + q_FE
        d = np.array([eps, 0.0])
        fd = (crank_angles(P, q + d) - crank_angles(P, q - d)) / (2 * eps)
        np.testing.assert_allclose(psi, fd, rtol=0, atol=1e-8)


def torques(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold torques that move the wrist widely inside its range of motion, with a
    tremor-like component that makes every input jump matter."""
    t = k * H
    return (np.array([0.06 * math.sin(2.1 * t) + 0.15 + 0.02 * math.sin(31 * t),
                      0.1 * math.cos(3.3 * t)]),
            np.array([0.3 * math.sin(5 * t + 0.3) + 0.05, 0.3 * math.sin(4.1 * t) - 0.1]))


def zoh_reference(n: int, x0: np.ndarray) -> np.ndarray:
    """The exact zero-order-hold solution: the reduced model, interval by interval, DOP853."""
    model, x, out = WristModel(P), np.array(x0, dtype=float), []
    for k in range(n):
        tau_q, tau_e = torques(k)

        def rhs(t, y, tau_q=tau_q, tau_e=tau_e):
            return np.concatenate([y[2:], model.forward_dynamics(y[:2], y[2:], tau_q, tau_e)])

        x = solve_ivp(rhs, (k * H, (k + 1) * H), x, method="DOP853", rtol=1e-12,
                      atol=1e-13).y[:, -1]
        out.append(x[:2].copy())
    return np.array(out)


def stepped(n: int, x0: np.ndarray, settings: w.StepperSettings) -> np.ndarray:
    out = np.empty((n, 2))
    with w.WristStepper(P, x0[:2], x0[2:], settings) as s:
        for k in range(n):
            s.set_torques(*torques(k))
            s.step(H)
            out[k] = s.state()[0]
    return out


def test_shift_is_as_accurate_as_a_full_restart():
    """1 s at 1 ms steps (internal step 1 ms) against the exact zero-order-hold solution: the
    closed-form shift is as accurate as Exudyn's full restart, and both are far better than
    integrating through the input jumps."""
    n, x0 = 1000, np.array([0.05, 0.3, -0.1, 0.5])
    ref = zoh_reference(n, x0)
    err = {name: float(np.max(np.abs(stepped(n, x0, w.StepperSettings(**kw)) - ref)))
           for name, kw in (("shift", {}), ("full", {"full_restart": True}),
                            ("through", {"restart_on_input_change": False}))}
    assert err["shift"] < 3e-5
    assert err["shift"] <= 1.1 * err["full"]
    assert err["through"] > 20 * err["shift"]


@pytest.mark.parametrize("settings", [w.StepperSettings(),
                                      w.StepperSettings(full_restart=True)])
def test_constraint_error_is_exudyns_distance_error(settings):
    """The loop-closure error read from the last Newton residual equals the connectors'
    distance error, under full actuator torque (large motion, stops)."""
    lim = P.torque_limit_nm
    with w.WristStepper(P, (0.1, 0.2), (1.0, -1.0), settings) as s:
        assert s.constraint_error() == s.constraint_error_from_outputs()   # before a step
        for k in range(300):
            s.set_torques((0.0, 0.0), (lim * math.copysign(1, math.sin(20 * k * H)), -lim))
            s.step(H)
            assert s.constraint_error() == pytest.approx(s.constraint_error_from_outputs(),
                                                         rel=1e-12, abs=1e-18)


def test_state_outlives_close():
    """After close the stepper keeps its last state and constraint error (no view into the
    finalised solver is used) and refuses to step."""
    s = w.WristStepper(P, (0.1, 0.2))
    s.set_torques((0.1, -0.1), (0.2, 0.3))
    for _ in range(5):
        s.step(H)
    c, cd = s.coordinates()
    err = s.constraint_error()
    s.close()
    np.testing.assert_array_equal(s.coordinates()[0], c)
    np.testing.assert_array_equal(s.coordinates()[1], cd)
    assert s.constraint_error() == err
    with pytest.raises(w.WristSolverError, match="closed"):
        s.step(H)


def test_spectral_radius_zero_restarts_fully():
    """With spectral radius 0 the shift has no handle (alpha_f = 0), so the stepper restarts
    fully: the same results as asking for full restarts."""
    n, x0 = 50, np.array([0.05, 0.3, -0.1, 0.5])
    a = stepped(n, x0, w.StepperSettings(spectral_radius=0.0))
    b = stepped(n, x0, w.StepperSettings(spectral_radius=0.0, full_restart=True))
    np.testing.assert_array_equal(a, b)
    assert np.all(np.isfinite(a))
