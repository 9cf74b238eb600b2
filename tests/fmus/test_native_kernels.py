"""The C that the native plant FMUs contain, pinned to the Python references: the kernels
translated by fmus/kernel_c.py are compiled as in the FMU and called through ctypes at random
states; the oracle is the literal reference (WristModel with backend "python", SeaArmModel's
numpy methods) and, for the SEA arm's plant law, the law of plant/sea_arm/exudyn_model.py
written out here in numpy."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

from fmus import native_build
from plant.sea_arm import dynamics as arm_dyn
from plant.sea_arm import native as arm_native
from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParams
from plant.wrist import dynamics as wrist_dyn
from plant.wrist import native as wrist_native
from plant.wrist.reduced import WristModel

F8P = np.ctypeslib.ndpointer(np.float64, flags="C")
I8P = np.ctypeslib.ndpointer(np.int64, flags="C")


def bind(lib: ctypes.CDLL, prefix: str, table: dict[str, tuple]) -> dict[str, object]:
    """The entry points of a kernels library with their ctypes signatures (from the native
    table's argument declarations)."""
    out = {}
    for name, args in table.items():
        f = getattr(lib, f"{prefix}_{name}")
        f.argtypes = [(F8P if kind == "f8" else I8P) if shape is not None else
                      (ctypes.c_double if kind == "f8" else ctypes.c_int64)
                      for _, kind, shape in args]
        f.restype = ctypes.c_int64
        out[name] = f
    return out


@pytest.fixture(scope="module")
def wrist_c(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    lib = native_build.compile_kernels("plant.wrist.native", tmp_path_factory.mktemp("wk"))
    return bind(ctypes.CDLL(str(lib)), "wrist", wrist_native.kernels())


def arm_c(folder: Path, joints: int) -> dict[str, object]:
    lib = native_build.compile_kernels("plant.sea_arm.native", folder, active_joints=joints)
    n = len(str(joints))
    return bind(ctypes.CDLL(str(lib)), "arm", arm_native.kernels(n))


# -- the wrist --------------------------------------------------------------------------------
def test_wrist_terms_in_c_equal_the_reference(wrist_c):
    """M, C, h and J_ue (Eq. (1)-(2)) at random states inside and beyond the range of motion
    (so the stops act) against the pure-Python closed forms, 1e-12 relative."""
    ref = WristModel(backend="python")
    cs = wrist_native.consts()
    rng = np.random.default_rng(11)
    out = np.empty(14)
    for _ in range(300):
        q = rng.uniform([-0.7, -1.4], [0.5, 1.6])
        qd = rng.uniform(-4.0, 4.0, 2)
        assert wrist_c["terms"](cs, *q, *qd, out) == 0
        expected = np.concatenate([ref.M(q).ravel(), ref.C(q, qd).ravel(), ref.h(q, qd),
                                   ref.J_ue(q).ravel()])
        np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-14)


def test_wrist_actuator_angles_and_one_rk4_step_in_c(wrist_c):
    """theta = crank_angles(q), thetad = J_ue qd; one RK4 sub-step equals the classical RK4
    formula applied to WristModel.forward_dynamics (reference), 1e-12."""
    ref = WristModel(backend="python")
    cs = wrist_native.consts()
    rng = np.random.default_rng(12)
    out = np.empty(4)
    for _ in range(100):
        q, qd = rng.uniform([-0.4, -1.0], [0.3, 1.2]), rng.uniform(-3.0, 3.0, 2)
        assert wrist_c["actuators"](cs, *q, *qd, out) == 0
        np.testing.assert_allclose(out[:2], ref.crank_angles(q), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(out[2:], ref.J_ue(q) @ qd, rtol=1e-12, atol=1e-14)
        tq, te, h = rng.normal(0, 0.3, 2), rng.normal(0, 0.5, 2), 1e-3

        def f(x, tq=tq, te=te):
            return np.concatenate([x[2:], ref.forward_dynamics(x[:2], x[2:], tq, te)])

        x0 = np.concatenate([q, qd])
        k1 = f(x0)
        k2 = f(x0 + h / 2 * k1)
        k3 = f(x0 + h / 2 * k2)
        k4 = f(x0 + h * k3)
        expected = x0 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x = x0.copy()
        assert wrist_c["advance"](cs, x, *tq, *te, h, 1) == 0
        np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-15)


def test_wrist_c_and_numba_agree_over_many_steps(wrist_c):
    """The FMU's integrator (C) and the same kernel under numba (NativeWrist) stay within
    1e-12 over 2000 steps of a varying torque history: one description, two compilers."""
    cs = wrist_native.consts()
    x_c, x_nb = np.array([0.05, 0.2, 0.0, 0.0]), np.array([0.05, 0.2, 0.0, 0.0])
    for k in range(2000):
        t = 1e-3 * k
        args = (0.05 * np.sin(3 * t), 0.1 * np.cos(2 * t), 0.2 * np.sin(5 * t), -0.1)
        assert wrist_c["advance"](cs, x_c, *args, 1e-3, 1) == 0
        assert wrist_dyn.advance(cs, x_nb, *args, 1e-3, 1) == 0
    np.testing.assert_allclose(x_c, x_nb, rtol=1e-12, atol=1e-14)
    assert abs(x_c[1] - 0.2) > 0.05                        # it moved


def test_wrist_loop_that_cannot_close_is_reported(wrist_c):
    out = np.empty(4)
    assert wrist_c["actuators"](wrist_native.consts(), 2.5, 0.0, 0.0, 0.0, out) in (1, 2)


# -- the SEA arm -----------------------------------------------------------------------------
def plant_law(p: SeaArmParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """f of plant/sea_arm/exudyn_model.py per active joint (the link feels -f): Table II
    friction under the odd reading, zero where it would push along the motion, plus stops."""
    a, b, c = (np.array(p.per_active(n)) for n in (
        "friction_coulomb_nm", "friction_viscous_nms_per_rad", "friction_quadratic_nms2_per_rad2"))
    lo, hi = np.array(p.per_active("stop_lower_rad")), np.array(p.per_active("stop_upper_rad"))
    v_s, ks, ds = (p.friction_sign_velocity_rad_s, p.stop_stiffness_nm_per_rad,
                   p.stop_damping_nms_per_rad)
    f = a * np.tanh(qd / v_s) + b * qd + c * qd * np.abs(qd)
    f = np.where(f * qd < 0.0, 0.0, f)
    f += np.where(q > hi, ks * (q - hi) + ds * qd, 0.0) + np.where(q < lo, ks * (q - lo)
                                                                     + ds * qd, 0.0)
    return f


def plant_derivative(p: SeaArmParams, x: np.ndarray, u: np.ndarray, tau: np.ndarray
                     ) -> np.ndarray:
    """Eq. (1)-(2) of paper B with the plant law, in numpy from SeaArmModel's reference."""
    m, n = SeaArmModel(p), p.n
    q, qd, th, thd = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
    ds = np.array(p.per_active("sea_damping_nms_per_rad"))
    spring = m.K * (th - q) + ds * (thd - qd)
    qdd = np.linalg.solve(m.M(q), spring - plant_law(p, q, qd) + tau - m.C(q, qd) @ qd - m.g(q))
    return np.concatenate([qd, qdd, thd, (u - spring) / m.B])


@pytest.mark.parametrize("joints", [124, 12345, 4])
def test_sea_arm_terms_and_derivative_in_c_equal_the_reference(joints, tmp_path):
    """M, tau - C qd - g and the whole state derivative at random states (friction sticking
    and sliding, stops hit) against the numpy reference, 1e-12 relative."""
    p = SeaArmParams(active_joints=joints)
    n, c = p.n, arm_c(tmp_path, joints)
    ref = SeaArmModel(p)
    chain, jp = arm_native.chain_arrays(p), arm_native.joint_table(p)
    law = (p.friction_sign_velocity_rad_s, p.stop_stiffness_nm_per_rad,
           p.stop_damping_nms_per_rad)
    work = arm_dyn.scratch(n)
    rng = np.random.default_rng(joints)
    for k in range(60):
        q = rng.uniform(-1.0, 2.8, n)
        qd = rng.uniform(-3.0, 3.0, n) * (1e-3 if k % 3 == 0 else 1.0)
        x = np.concatenate([q, qd, q + rng.normal(0, 0.01, n), rng.normal(0, 1, n)])
        tau, u = rng.normal(0, 2, n), rng.normal(0, 5, n)
        M, nl = np.empty((n, n)), np.empty(n)
        c["smooth_terms"](*chain, x, tau, M, nl, work)
        np.testing.assert_allclose(M, ref.M(q), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(nl, tau - ref.C(q, qd) @ qd - ref.g(q), rtol=1e-12,
                                   atol=1e-12)
        xdot = np.empty(4 * n)
        assert c["derivative"](*chain, jp, *law, x, u, tau, xdot, work) == 0
        np.testing.assert_allclose(xdot, plant_derivative(p, x, u, tau), rtol=1e-11, atol=1e-9)


def test_sea_arm_c_and_numba_integrators_agree(tmp_path):
    """The SDIRK integrator (Newton, backtracking, splitting) in C and under numba stay within
    1e-12 over 500 steps at 1 ms with a white-noise wearer torque."""
    p = SeaArmParams()
    n, c = p.n, arm_c(tmp_path, 124)
    twin = arm_native.NativeSeaArm(p)
    x = twin.x.copy()
    rng = np.random.default_rng(4)
    for k in range(500):
        t = 1e-3 * k
        u = np.array([6 * np.sin(2 * t), 8 * np.sin(3 * t) + 2, 3 * np.sin(1.5 * t)])
        tau = 0.5 * rng.standard_normal(n)
        twin.step([*u, *tau, 0, 0, 0], 1e-3)
        assert c["advance"](*twin.chain, twin.jp, *twin.law, x, u, tau, 1e-3, 2, 1e-10, 2,
                            twin.work) == 0
    np.testing.assert_allclose(x, twin.x, rtol=1e-12, atol=1e-13)
    assert np.abs(x[:n]).max() > 0.05                      # the arm moved
