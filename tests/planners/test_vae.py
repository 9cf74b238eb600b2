"""The VAE safety grader (paper B Eq. (8)-(9), PAPER_B.md §4.3): analytic gradients against
central differences, training, calibration, anomalies, backends, files and errors."""

from __future__ import annotations

import numpy as np
import pytest

from planners._store import sha256_of
from planners.demos import healthy_demonstrations
from planners.vae import VAEError, VAEGrader


def samples(demos):
    return np.vstack([d.q for d in demos]), np.vstack([d.tau_o for d in demos])


@pytest.fixture(scope="module")
def data():
    return samples(healthy_demonstrations(3, 10, seed=1))


@pytest.fixture(scope="module")
def grader(data):
    return VAEGrader(backend="numpy").fit(*data, steps=2000)


def test_parameter_gradient_matches_central_differences(data):
    g = VAEGrader(seed=4, backend="numpy")
    q, tau = data
    raw = np.hstack([q, tau])
    g.mean, g.sd = raw.mean(0), raw.std(0)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, q.shape[0], 16)
    x = (raw[idx] - g.mean) / g.sd
    eps = rng.standard_normal((16, 2))
    _, grad = g.loss_and_grad(x, eps)
    theta0 = g.theta.copy()
    num = np.empty_like(grad)
    h = 1e-6
    for i in range(theta0.size):
        g.theta[i] = theta0[i] + h
        lp = g.loss_and_grad(x, eps)[0]
        g.theta[i] = theta0[i] - h
        lm = g.loss_and_grad(x, eps)[0]
        g.theta[i] = theta0[i]
        num[i] = (lp - lm) / (2 * h)
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-8)
    assert np.abs(grad).max() > 1e-2                     # not a trivially zero gradient


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_score_gradient_matches_central_differences_in_q_and_tau(grader, data, backend):
    g = _copy(grader, backend)
    q, tau = data
    h = 1e-6
    for row in (10, 5000, 30000):
        out = g.score_grad_checked(q[row], tau[row])
        assert out[0] == pytest.approx(g.score(q[row], tau[row])[0], rel=1e-12)
        num = np.empty(6)
        for i in range(6):
            dq, dt = np.zeros(3), np.zeros(3)
            (dq if i < 3 else dt)[i % 3] = h
            num[i] = (g.score(q[row] + dq, tau[row] + dt)[0]
                      - g.score(q[row] - dq, tau[row] - dt)[0]) / (2 * h)
        np.testing.assert_allclose(out[1:], num, rtol=1e-6, atol=1e-6 * np.abs(num).max())


def _copy(grader, backend):
    g = VAEGrader(grader.n, backend=backend)
    g.theta[:], g.mean[:], g.sd[:], g.kappa = grader.theta, grader.mean, grader.sd, grader.kappa
    return g


def test_numba_and_numpy_score_grad_agree(grader, data):
    fast, ref = _copy(grader, "numba"), _copy(grader, "numpy")
    assert fast.backend == "numba" and ref.backend == "numpy"
    q, tau = data
    for row in range(0, q.shape[0], 997):
        a = fast.score_grad(q[row], tau[row]).copy()
        b = ref.score_grad(q[row], tau[row]).copy()
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_training_lowers_the_loss_and_is_seeded(grader, data):
    assert grader.info["loss_last_100"] < 0.85 * grader.info["loss_first_100"]
    other = VAEGrader(backend="numpy").fit(*[a[:5000] for a in data], steps=50)
    again = VAEGrader(backend="numpy").fit(*[a[:5000] for a in data], steps=50)
    np.testing.assert_array_equal(other.theta, again.theta)
    third = VAEGrader(backend="numpy").fit(*[a[:5000] for a in data], steps=50, seed=1)
    assert not np.array_equal(other.theta, third.theta)


def test_calibration_puts_the_healthy_99th_percentile_at_2_5(grader, data):
    s = grader.score(*data)
    assert np.percentile(s, 99) == pytest.approx(2.5, rel=1e-9)
    # held-out repetitions of the same subjects: still below the w(s) transition (3.49)
    held = samples([d for i, d in enumerate(healthy_demonstrations(3, 14, seed=1))
                    if i % 14 >= 10])
    assert np.percentile(grader.score(*held), 99) < 3.49


def test_torque_anomalies_score_far_higher_than_healthy_data(grader, data):
    q, tau = data
    healthy_p99 = np.percentile(grader.score(q, tau), 99)
    for j in range(3):
        off = np.zeros(3)
        off[j] = 3 * grader.sd[3 + j]                    # +3 sigma on one joint's torque
        assert np.median(grader.score(q, tau + off)) > 4 * healthy_p99
    assert np.median(grader.score(q, tau + 3 * grader.sd[3:])) > 10 * healthy_p99


def test_save_load_round_trip_gives_identical_scores(grader, data, tmp_path):
    path = grader.save(tmp_path / "grader.npz")
    back = VAEGrader.load(path, backend="numpy")
    q, tau = data
    np.testing.assert_array_equal(back.score(q[:2000], tau[:2000]),
                                  grader.score(q[:2000], tau[:2000]))
    np.testing.assert_array_equal(back.score_grad(q[7], tau[7]), grader.score_grad(q[7], tau[7]))
    assert back.data_sha256 == sha256_of(np.hstack([q, tau])) == grader.data_sha256
    assert back.info["steps"] == 2000


def test_bad_input_is_named(grader, data, tmp_path):
    q, tau = data
    with pytest.raises(VAEError, match=r"shape \(N, 3\)"):
        grader.score(q[:, :2], tau[:, :2])
    bad = tau[:10].copy()
    bad[4, 1] = np.nan
    with pytest.raises(VAEError, match=r"non-finite tau_o\[2\] in row 4"):
        grader.score(q[:10], bad)
    with pytest.raises(VAEError, match="kappa is not set"):
        VAEGrader(backend="numpy").score(q[:3], tau[:3])
    const = tau[:100].copy()
    const[:, 2] = 1.0
    with pytest.raises(VAEError, match=r"constant training column\(s\) tau_o\[3\]"):
        VAEGrader(backend="numpy").fit(q[:100], const, steps=1)
    np.savez(tmp_path / "other.npz", a=np.zeros(2))
    with pytest.raises(ValueError, match="no 'meta_json'"):
        VAEGrader.load(tmp_path / "other.npz")
