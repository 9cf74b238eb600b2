"""The SEA arm's reduced model against Exudyn and against the laws it must obey."""

from __future__ import annotations

import numpy as np
import pytest

from plant.sea_arm.chain import com_positions
from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParameterError, SeaArmParams
from plant.sea_arm.stepper import SeaArmStepper

CONFIGS = {
    "paper (J1, J2, J4)": SeaArmParams(),
    "all joints, J0 free": SeaArmParams(active_joints=(1, 2, 3, 4, 5), j0_locked=False),
    "J2, J5": SeaArmParams(active_joints=(2, 5)),
}


@pytest.mark.parametrize("name", CONFIGS)
def test_mass_matrix_equals_exudyn_at_random_configurations(name):
    """Exudyn's kinematic tree computes its mass matrix by its own recursive algorithm; the
    reduced model's composite-Jacobian M must equal it to 1e-12 relative."""
    p = CONFIGS[name]
    m = SeaArmModel(p)
    rng = np.random.default_rng(7)
    with SeaArmStepper(p) as st:
        for _ in range(5):
            q = rng.uniform(-1.2, 1.2, m.n_q)
            st.system.mbs.systemData.SetODE2Coordinates(
                [*q, *np.zeros(p.n)], st._exu.ConfigurationType.Current)
            m_exu = st.mass_matrix()[: m.n_q, : m.n_q]
            m_red = m.M(q)
            assert np.abs(m_exu - m_red).max() <= 1e-12 * np.abs(m_red).max()
            # the rotor block is B on the diagonal, uncoupled from the links
            np.testing.assert_array_equal(np.diag(st.mass_matrix()[m.n_q:, m.n_q:]), m.B)


@pytest.mark.parametrize("name", CONFIGS)
def test_coriolis_is_christoffel_and_gravity_is_the_gradient_of_the_potential(name):
    m = SeaArmModel(CONFIGS[name])
    rng = np.random.default_rng(1)
    eps = 1e-6
    for _ in range(3):
        q, qd = rng.uniform(-1, 1, m.n_q), rng.uniform(-2, 2, m.n_q)
        eye = np.eye(m.n_q)
        dm_fd = np.array([(m.M(q + eps * e) - m.M(q - eps * e)) / (2 * eps) for e in eye])
        np.testing.assert_allclose(m.dM(q), dm_fd, atol=1e-8)
        # Christoffel symbols from the finite-difference dM, written out independently
        c_fd = np.zeros((m.n_q, m.n_q))
        for i in range(m.n_q):
            for j in range(m.n_q):
                c_fd[i, j] = sum(0.5 * (dm_fd[k][i, j] + dm_fd[j][i, k] - dm_fd[i][j, k])
                                 * qd[k] for k in range(m.n_q))
        C = m.C(q, qd)
        np.testing.assert_allclose(C, c_fd, atol=1e-7)
        mdot = np.einsum("kij,k->ij", m.dM(q), qd)
        skew = mdot - 2 * C
        assert np.abs(skew + skew.T).max() < 1e-12
        grad_v = np.array([(m.potential_energy(q + eps * e) - m.potential_energy(q - eps * e))
                           / (2 * eps) for e in eye])
        g = m.g(q)
        if m.chain.j0_index is not None:
            j0 = m.chain.j0_index
            g[j0] -= m.params.j0_stiffness_nm_per_rad * q[j0] - m.j0_preload_nm
        np.testing.assert_allclose(g, grad_v, atol=1e-8)


def test_gravity_torque_of_the_hanging_and_lifted_arm():
    """Closed forms at simple poses: hanging, nothing; arm abducted 90 deg with the elbow
    straight, J1 carries every link's weight at its CoM distance (sum of m g r)."""
    p = SeaArmParams()
    m = SeaArmModel(p)
    np.testing.assert_allclose(m.g(np.zeros(3)), 0.0, atol=1e-12)
    g0 = p.gravity_mps2
    moment = (p.exo_j1_link_mass_kg * p.exo_j1_link_com_m
              + p.exo_upper_arm_link_mass_kg * p.exo_upper_arm_link_com_m
              + p.upper_arm_mass_kg * p.upper_arm_com_m
              + (p.exo_forearm_link_mass_kg + p.forearm_mass_kg) * p.upper_arm_length_m
              + p.exo_forearm_link_mass_kg * p.exo_forearm_link_com_m
              + p.forearm_mass_kg * p.forearm_com_m)
    g = m.g(np.array([np.pi / 2, 0.0, 0.0]))
    assert g[0] == pytest.approx(g0 * moment, rel=1e-12)
    # forearm horizontal (elbow at 90 deg, arm hanging): J4 holds the forearm, J2 too
    g = m.g(np.array([0.0, 0.0, np.pi / 2]))
    fore = g0 * (p.exo_forearm_link_mass_kg * p.exo_forearm_link_com_m
                 + p.forearm_mass_kg * p.forearm_com_m)
    assert g[2] == pytest.approx(fore, rel=1e-12)
    assert g[1] == pytest.approx(fore, rel=1e-12)


def test_signs_of_the_joints():
    """q1 > 0 lifts the arm laterally (+y), q2 > 0 forward (+x), q4 > 0 flexes the elbow
    forward: the forearm CoM moves anterior and up."""
    m = SeaArmModel(SeaArmParams())
    rest = com_positions(m.chain, np.zeros(3))
    assert com_positions(m.chain, np.array([0.3, 0, 0]))[-1][1] > rest[-1][1] + 0.1
    assert com_positions(m.chain, np.array([0, 0.3, 0]))[-1][0] > rest[-1][0] + 0.1
    f = com_positions(m.chain, np.array([0, 0, 0.5]))[-1]
    assert f[0] > rest[-1][0] + 0.05 and f[2] > rest[-1][2]


def test_friction_regressor_reproduces_table_ii_and_opposes_motion():
    m = SeaArmModel(SeaArmParams())
    table2 = np.array([[4.014, -1.012, 0.311], [2.251, 0.848, -1.118],
                       [6.136, -18.632, 16.428]])
    np.testing.assert_array_equal(m.psi, table2.ravel())
    for v in (-1.2, -0.4, 0.05, 0.3, 0.57, 1.0):
        qd = np.full(3, v)
        tau = m.Y(qd) @ m.psi
        np.testing.assert_allclose(tau, m.friction(qd), rtol=1e-15)
        expect = -(table2[:, 0] * np.tanh(v / 0.005) + table2[:, 1] * v
                   + table2[:, 2] * v * abs(v))
        np.testing.assert_allclose(tau, expect, rtol=1e-14)
        # J1 and J4 always oppose motion over this range (J2 changes sign at 1.85 rad/s)
        assert tau[0] * v < 0 and tau[2] * v < 0


def test_model_error_scales_the_terms():
    p = SeaArmParams()
    exact, wrong = SeaArmModel(p), SeaArmModel(p, inertia_scale=1.2, gravity_scale=0.9,
                                                  stiffness_scale=1.1, rotor_scale=0.8)
    q, qd = np.array([0.2, 0.4, 0.9]), np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(wrong.M(q), 1.2 * exact.M(q), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(wrong.C(q, qd), 1.2 * exact.C(q, qd), rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(wrong.g(q), 1.2 * 0.9 * exact.g(q), rtol=1e-13)
    np.testing.assert_allclose(wrong.K, 1.1 * exact.K)
    np.testing.assert_allclose(wrong.B, 0.8 * exact.B)


@pytest.mark.parametrize("bad, where", [
    ({"active_joints": ()}, "active_joints"),
    ({"active_joints": (1, 6)}, "active_joints"),
    ({"active_joints": (2, 1)}, "active_joints"),
    ({"sea_stiffness_nm_per_rad[2]": 0.0}, "sea_stiffness_nm_per_rad[2]"),
    ({"sea_stiffness_nm_per_rad[4]": -5.0}, "sea_stiffness_nm_per_rad[4]"),
    ({"rotor_inertia_kgm2[1]": 0.0}, "rotor_inertia_kgm2[1]"),
    ({"upper_arm_mass_kg": -1.0}, "upper_arm_mass_kg"),
    ({"stop_upper_rad[4]": -0.1}, "stop_upper_rad[4]"),
    ({"elbow_stiffness": 3.0}, "elbow_stiffness"),
    ({"friction_coulomb_nm[4]": "a lot"}, "friction_coulomb_nm[4]"),
])
def test_bad_parameters_are_named(bad, where):
    with pytest.raises(SeaArmParameterError, match=where.replace("[", r"\[").replace("]", r"\]")):
        SeaArmParams.from_mapping(bad)
