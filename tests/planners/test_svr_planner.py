"""SVRMotionPlanner and the SVRPlanner block (planners/svr.py) against batch solves.

The oracle rebuilds every quantity from the recorded inputs and outputs alone: u from
Eq. (22)-(23), y from Eq. (26), (31), Theta and b by numpy.linalg.solve of the KKT system
Eq. (36)-(37) (kernel by scipy's cdist), gamma by Eq. (39), r2 by summing Eq. (21).
"""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.spatial.distance import cdist

from planners.svr import SVRMotionPlanner, SVRPlanner

# every test runs with the numpy and with the numba step (tests/planners/conftest.py)
pytestmark = pytest.mark.usefixtures("planner_backend")

CS = 250.0
CP = np.array([[1.0, 0.2], [0.2, 0.8]])


def inputs(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth synthetic q_bar, z_delta and xi sequences (n x 2)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / CS
    f = rng.uniform(0.2, 0.6, size=(3, 2))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 2))
    q = 0.3 * np.sin(2 * np.pi * f[0] * t[:, None] + ph[0])
    zd = 0.2 * np.cos(2 * np.pi * f[1] * t[:, None] + ph[1])
    xi = 0.05 * np.sin(2 * np.pi * f[2] * t[:, None] + ph[2])
    return q, zd, xi


class Run:
    """Drive a planner through recorded inputs; keep outputs and the windows it used."""

    def __init__(self, pl: SVRMotionPlanner, Q, ZD, XI, learn=None):
        n, nq = Q.shape
        self.Q, self.ZD, self.XI = Q, ZD, XI
        self.R, self.RD, self.G = np.zeros((n, nq)), np.zeros((n, nq)), np.zeros((n, nq))
        self.full = np.zeros(n, bool)
        self.times_before: list[np.ndarray] = []
        for j in range(n):
            self.times_before.append(pl.svr.slot_time.copy())
            out = pl.step(Q[j], ZD[j], XI[j], True if learn is None else learn(j))
            self.R[j], self.RD[j], self.G[j] = out[:nq], out[nq:2 * nq], out[2 * nq:]
            self.full[j] = pl.window_full


def batch(run: Run, j: int, times, m: int, c_Q: float, c_K: float, Cp=CP,
          xi_index: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """gamma_j, Theta, b by batch for window samples ``times``.

    The planner's step t+1 reads z_delta and xi of sample t (see planners/svr.py), so the
    target of sample t is y_t = c_s^2 (q_(t+1) - 2 q_t + q_(t-1)) + ZD[t+1] - C_p XI[t+1].
    """
    Q, ZD, XI = run.Q, run.ZD, run.XI
    X = np.hstack([Q, run.R])
    U = np.array([X[t - m:t + 1].ravel() for t in times])
    Y = np.array([CS ** 2 * (Q[t + 1] - 2 * Q[t] + Q[t - 1]) + ZD[t + 1] - Cp @ XI[t + 1]
                  for t in times])
    W = len(times)
    Pi = np.zeros((W + 1, W + 1))
    Pi[:W, :W] = np.exp(-cdist(U, U, "sqeuclidean") / c_K ** 2) + c_Q * np.eye(W)
    Pi[:W, W] = Pi[W, :W] = 1.0
    tb = np.linalg.solve(Pi, np.vstack([Y, np.zeros((1, Q.shape[1]))]))
    psi = np.exp(-((U - X[j - m:j + 1].ravel()) ** 2).sum(axis=1) / c_K ** 2)
    xi = XI[j if xi_index is None else xi_index]
    return tb[:W].T @ psi + tb[W] + Cp @ xi, tb[:W], tb[W]


def rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.mark.parametrize("m, mu", [(25, 25), (8, 15), (30, 5)])
def test_gamma_equals_batch_prediction_after_startup(m, mu):
    c_Q, c_K, n = 1e-4, 1.0, m + mu + 300
    Q, ZD, XI = inputs(n, seed=m)
    pl = SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS)
    run = Run(pl, Q, ZD, XI)
    first = m + mu + 1                       # first step with a full window (docstring)
    assert not run.full[:first - 1].any() and run.full[first - 1:].all()
    for j in range(first, n, 7):
        g, _, _ = batch(run, j, range(j - 1, j - 2 - mu, -1), m, c_Q, c_K)
        assert rel(run.G[j], g) < 1e-6, j
    # before the window is full: impedance only, exactly
    for j in range(first):
        np.testing.assert_array_equal(run.G[j], CP @ XI[j])


def test_r2_follows_eq_21_from_the_measured_start():
    Q, ZD, XI = inputs(500, seed=3)
    run = Run(SVRMotionPlanner(2, 10, 10, 1e-4, 1.0, CP, CS), Q, ZD, XI)
    rd = np.vstack([np.zeros(2), np.cumsum(run.G, axis=0)[:-1] / CS])
    r = Q[0] + np.vstack([np.zeros(2), np.cumsum(rd, axis=0)[:-1] / CS])
    np.testing.assert_allclose(run.RD, rd, rtol=0, atol=1e-12 * np.abs(rd).max())
    np.testing.assert_allclose(run.R, r, rtol=0, atol=1e-12)
    assert np.abs(run.G).max() > 0.1            # the SVR term did act


def test_planner_pi_inv_after_5000_updates_equals_direct_inverse():
    m, mu, c_Q, c_K = 50, 50, 1e-2, 1.0
    n = 5000 + m
    Q, ZD, XI = inputs(n, seed=8)
    pl = SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS)
    run = Run(pl, Q, ZD, XI)
    assert pl.n_updates == 5000
    X = np.hstack([Q, run.R])
    U = np.array([X[t - m:t + 1].ravel() for t in pl.svr.slot_time])
    W = mu + 1
    Pi = np.zeros((W + 1, W + 1))
    Pi[:W, :W] = np.exp(-cdist(U, U, "sqeuclidean") / c_K ** 2) + c_Q * np.eye(W)
    Pi[:W, W] = Pi[W, :W] = 1.0
    assert np.abs(pl.svr.P - np.linalg.inv(Pi)).max() < 1e-8


def test_update_stop_freezes_theta_b_and_prediction_continues():
    m, mu, c_Q, c_K, F, n = 12, 20, 1e-4, 1.0, 200, 320
    Q, ZD, XI = inputs(n, seed=5)
    pl = SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS)
    thetas = []
    learn = lambda j: j < F
    run = Run(pl, Q, ZD, XI, learn=learn)
    # Theta, b frozen at step F from the window u_(F-1) .. u_(F-1-mu) (y_(F-1) completed at F)
    g_F, theta_F, b_F = batch(run, F, range(F - 1, F - 2 - mu, -1), m, c_Q, c_K)
    theta, b = pl.theta_b()
    order = np.argsort(-pl.svr.slot_time)
    assert rel(theta[order], theta_F) < 1e-6 and rel(b, b_F) < 1e-6
    thetas.append(theta)
    # after the stop: same support vectors and Theta, b; psi of the new u_j; new xi_j
    for j in range(F, n, 9):
        X = np.hstack([Q, run.R])
        U = np.array([X[t - m:t + 1].ravel() for t in range(F - 1, F - 2 - mu, -1)])
        psi = np.exp(-((U - X[j - m:j + 1].ravel()) ** 2).sum(axis=1) / c_K ** 2)
        g = theta_F.T @ psi + b_F + CP @ XI[j]
        assert rel(run.G[j], g) < 1e-6, j
    assert pl.n_updates == F - m
    # a planner that keeps learning predicts differently
    ref = Run(SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS), Q, ZD, XI)
    assert np.abs(ref.G[F + 50:] - run.G[F + 50:]).max() > 1e-3


def test_resume_after_stop_uses_the_gapped_window_then_the_consecutive_one():
    m, mu, c_Q, c_K = 10, 12, 1e-4, 1.0
    F, D, n = 120, 40, 260                         # stopped for steps F .. F+D-1
    Q, ZD, XI = inputs(n, seed=6)
    pl = SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS)
    run = Run(pl, Q, ZD, XI, learn=lambda j: not F <= j < F + D)
    for j in list(range(F + D, F + D + 20)) + list(range(F + D + mu + 5, n, 11)):
        times = sorted(int(t) for t in run.times_before[j])
        assert len(times) == mu + 1
        gapped = times[-1] - times[0] > mu
        assert gapped == (F + D < j <= F + D + mu), j
        g, _, _ = batch(run, j, times, m, c_Q, c_K)
        assert rel(run.G[j], g) < 1e-6, j


def test_impedance_mode_gamma_is_cp_xi_exactly_and_r2_is_its_double_sum():
    n = 300
    Q, ZD, XI = inputs(n, seed=2)
    pl = SVRMotionPlanner(2, 25, 25, 1e-4, 1.0, CP, CS)
    pl.set_svr_enabled(False)
    run = Run(pl, Q, ZD, XI)
    for j in range(n):
        np.testing.assert_array_equal(run.G[j], np.dot(CP, XI[j]))
    # constant xi: r2_k = q_0 + C_p xi k (k - 1) / (2 c_s^2), the closed form of Eq. (21)
    xi = np.array([0.3, -0.2])
    pl.reset()
    k = np.arange(n)
    run = Run(pl, np.tile(Q[0], (n, 1)), ZD, np.tile(xi, (n, 1)))
    expected = Q[0] + np.outer(k * (k - 1) / (2 * CS ** 2), CP @ xi)
    np.testing.assert_allclose(run.R, expected, rtol=1e-12, atol=1e-15)
    assert not run.full.any()


def test_switching_from_svr_to_impedance_mid_run():
    n, S = 200, 120
    Q, ZD, XI = inputs(n, seed=13)
    pl = SVRMotionPlanner(2, 10, 10, 1e-4, 1.0, CP, CS)
    for j in range(n):
        if j == S:
            pl.set_svr_enabled(False)
        g = pl.step(Q[j], ZD[j], XI[j])[4:]
        if j >= S:
            np.testing.assert_array_equal(g, CP @ XI[j])
        elif j > 30:
            assert np.abs(g - CP @ XI[j]).max() > 0


def test_switching_to_svr_starts_an_empty_window():
    m, mu, c_Q, c_K, S, n = 10, 10, 1e-4, 1.0, 100, 200
    Q, ZD, XI = inputs(n, seed=4)
    pl = SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS)
    pl.set_svr_enabled(False)
    G = np.zeros((n, 2))
    R = np.zeros((n, 2))
    for j in range(n):
        if j == S:
            pl.set_svr_enabled(True)
        out = pl.step(Q[j], ZD[j], XI[j])
        R[j], G[j] = out[:2], out[4:]
    for j in range(S + mu + 1):
        np.testing.assert_array_equal(G[j], CP @ XI[j])
    run = Run.__new__(Run)
    run.Q, run.ZD, run.XI, run.R = Q, ZD, XI, R
    for j in range(S + mu + 1, n, 5):
        g, _, _ = batch(run, j, range(j - 1, j - 2 - mu, -1), m, c_Q, c_K)
        assert rel(G[j], g) < 1e-6


def test_refine_option_keeps_predictions_and_cleans_pi_inv():
    m, mu, c_Q, c_K, n = 25, 25, 1e-4, 1.0, 700
    Q, ZD, XI = inputs(n, seed=12)
    plain = Run(SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS), Q, ZD, XI)
    pl = SVRMotionPlanner(2, m, mu, c_Q, c_K, CP, CS, refine_every=50)
    run = Run(pl, Q, ZD, XI)
    assert rel(run.G, plain.G) < 1e-5
    g, _, _ = batch(run, n - 1, range(n - 2, n - 3 - mu, -1), m, c_Q, c_K)
    assert rel(run.G[-1], g) < 1e-6


@pytest.mark.parametrize("kwargs, message", [
    ({"m": 0}, "m = 0 (expected >= 1)"),
    ({"mu": 0}, "mu = 0 (expected >= 1)"),
    ({"c_Q": 0.0}, "c_Q = 0.0 (expected > 0)"),
    ({"c_K": -1.0}, "c_K = -1.0 (expected > 0)"),
    ({"c_s_hz": float("nan")}, "c_s_hz = nan"),
    ({"C_p": np.eye(3)}, "C_p must be 2x2, found (3, 3)"),
])
def test_core_rejects_bad_parameters(kwargs, message):
    args = dict(n_q=2, m=5, mu=5, c_Q=1e-4, c_K=1.0, C_p=np.eye(2), c_s_hz=CS)
    args.update(kwargs)
    with pytest.raises(ValueError) as err:
        SVRMotionPlanner(**args)
    assert message in str(err.value)


# -- the block -------------------------------------------------------------------------------

def test_block_declares_ports_with_units_and_eq49_defaults():
    blk = SVRPlanner()
    assert blk.period_s == 0.004
    assert (blk.p.m, blk.p.mu, blk.p.c_Q, blk.p.c_K, blk.p.C_p) == (25, 25, 1e-4, 1.0, 1.0)
    ins = {n: (p.size, p.unit) for n, p in blk.inputs.items()}
    outs = {n: (p.size, p.unit) for n, p in blk.outputs.items()}
    assert ins == {"q": (2, "rad"), "z_delta": (2, "rad/s2"), "xi": (2, "rad/s")}
    assert outs == {"r": (2, "rad"), "rd": (2, "rad/s"), "rdd": (2, "rad/s2"),
                    "y": (2, "rad/s2"), "window_full": (1, "1"), "limited": (1, "1"),
                    "fallback": (1, "1"), "psi_max": (1, "1")}
    assert blk.core.c_s == pytest.approx(250.0)


def test_block_steps_like_the_core_and_an_event_stops_the_update():
    params = {"m": 8, "mu": 10, "C_p": [[1.0, 0.2], [0.2, 0.8]]}
    blk = SVRPlanner(params)
    blk.reset()
    n, F = 150, 100
    Q, ZD, XI = inputs(n, seed=9)
    core = SVRMotionPlanner(2, 8, 10, 1e-4, 1.0, CP, CS)
    for j in range(n):
        if j == F:
            blk.set_parameter("update", False)
        blk.q.v[:], blk.z_delta.v[:], blk.xi.v[:] = Q[j], ZD[j], XI[j]
        blk.step(j * blk.period_s)
        out = core.step(Q[j], ZD[j], XI[j], j < F)
        np.testing.assert_array_equal(blk.r.v, out[:2])
        np.testing.assert_array_equal(blk.rd.v, out[2:4])
        np.testing.assert_array_equal(blk.rdd.v, out[4:])
        np.testing.assert_array_equal(blk.y.v, core.y_last)
        assert blk.window_full.v[0] == (1.0 if j >= 8 + 10 else 0.0)
    assert blk.core.n_updates == F - 8
    blk.reset()
    assert blk.core.k == 0 and blk.core.n_updates == 0


def test_block_impedance_mode():
    blk = SVRPlanner({"mode": "impedance", "C_p": [2.0, 0.5]})
    blk.reset()
    Q, ZD, XI = inputs(50, seed=1)
    for j in range(50):
        blk.q.v[:], blk.z_delta.v[:], blk.xi.v[:] = Q[j], ZD[j], XI[j]
        blk.step(j * 0.004)
        np.testing.assert_array_equal(blk.rdd.v, np.dot(np.diag([2.0, 0.5]), XI[j]))
        assert blk.window_full.v[0] == 0.0


@pytest.mark.parametrize("params, fragment", [
    ({"m": 0}, "m\n  Input should be greater than or equal to 1"),
    ({"mu": 0}, "mu\n  Input should be greater than or equal to 1"),
    ({"c_K": 0.0}, "c_K\n  Input should be greater than 0"),
    ({"c_Q": -1e-4}, "c_Q\n  Input should be greater than 0"),
    ({"n_q": 0}, "n_q\n  Input should be greater than or equal to 1"),
    ({"mode": "svm"}, "mode\n  Input should be 'svr' or 'impedance'"),
    ({"C_p": [[1.0, 0.5], [0.0, 1.0]]}, "C_p must be symmetric"),
    ({"C_p": -1.0}, "C_p must be positive definite"),
    ({"C_p": [1.0, 2.0, 3.0]}, "C_p: expected a scalar, 2 diagonal values or a 2x2 matrix"),
    ({"n_q": 3, "C_p": [1.0, 2.0]}, "expected a scalar, 3 diagonal values or a 3x3 matrix"),
    ({"cutoff": 2.0}, "cutoff\n  Extra inputs are not permitted"),
])
def test_block_rejects_bad_parameters(params, fragment):
    with pytest.raises(ValidationError) as err:
        SVRPlanner(params)
    assert fragment in str(err.value)


def test_structural_parameter_cannot_change_during_a_run():
    assert SVRPlanner.Params.tunable_fields() == ("update", "mode")
    blk = SVRPlanner({"m": 5, "mu": 5})
    with pytest.raises(ValueError, match=r"parameter 'm' is fixed during a run; tunable: "
                                         r"update, mode"):
        blk.set_parameter("m", 9)
    assert blk.p.m == 5
    with pytest.raises(ValidationError):
        blk.set_parameter("update", "maybe")
    blk.set_parameter("mode", "impedance")
    assert not blk.core.svr_enabled


def test_block_stops_on_a_non_finite_input_and_names_it():
    blk = SVRPlanner({"m": 3, "mu": 3})
    blk.reset()
    blk.q.v[:] = [0.1, 0.2]
    blk.step(0.0)
    blk.xi.v[:] = [np.nan, 0.0]
    with pytest.raises(ValueError, match=r"t = 0.004 s: non-finite input xi = \[nan, 0.0\]"):
        blk.step(0.004)


@pytest.mark.parametrize("at", [8, 40, 75, 130])   # growing, steady, stopped, resumed
def test_copied_or_pickled_planner_continues_exactly(at):
    import copy
    import pickle

    n = 200
    Q, ZD, XI = inputs(n, seed=14)
    learn = lambda j: not 60 <= j < 100
    pl = SVRMotionPlanner(2, 5, 8, 1e-4, 1.0, CP, CS)
    for j in range(at):
        pl.step(Q[j], ZD[j], XI[j], learn(j))
    copies = [copy.deepcopy(pl), pickle.loads(pickle.dumps(pl))]
    for j in range(at, n):
        ref = pl.step(Q[j], ZD[j], XI[j], learn(j)).copy()
        for c in copies:
            np.testing.assert_array_equal(c.step(Q[j], ZD[j], XI[j], learn(j)), ref)
    for c in copies:
        np.testing.assert_array_equal(c.svr.P, pl.svr.P)
        assert not np.shares_memory(c.svr.P, pl.svr.P)


@pytest.mark.filterwarnings("ignore:overflow encountered in dot:RuntimeWarning")
def test_block_stops_when_the_planned_motion_blows_up():
    blk = SVRPlanner({"m": 3, "mu": 3, "mode": "impedance"})
    blk.reset()
    blk.xi.v[:] = [1e160, 0.0]                 # finite, but gamma = C_p xi squares to inf
    with pytest.raises(ValueError, match=r"t = 0 s: the planned motion became non-finite or "
                                         r"huge \(r, rd, rdd = \[0.0, 0.0, 0.0, 0.0, 1e\+160"):
        blk.step(0.0)
