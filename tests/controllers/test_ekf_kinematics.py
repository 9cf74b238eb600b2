"""EKFKinematics against independent oracles: a plain full-state Kalman filter written here (one
6-state filter for both joints, textbook equations), the steady-state gain from
scipy.linalg.solve_discrete_are, and the error reduction on a synthetic noisy trajectory."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from controllers.ekf import EKFKinematics

H_S = 0.001


def trajectory(t):
    """Wrist-like motion: 0.2-0.4 Hz voluntary part plus a small 4.7 Hz tremor."""
    w = 2 * np.pi * np.array([[0.23, 0.37], [0.31, 0.19]])
    a = np.array([[0.4, 0.2], [0.3, 0.25]])
    q = (a[None] * np.sin(w[None] * t[:, None, None])).sum(-1)
    qd = (a[None] * w[None] * np.cos(w[None] * t[:, None, None])).sum(-1)
    wt, at = 2 * np.pi * 4.7, np.array([0.01, 0.008])
    q = q + at * np.sin(wt * t)[:, None]
    qd = qd + at * wt * np.cos(wt * t)[:, None]
    return q, qd


def run_block(blk, y):
    blk.reset()
    out = np.zeros((len(y), 3, y.shape[1]))
    for k in range(len(y)):
        blk.y.v[:] = y[k]
        blk.step(k * H_S)
        out[k] = blk.q_hat.v, blk.qd_hat.v, blk.qdd_hat.v
    return out


def plain_kf(y, psd, std, T, init_rate, init_acc):
    """Textbook KF on the stacked state [q1 qd1 qdd1 q2 qd2 qdd2]."""
    F1 = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    Q1 = np.array([[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2],
                   [T**3 / 6, T**2 / 2, T]])
    F = np.kron(np.eye(2), F1)
    Q = np.block([[psd[0] * Q1, np.zeros((3, 3))], [np.zeros((3, 3)), psd[1] * Q1]])
    H = np.kron(np.eye(2), np.array([[1.0, 0, 0]]))
    R = np.diag(np.asarray(std) ** 2)
    x = np.array([y[0, 0], 0, 0, y[0, 1], 0, 0])
    P = np.diag([std[0] ** 2, init_rate**2, init_acc**2, std[1] ** 2, init_rate**2,
                 init_acc**2])
    xs = [x.copy()]
    for k in range(1, len(y)):
        x = F @ x
        P = F @ P @ F.T + Q
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        x = x + K @ (y[k] - H @ x)
        P = (np.eye(6) - K @ H) @ P
        xs.append(x.copy())
    return np.array(xs).reshape(len(y), 2, 3).transpose(0, 2, 1), K


@pytest.fixture
def noisy():
    t = np.arange(0, 10, H_S)
    q, qd = trajectory(t)
    rng = np.random.default_rng(42)
    y = q + 0.01 * rng.standard_normal(q.shape)
    return t, q, qd, y


@pytest.mark.parametrize("freeze", [True, False])
def test_equals_a_plain_kalman_filter(noisy, freeze):
    _, _, _, y = noisy
    y = y[:3000]
    blk = EKFKinematics({"process_psd": [1e3, 3e2], "meas_std_rad": [0.01, 0.02],
                         "init_std_rate": 0.5, "init_std_accel": 5.0, "freeze_gain": freeze})
    out = run_block(blk, y)
    ref, _ = plain_kf(y, [1e3, 3e2], [0.01, 0.02], H_S, 0.5, 5.0)
    # q, qd, qdd: rounding-level agreement (measured 6e-16, 3e-14, 4e-13)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-11)
    assert (blk.kf.frozen_at is not None) == freeze and (not freeze or blk.kf.frozen_at < 2000)


def test_gain_converges_to_the_dare_solution(noisy):
    _, _, _, y = noisy
    blk = EKFKinematics({"process_psd": 1e3, "meas_std_rad": 0.01})
    run_block(blk, y[:5000])
    T = H_S
    F = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    Q = 1e3 * np.array([[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2],
                        [T**3 / 6, T**2 / 2, T]])
    H = np.array([[1.0, 0.0, 0.0]])
    P_prior = solve_discrete_are(F.T, H.T, Q, np.array([[1e-4]]))
    K_dare = (P_prior @ H.T / (H @ P_prior @ H.T + 1e-4)).ravel()
    # posterior covariance of the block after 5 s versus the DARE's
    P_post = P_prior - np.outer(K_dare, H @ P_prior)
    np.testing.assert_allclose(blk.kf.P[0], P_post, rtol=1e-6)
    ss = EKFKinematics({"process_psd": 1e3, "meas_std_rad": 0.01, "steady_state": True})
    np.testing.assert_allclose(ss.kf.K_ss[0], K_dare, rtol=1e-8)
    # steady-state filter = x+ = F x + K (y - H F x), written out here
    out = run_block(ss, y[:500])
    x = np.array([y[0, 1], 0.0, 0.0])
    for k in range(1, 500):
        xp = F @ x
        x = xp + K_dare * (y[k, 1] - xp[0])
    np.testing.assert_allclose(out[-1, :, 1], x, rtol=1e-6)


def test_reduces_the_rms_error_of_q_and_estimates_qd(noisy):
    t, q, qd, y = noisy
    out = run_block(EKFKinematics({"meas_std_rad": 0.01}), y)
    late = t >= 1.0
    raw = np.sqrt(np.mean((y - q)[late] ** 2, axis=0))
    est = np.sqrt(np.mean((out[:, 0] - q)[late] ** 2, axis=0))
    assert np.all(est < 0.5 * raw), (est, raw)              # measured 0.34
    # rate: far better than differencing the noisy samples
    qd_fd = np.gradient(y, H_S, axis=0)
    err_fd = np.sqrt(np.mean((qd_fd - qd)[late] ** 2, axis=0))
    err_kf = np.sqrt(np.mean((out[:, 1] - qd)[late] ** 2, axis=0))
    assert np.all(err_kf < 0.05 * err_fd), (err_kf, err_fd)


def steady_response(K, f_hz, T=H_S):
    """Frequency response y -> q_hat of the steady-state filter x+ = (I - K H) F x + K y."""
    F = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    H = np.array([1.0, 0.0, 0.0])
    A = (np.eye(3) - np.outer(K, H)) @ F
    z = np.exp(2j * np.pi * f_hz * T)
    return H @ np.linalg.solve(z * np.eye(3) - A, K * z)


def dare_gain(psd, std, T=H_S):
    F = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    Q = psd * np.array([[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2],
                        [T**3 / 6, T**2 / 2, T]])
    H = np.array([[1.0, 0.0, 0.0]])
    P = solve_discrete_are(F.T, H.T, Q, np.array([[std**2]]))
    return (P @ H.T / (H @ P @ H.T + std**2)).ravel()


def test_tremor_band_is_kept(noisy):
    """A 4.7 Hz tremor in noise: the amplitude of q_hat (least-squares sine fit) matches the
    steady-state response computed from the DARE gain, and that response stays within
    [1, 1.2] over 3-6 Hz with the default tuning."""
    t = noisy[0]
    rng = np.random.default_rng(1)
    q = 0.01 * np.sin(2 * np.pi * 4.7 * t + 0.3)
    y = q + 0.01 * rng.standard_normal(t.size)
    out = run_block(EKFKinematics({"n_q": 1}), y[:, None])[:, 0, 0]
    late = t >= 1.0
    X = np.stack([np.sin(2 * np.pi * 4.7 * t), np.cos(2 * np.pi * 4.7 * t)], axis=1)[late]
    amp = lambda s: np.hypot(*np.linalg.lstsq(X, s[late], rcond=None)[0])
    K = dare_gain(1e4, 0.01)
    gain = abs(steady_response(K, 4.7))
    assert abs(amp(out) / amp(q) - gain) < 0.03, (amp(out) / amp(q), gain)
    band = np.array([abs(steady_response(K, f)) for f in np.linspace(3, 6, 31)])
    assert band.min() >= 1.0 and band.max() < 1.2, band


def test_constant_velocity_model(noisy):
    t, q, qd, y = noisy
    out = run_block(EKFKinematics({"motion_model": "constant_velocity", "process_psd": 50.0}),
                    y)
    late = t >= 1.0
    assert np.all(out[:, 2] == 0.0)
    raw = np.sqrt(np.mean((y - q)[late] ** 2, axis=0))
    est = np.sqrt(np.mean((out[:, 0] - q)[late] ** 2, axis=0))
    assert np.all(est < 0.6 * raw), (est, raw)


@pytest.mark.parametrize("params, match", [
    ({"process_psd": -1.0}, "process_psd must be > 0"),
    ({"meas_std_rad": 0.0}, "meas_std_rad must be > 0"),
    ({"meas_std_rad": [0.01, 0.01, 0.01]}, "meas_std_rad: expected a scalar or 2 values"),
])
def test_bad_parameters(params, match):
    from pydantic import ValidationError
    with pytest.raises(ValidationError, match=match):    # Params: found at validate
        EKFKinematics(params)


def test_bad_parameters_validation():
    from pydantic import ValidationError
    with pytest.raises(ValidationError, match="motion_model"):
        EKFKinematics({"motion_model": "constant_jerk"})
    with pytest.raises(ValidationError, match="n_q"):
        EKFKinematics({"n_q": 0})
    blk = EKFKinematics()
    assert EKFKinematics.Params.tunable_fields() == ()
    with pytest.raises(ValueError, match="'process_psd' is fixed during a run; tunable: none"):
        blk.set_parameter("process_psd", 5.0)
    assert blk.p.process_psd == 1e4
    assert blk.period_s == 0.001 and blk.q_hat.unit == "rad" and blk.qd_hat.unit == "rad/s"


def test_non_finite_measurement_raises():
    from cosim.errors import BlockError
    blk = EKFKinematics()
    blk.reset()
    blk.y.v[:] = [0.1, np.inf]
    with pytest.raises(BlockError, match="at t = 0.5 s: measurement y is not finite"):
        blk.step(0.5)
