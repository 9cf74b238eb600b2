"""The linearized one-joint loop of Eq. (19) with python-control (controllers/impedance_linear):
the default gains are stable over the arm's inertias, both ends of w and a holding wearer, in
continuous time and sampled at 250 Hz; the printed K_v sign is not; the linear loop is the
blocks' own arithmetic (checked against the real blocks on a linear joint)."""

from __future__ import annotations

import itertools

import control
import numpy as np
import pytest
from scipy.linalg import expm

from controllers.impedance import VariableImpedanceController, weight_range
from controllers.impedance_linear import JointLoop, continuous_loop, sampled_loop
from controllers.observer import InteractionObserver
from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParams

W_LO, W_HI = weight_range(-4.5, 10.5)


def inertia_ranges():
    """Smallest and largest M_jj of each active joint over a grid inside the stops."""
    p = SeaArmParams()
    model = SeaArmModel(p)
    lo, hi = np.array(p.per_active("stop_lower_rad")), np.array(p.per_active("stop_upper_rad"))
    grid = [np.linspace(a, b, 5) for a, b in zip(lo, hi)]
    diag = np.array([np.diag(model.M(np.array(q))) for q in itertools.product(*grid)])
    return list(zip(p.active_joints, diag.min(0), diag.max(0)))


CASES = [(j, m, w, kh) for j, lo, hi in inertia_ranges() for m in (lo, hi)
         for w in (W_LO, W_HI) for kh in (0.0, 200.0)]


@pytest.mark.parametrize("washout_hz, next_pole", [(None, -15.0), (1.0, -4.0)])
def test_default_gains_are_stable_everywhere(washout_hz, next_pole):
    rows = []
    for j, m, w, kh in CASES:
        loop = JointLoop(m=m, w=w, k_h=kh, washout_hz=washout_hz)
        p = np.sort(control.poles(continuous_loop(loop)).real)[::-1]
        rho = np.sort(np.abs(control.poles(sampled_loop(loop))))[::-1]
        rows.append((j, m, w, kh, p[0], p[1], rho[0], rho[1]))
    for j, m, w, kh, p0, p1, r0, r1 in rows:
        print(f"J{j} m={m:.3f} w={w:4.1f} k_h={kh:5.1f}: slowest Re {p0:7.3f}, next "
              f"{p1:7.2f} /s; sampled |z| {r0:.5f}, next {r1:.4f}")
    slow = np.array([r[4] for r in rows])
    # the slowest pole is the impedance's own: -K_d/C_d = -1.67 /s without a wearer, up to
    # -(K_d + k_h/w)/C_d = -2.78 /s against one (slower without the washout: the K_v term
    # then also damps the spring's extra deflection); all others are faster
    assert np.all(slow < -1.1) and np.all(slow > -(50.0 + 200.0 / W_LO) / 30.0)
    assert max(r[5] for r in rows) < next_pole
    assert max(r[6] for r in rows) < 0.996 and max(r[7] for r in rows) < 0.99


def test_printed_K_v_sign_is_unstable():
    for _j, m, w, kh in CASES:
        loop = JointLoop(m=m, w=w, k_h=kh, K_v_sign=-1.0)
        assert np.max(control.poles(continuous_loop(loop)).real) > 10.0
        assert np.max(np.abs(control.poles(sampled_loop(loop)))) > 1.0


def test_no_gain_tames_J4_table_II_slope_behind_the_spring():
    """A plant finding: Table II's J4 friction has dtau/dqd = -(b + 2 c |qd|) = +15.3 N.m.s/rad
    at 0.1 rad/s on the link side of the spring. Even compensated exactly (c_f_hat = c_f), the
    link-spring mode is unstable for every K_v, K_z tried: the motor acts through the spring."""
    m = [r for r in inertia_ranges() if r[0] == 4][0][1]
    c_f = -18.632 + 2 * 16.428 * 0.1
    worst = min(np.max(control.poles(continuous_loop(JointLoop(
        m=m, c_f=c_f, c_f_hat=c_f, K_v=kv, K_z=kz))).real)
        for kv in (11.0, 22.0, 44.0, 88.0) for kz in (3.0, 9.0, 15.0, 40.0))
    print(f"J4 at 0.1 rad/s: least unstable pole Re = {worst:.1f} /s")
    assert worst > 20.0
    # the same slope with the sign of damping is harmless
    assert np.max(control.poles(continuous_loop(JointLoop(m=m, c_f=-c_f))).real) < -1.0


class LinearJoint:
    """A one-joint known model with the members controllers/_sea_arm.py needs."""

    n = n_q = 1

    def __init__(self, loop: JointLoop):
        self.l = loop
        self.B, self.K, self.u_max = np.array([loop.B]), np.array([loop.K]), np.array([1e9])

    def terms(self, q, qd):
        return np.array([[self.l.m]]), np.zeros((1, 1)), np.array([self.l.k_g * q[0]])


@pytest.mark.parametrize("derivative, washout_hz", [("filtered", None), ("dropped", None),
                                                    ("filtered", 1.0)])
def test_sampled_loop_is_what_the_blocks_compute(derivative, washout_hz):
    lp = JointLoop(m=0.2, w=8.0, k_h=150.0, d_h=3.0, k_g=4.0, c_f_hat=0.0,
                   derivative=derivative == "filtered", washout_hz=washout_hz)
    model = LinearJoint(lp)
    ctrl = VariableImpedanceController(
        {"n_joints": 1, "model": model, "C_d": lp.C_d, "K_d": lp.K_d, "K_v": lp.K_v,
         "K_z": lp.K_z, "qdd_r_term": derivative, "derivative_cutoff_hz": lp.cutoff_hz,
         "K_v_washout_hz": washout_hz,
         "lambda1": -1.0, "lambda2": 8.0, "m": 1.0, "h": 0.0})          # w(0) = 8
    obs = InteractionObserver({"n_joints": 1, "model": model, "K_O": lp.K_O})
    ctrl.reset()
    obs.reset()
    m, K, B, ds = lp.m, lp.K, lp.B, lp.d_s
    A = np.array([[0, 1, 0, 0], [-(K + lp.k_g + lp.k_h) / m, -(ds + lp.d_h) / m, K / m, ds / m],
                  [0, 0, 0, 1], [K / B, ds / B, -K / B, -ds / B]])
    E = expm(np.block([[A, np.array([[0], [0], [0], [1 / B]])], [np.zeros((1, 5))]]) * lp.T)
    Ad, bd = E[:4, :4], E[:4, 4]                                        # exact ZOH
    x = np.array([0.05, -0.2, 0.06, 0.1])
    xs = [x]
    for k in range(200):
        obs.q.v[:], obs.qd.v[:], obs.tau_o.v[:] = x[0], x[1], K * (x[2] - x[0])
        obs.step(k * lp.T)
        ctrl.q.v[:], ctrl.qd.v[:], ctrl.theta.v[:], ctrl.thetad.v[:] = x
        ctrl.tau_e_hat.v[:] = obs.tau_e_hat.v
        ctrl.step(k * lp.T)
        x = Ad @ x + bd * ctrl.u.v[0]
        xs.append(x)
    xs = np.array(xs)
    F = np.asarray(sampled_loop(lp).A)
    S = np.concatenate([xs[1], xs[0], [0.0, 0.0]])                     # r_0 = 0, D_0 = 0
    if washout_hz is not None:              # the washout starts at the first thetad - qd
        S = np.append(S, xs[0][3] - xs[0][1])
    lin = [S[:4]]
    for _ in range(199):
        S = F @ S
        lin.append(S[:4])
    err = np.abs(np.array(lin) - xs[1:]).max()
    print(f"max |blocks - linear loop| = {err:.2e} (state scale {np.abs(xs).max():.2f})")
    assert err < 1e-10
    assert np.abs(xs[-1]).max() < 0.5 * np.abs(xs[0]).max()          # and it is decaying
