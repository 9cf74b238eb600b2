"""The reduced wrist model (plant.wrist.reduced) against the Exudyn model, finite differences and
its own defining identities."""

from __future__ import annotations

import math

import numpy as np
import pytest
import wrist_probes as probes
from scipy.integrate import solve_ivp

from plant import wrist as w
from plant.model import RigidBodyModel
from plant.wrist import WristModel

#: a non-zero axis offset exercises every term of the hand's Jacobian
P = w.WristParams(axis_offset_m=0.006)


def random_configurations(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(P.rom_rud_min_rad, P.rom_rud_max_rad, n),
                            rng.uniform(P.rom_fe_min_rad, P.rom_fe_max_rad, n)])


def exudyn_projection(stepper: w.WristStepper) -> tuple[np.ndarray, np.ndarray]:
    """Exudyn's mass matrix projected onto q, and Exudyn's d theta / d q.

    Exudyn works in c = (q_FE, q_RUD, theta_1, theta_2) with two loop constraints g(c) = 0.
    Admissible velocities satisfy G cdot = 0 with G = dg/dc (from Exudyn). Writing
    cdot = T qd, T = [[0, 1], [1, 0], -G_theta^-1 G_q] (the null space of G parametrised by
    qd = (RUD, FE)), the kinetic energy is 1/2 cdot^T M_c cdot = 1/2 qd^T (T^T M_c T) qd, so the
    reduced mass matrix must equal T^T M_c T.
    """
    m_c, g = probes.mass_matrix(stepper), probes.constraint_jacobian(stepper)
    g_q = g[:, [1, 0]]                       # columns reordered to (RUD, FE)
    dtheta_dq = -np.linalg.solve(g[:, 2:], g_q)
    t = np.zeros((4, 2))
    t[0, 1] = t[1, 0] = 1.0
    t[2:] = dtheta_dq
    return t.T @ m_c @ t, dtheta_dq


def test_implements_the_rigid_body_protocol():
    m = WristModel()
    assert isinstance(m, RigidBodyModel)
    assert (m.n_q, m.n_u, m.n_p) == (2, 2, len(m.parameter_names()))


def test_mass_matrix_and_actuator_jacobian_match_exudyn():
    model = WristModel(P)
    for q in random_configurations(12, seed=1):
        with w.WristStepper(P, q) as s:
            m_exudyn, j_exudyn = exudyn_projection(s)
        m_reduced = model.M(q)
        assert np.max(np.abs(m_reduced - m_exudyn)) <= 1e-6 * np.max(np.abs(m_exudyn)), q
        np.testing.assert_allclose(model.J_ue(q), j_exudyn, rtol=1e-9, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(m_reduced) > 0)


def test_crank_angles_match_exudyn_assembly_and_jacobian_matches_differences():
    model = WristModel(P)
    eps = 1e-6
    for q in random_configurations(6, seed=2):
        with w.WristStepper(P, q) as s:
            theta_exudyn = s.state()[2]
        np.testing.assert_allclose(model.crank_angles(q), theta_exudyn, atol=1e-14)
        fd = np.column_stack([(model.crank_angles(q + d) - model.crank_angles(q - d)) / (2 * eps)
                              for d in (np.array([eps, 0.0]), np.array([0.0, eps]))])
        np.testing.assert_allclose(model.J_ue(q), fd, rtol=0, atol=1e-8)


def test_mass_derivative_and_christoffel_properties():
    model = WristModel(P)
    rng = np.random.default_rng(3)
    eps = 1e-6
    for q in random_configurations(6, seed=4):
        dm = model.dM(q)
        for k in range(2):
            d = np.zeros(2)
            d[k] = eps
            fd = (model.M(q + d) - model.M(q - d)) / (2 * eps)
            np.testing.assert_allclose(dm[:, :, k], fd, rtol=0, atol=1e-10)
        qd = rng.normal(size=2)
        c = model.C(q, qd)
        mdot = dm @ qd
        np.testing.assert_allclose(mdot - 2 * c, -(mdot - 2 * c).T, atol=1e-15)   # skew
        # Lagrange: C qd = Mdot qd - 1/2 d/dq (qd^T M qd), by finite differences of M
        grad = np.array([(qd @ model.M(q + d) @ qd - qd @ model.M(q - d) @ qd) / (2 * eps)
                         for d in (np.array([eps, 0.0]), np.array([0.0, eps]))])
        np.testing.assert_allclose(c @ qd, mdot @ qd - 0.5 * grad, rtol=0, atol=1e-10)


def test_gravity_is_the_gradient_of_exudyn_potential():
    """dV/dq with V = -sum m g . p_CoM, the CoM positions taken from Exudyn's markers."""
    model = WristModel(P)
    eps = 1e-6

    def potential(q: np.ndarray) -> float:
        with w.WristStepper(P, q) as s:
            return -sum(m * float(P.gravity @ x)
                        for m, x in zip(s.system.link_masses, probes.com_positions(s)))

    for q in random_configurations(4, seed=5):
        fd = np.array([(potential(q + d) - potential(q - d)) / (2 * eps)
                       for d in (np.array([eps, 0.0]), np.array([0.0, eps]))])
        np.testing.assert_allclose(model.gravity(q), fd, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(model.potential_energy(q) - 0.5 * q @ P.stiffness @ q,
                                   potential(q), rtol=1e-12, atol=1e-12)


def test_regressor_reproduces_the_model():
    model = WristModel(P)
    rng = np.random.default_rng(6)
    p = model.parameters()
    for q in np.vstack([random_configurations(10, seed=7), [[0.4, 1.5], [-0.6, -1.3]]]):
        qd, zeta, zeta_d = rng.normal(size=(3, 2))
        lhs = model.regressor(q, qd, zeta, zeta_d).T @ p
        rhs = model.M(q) @ zeta_d + model.C(q, qd) @ zeta + model.h(q, qd)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-14)


def test_regressor_is_linear_in_the_parameters():
    """J_p depends on the geometry only: the regressor of one model times the parameters of a
    model with other masses, inertias, stiffness and damping gives that model's dynamics."""
    a = WristModel(P)
    b = WristModel(P.replace(hand_mass_kg=0.6, hand_com_m=0.06, hand_inertia_yy_kgm2=1.2e-3,
                             crank_mass_kg=0.05, rotor_inertia_kgm2=2e-5, coupler_mass_kg=0.03,
                             hand_cuff_mass_kg=0.1, stiffness_rud_nm_per_rad=3.0,
                             stiffness_coupling_nm_per_rad=-0.3, damping_fe_nms_per_rad=0.1,
                             damping_coupling_nms_per_rad=0.01, stop_stiffness_nm_per_rad=7.0))
    assert np.max(np.abs(a.parameters() - b.parameters())) > 0.1
    rng = np.random.default_rng(8)
    for q in random_configurations(8, seed=9) * 1.15:     # also inside the stops
        qd, zeta, zeta_d = rng.normal(size=(3, 2))
        lhs = a.regressor(q, qd, zeta, zeta_d).T @ b.parameters()
        rhs = b.M(q) @ zeta_d + b.C(q, qd) @ zeta + b.h(q, qd)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-14)


def test_static_equilibrium_matches_exudyn():
    """Constant torques, damped motion: Exudyn settles where the reduced h balances them."""
    from scipy.optimize import fsolve

    model = WristModel(P)
    tau_q, tau_e = np.array([0.05, -0.1]), np.array([0.2, -0.15])
    with w.WristStepper(P, (0.0, 0.0), settings=w.StepperSettings(max_step_s=5e-3)) as s:
        s.set_torques(tau_q, tau_e)
        s.advance_to(20.0)
        q_exudyn, qd_exudyn, _, _ = s.state()
    assert np.max(np.abs(qd_exudyn)) < 1e-8
    q_eq = fsolve(lambda q: model.h(q, np.zeros(2)) - tau_q - model.J_ue(q).T @ tau_e,
                  np.zeros(2), xtol=1e-13)
    np.testing.assert_allclose(q_exudyn, q_eq, atol=1e-8)
    np.testing.assert_allclose(model.equilibrium(tau_q, tau_e), q_eq, atol=1e-10)


def test_equilibrium_start_is_at_rest():
    """Started at WristModel.equilibrium() (gravity, no torque), the Exudyn wrist stays put."""
    q_eq = WristModel(P).equilibrium()
    assert q_eq[1] > 0.1                      # gravity flexes the pronated wrist
    with w.WristStepper(P, q_eq) as s:
        for _ in range(200):
            s.step(1e-3)
        q, qd, _, _ = s.state()
    np.testing.assert_allclose(q, q_eq, atol=1e-9)
    assert np.max(np.abs(qd)) < 1e-8


def torques(k: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """A torque history that moves the wrist widely but stays inside the range of motion."""
    t = k * h
    return (np.array([0.06 * math.sin(2.1 * t) + 0.15, 0.1 * math.cos(3.3 * t)]),
            np.array([0.3 * math.sin(5 * t + 0.3) + 0.05, 0.3 * math.sin(4.1 * t) - 0.1]))


def test_same_torque_history_gives_the_same_trajectory():
    """2 s of zero-order-hold torques at 1 ms: Exudyn (0.1 ms internal steps, restarts at
    every input change) against the reduced model integrated by a tight DOP853, interval by
    interval. Both solve the same initial value problems; they agree within 1e-6 rad."""
    model = WristModel(P)
    h, n = 1e-3, 2000
    x = np.array([0.05, 0.3, -0.1, 0.5])
    settings = w.StepperSettings(max_step_s=1e-4, newton_rel_tol=1e-10, newton_abs_tol=1e-12)
    worst_q = worst_qd = 0.0
    with w.WristStepper(P, x[:2], x[2:], settings) as s:
        for k in range(n):
            tau_q, tau_e = torques(k, h)
            s.set_torques(tau_q, tau_e)
            s.step(h)

            def rhs(t, y, tau_q=tau_q, tau_e=tau_e):
                return np.concatenate([y[2:], model.forward_dynamics(y[:2], y[2:], tau_q, tau_e)])

            x = solve_ivp(rhs, (k * h, (k + 1) * h), x, method="DOP853", rtol=1e-12,
                          atol=1e-13).y[:, -1]
            q, qd, _, _ = s.state()
            worst_q = max(worst_q, float(np.max(np.abs(q - x[:2]))))
            worst_qd = max(worst_qd, float(np.max(np.abs(qd - x[2:]))))
            assert np.all(x[:2] > P.rom_lower) and np.all(x[:2] < P.rom_upper)
    assert worst_q < 1e-6
    assert worst_qd < 1e-4


def test_bad_configuration_is_named():
    with pytest.raises(ValueError, match=r"loop \d cannot close at q_RUD = 1.5 rad"):
        WristModel().M(np.array([1.5, 0.0]))


def test_overrides_build_the_parameters():
    m = WristModel(hand_mass_kg=0.5)
    assert m.params.hand_mass_kg == 0.5
    with pytest.raises(w.WristParameterError, match="unknown parameter"):
        WristModel(hand_mas=0.5)
