"""ProMP with EM (paper B, Eq. (3)-(7), PAPER_B.md §4.1): basis, log posterior against scipy,
monotone EM, optimality, least-squares limit, conditioning against the trajectory-space
Gaussian, warm-started append, files, F7 and F8."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from planners.demos import healthy_demonstrations, resample, stack_phase
from planners.promp import ProMP, ProMPError, gaussian_basis

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def healthy():
    """30 phase demonstrations (3 subjects x 10), q and dq/dz of shape (30, 200, 3)."""
    return stack_phase([resample(d) for d in healthy_demonstrations(3, 10, seed=1)])


@pytest.fixture(scope="module")
def fitted(healthy):
    q, dq = healthy
    return ProMP().fit(q[:7], dq[:7])


def lstsq_weights(q, dq, D=15, width=None):
    """Per demonstration and joint, numpy's least squares of [phi; phi'] w = [q; dq/dz]."""
    phi, dphi, _ = gaussian_basis(np.linspace(0, 1, q.shape[1]), D, width)
    A = np.vstack([phi, dphi])
    return np.array([np.concatenate([np.linalg.lstsq(A, np.concatenate([qj[:, i], dj[:, i]]),
                                                     rcond=None)[0]
                                     for i in range(q.shape[2])])
                     for qj, dj in zip(q, dq)])


# -- basis --------------------------------------------------------------------------------------
def test_basis_is_normalised_and_derivatives_match_central_differences():
    z = np.linspace(0, 1, 37)
    phi, dphi, ddphi = gaussian_basis(z, 15)
    np.testing.assert_allclose(phi.sum(1), 1.0, rtol=0, atol=1e-14)
    e = 1e-5
    p_hi, d_hi, _ = gaussian_basis(z + e, 15)
    p_lo, d_lo, _ = gaussian_basis(z - e, 15)
    np.testing.assert_allclose(dphi, (p_hi - p_lo) / (2 * e), rtol=0, atol=1e-7)
    np.testing.assert_allclose(ddphi, (d_hi - d_lo) / (2 * e), rtol=0, atol=1e-5)


def test_trajectory_velocity_and_acceleration_are_time_derivatives_of_the_mean(fitted):
    T, e = 6.0, 1e-5
    z = np.linspace(0.05, 0.95, 19)
    tr = fitted.trajectory(z, T)
    hi, lo = fitted.trajectory(z + e, T), fitted.trajectory(z - e, T)
    np.testing.assert_allclose(tr["qd"], (hi["q"] - lo["q"]) / (2 * e * T), atol=1e-7)
    np.testing.assert_allclose(tr["qdd"], (hi["qd"] - lo["qd"]) / (2 * e * T), atol=1e-6)


# -- the objective and EM ----------------------------------------------------------------------
def small_problem(nu0):
    """2 joints, 6 basis functions, 25 phase points, 5 demonstrations: small enough for the
    dense Gaussian of Eq. (6) in scipy."""
    rng = np.random.default_rng(3)
    z = np.linspace(0, 1, 25)
    phi, dphi, _ = gaussian_basis(z, 6)
    w = rng.normal(0, 1, (5, 2, 6))
    q = np.einsum("td,kid->kti", phi, w) + rng.normal(0, 0.05, (5, 25, 2))
    dq = np.einsum("td,kid->kti", dphi, w) + rng.normal(0, 0.2, (5, 25, 2))
    return ProMP(2, 6, nu0=nu0), q, dq, phi, dphi


def dense_log_posterior(pm, q, dq, phi, dphi):
    """sum_j log N(y_j | Phi mu, Phi Sigma Phi^T + I (x) Sigma_y) + log IW(Sigma), built with
    explicit matrices in the interleaved order of Eq. (3)."""
    n, D, nz = pm.n, pm.D, q.shape[1]
    Phi = np.zeros((nz * 2 * n, n * D))
    for t in range(nz):
        for i in range(n):
            Phi[t * 2 * n + 2 * i, i * D:(i + 1) * D] = phi[t]
            Phi[t * 2 * n + 2 * i + 1, i * D:(i + 1) * D] = dphi[t]
    C = Phi @ pm.Sigma @ Phi.T + np.kron(np.eye(nz), np.diag(pm.sigma_y2))
    Y = np.stack([q, dq], axis=-1).reshape(q.shape[0], -1)          # (t, joint, q/dq) order
    ll = stats.multivariate_normal(Phi @ pm.mu, C).logpdf(Y).sum()
    lam = pm.lambda0 * np.eye(n * D)
    return ll + stats.invwishart(df=pm.nu0, scale=lam).logpdf(pm.Sigma)


def test_log_posterior_matches_the_dense_gaussian_and_scipy_invwishart():
    pm, q, dq, phi, dphi = small_problem(nu0=2 * 6 + 2)
    pm.fit(q, dq, max_iter=3)
    a_fast, a_dense = pm.log_posterior(), dense_log_posterior(pm, q, dq, phi, dphi)
    pm.fit(q, dq, max_iter=30)
    b_fast, b_dense = pm.log_posterior(), dense_log_posterior(pm, q, dq, phi, dphi)
    # equal up to the prior's normalising constant: differences agree
    assert b_fast - a_fast == pytest.approx(b_dense - a_dense, rel=1e-9, abs=1e-8)
    assert b_fast - a_fast != pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("nu0", [None, 47.0])
def test_log_posterior_never_decreases_over_em_iterations(healthy, nu0):
    q, dq = healthy
    pm = ProMP(nu0=nu0).fit(q[:7], dq[:7], tol=0.0, max_iter=200)
    h = np.array(pm.history)
    # tol = 0 runs until an iteration changes nothing at all (or 200 iterations)
    assert pm.iterations >= 8 and h[-1] == h[-2] or pm.iterations == 200
    assert h[-1] > h[0] + 100.0
    # rounding of a ~4e4 objective: 1e-12 relative
    assert np.all(np.diff(h) >= -1e-12 * np.abs(h[1:])), np.diff(h).min()


def test_em_result_is_a_local_maximum_of_the_log_posterior(healthy):
    q, dq = healthy
    pm = ProMP().fit(q[:7], dq[:7], tol=1e-13, max_iter=500)
    best = pm.log_posterior()
    rng = np.random.default_rng(0)
    mu, Sigma, sy = pm.mu.copy(), pm.Sigma.copy(), pm.sigma_y2.copy()
    for _ in range(5):
        pm.mu = mu + 1e-3 * rng.normal(size=mu.size)
        assert pm.log_posterior() < best
        pm.mu = mu
        E = rng.normal(size=Sigma.shape)
        for sign in (1.0, -1.0):
            pm.Sigma = Sigma @ (np.eye(mu.size) + sign * 1e-2 * (E + E.T) / 2)
            pm.Sigma = (pm.Sigma + pm.Sigma.T) / 2
            assert pm.log_posterior() < best
        for scale in (1.01, 0.99):
            pm.Sigma = Sigma * scale
            assert pm.log_posterior() < best
        pm.Sigma = Sigma
        for sign in (1.02, 0.98):
            pm.sigma_y2 = sy * sign
            assert pm.log_posterior() < best
        pm.sigma_y2 = sy


def test_with_sigma_y_to_zero_the_mean_is_the_average_least_squares_weights(healthy):
    q, dq = healthy
    pm = ProMP().fit(q[:7], dq[:7], sigma_y2=np.full(6, 1e-12))
    W = lstsq_weights(q[:7], dq[:7])
    np.testing.assert_allclose(pm.mu, W.mean(0), rtol=0, atol=1e-8)


def test_append_warm_start_reaches_the_cold_fit_in_fewer_iterations(healthy):
    q, dq = healthy
    warm = ProMP().fit(q[:7], dq[:7], tol=1e-14).append(q[7:9], dq[7:9], tol=1e-14)
    cold = ProMP().fit(q[:9], dq[:9], tol=1e-14)
    assert warm.k == cold.k == 9
    np.testing.assert_allclose(warm.mu, cold.mu, rtol=0, atol=1e-8)
    np.testing.assert_allclose(warm.Sigma, cold.Sigma, rtol=0, atol=1e-9)
    np.testing.assert_allclose(warm.sigma_y2, cold.sigma_y2, rtol=1e-6)
    assert warm.iterations < cold.iterations


# -- conditioning -------------------------------------------------------------------------------
def test_conditioning_equals_the_trajectory_space_gaussian_closed_form(fitted):
    z_star, std = 0.4, 1e-3
    obs_q = np.array([0.1, np.nan, 1.2])             # joints 1 and 3 observed, joint 2 free
    obs_v = np.array([np.nan, 0.5, np.nan])           # and the phase velocity of joint 2
    cond = fitted.conditioned(z_star, q=obs_q, dq_dz=obs_v, std=std)
    # oracle: joint Gaussian of (positions at the query phases, observed entries) from Eq. (6)
    z_query = np.linspace(0, 1, 11)
    Hq = np.vstack([fitted.psi(z)[0::2] for z in z_query])          # (11 * 3, Dn)
    Ho = fitted.psi(z_star)[[0, 3, 4]]
    y = np.array([0.1, 0.5, 1.2])
    S_qq = Hq @ fitted.Sigma @ Hq.T
    S_qo = Hq @ fitted.Sigma @ Ho.T
    S_oo = Ho @ fitted.Sigma @ Ho.T + std ** 2 * np.eye(3)
    mean = Hq @ fitted.mu + S_qo @ np.linalg.solve(S_oo, y - Ho @ fitted.mu)
    cov = S_qq - S_qo @ np.linalg.solve(S_oo, S_qo.T)
    tr = cond.trajectory(z_query, noise=False)
    np.testing.assert_allclose(tr["q"].ravel(), mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(tr["q_std"].ravel() ** 2, np.diag(cov), rtol=1e-7, atol=1e-14)
    at = cond.trajectory(z_star, noise=False)
    assert abs(at["q"][0, 0] - 0.1) < 3 * std and abs(at["q"][0, 2] - 1.2) < 3 * std
    assert fitted.trajectory(z_star)["q"][0, 0] != pytest.approx(0.1, abs=0.01)


# -- sampling and files -------------------------------------------------------------------------
def test_samples_have_the_model_mean_and_std(fitted):
    z = np.linspace(0, 1, 9)
    q, qd = fitted.sample(np.random.default_rng(5), 20000, z, duration_s=6.0)
    tr = fitted.trajectory(z, 6.0, noise=False)
    np.testing.assert_allclose(q.mean(0), tr["q"], atol=4 * tr["q_std"].max() / math.sqrt(2e4))
    np.testing.assert_allclose(q.std(0), tr["q_std"], rtol=0.03)
    np.testing.assert_allclose(qd.std(0), tr["qd_std"], rtol=0.03)


def test_save_and_load_round_trip(fitted, tmp_path):
    path = fitted.save(tmp_path / "promp")
    assert path.suffix == ".npz"
    back = ProMP.load(path)
    z = np.linspace(0, 1, 50)
    a, b = fitted.trajectory(z, 6.0), back.trajectory(z, 6.0)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert back.k == 7 and back.log_posterior() == fitted.log_posterior()
    with np.load(path, allow_pickle=False) as data:
        assert "exocosim.promp" in str(data["meta_json"])


def test_bad_input_is_named(fitted, healthy, tmp_path):
    q, dq = healthy
    with pytest.raises(ProMPError, match=r"shape \(k, N_z, 3\)"):
        ProMP().fit(q[:, :, :2], dq[:, :, :2])
    bad = q[:7].copy()
    bad[2, 17, 1] = np.nan
    with pytest.raises(ProMPError, match="demonstration 2, phase point 17, joint 2"):
        ProMP().fit(bad, dq[:7])
    with pytest.raises(ProMPError, match="N_z = 100"):
        ProMP().fit(q[:7], dq[:7]).append(q[7, ::2], dq[7, ::2])
    assert ProMP().fit(q[:7], dq[:7]).fit(q[:7, ::2], dq[:7, ::2]).n_z == 100   # a new grid
    with pytest.raises(ProMPError, match="divisor"):
        ProMP().fit(q[:1], dq[:1])
    with pytest.raises(ProMPError, match=r"phase must lie in \[0, 1\]"):
        fitted.trajectory([0.5, 1.5])
    with pytest.raises(ProMPError, match="nothing observed"):
        fitted.conditioned(0.5)
    with pytest.raises(ValueError, match="not found"):
        ProMP.load(tmp_path / "missing.npz")


# -- F7: held-out demonstrations inside the bands -----------------------------------------------
def coverage(seed, nu0=None):
    demos = [resample(d) for d in healthy_demonstrations(3, 10, seed=seed)]
    q, dq = stack_phase(demos)
    idx = np.random.default_rng(100 + seed).permutation(len(demos))
    train, held = idx[:7], idx[7:]
    pm = ProMP(nu0=nu0).fit(q[train], dq[train])
    return pm.fraction_within(q[held], 1.0), pm.fraction_within(q[held], 2.0)


def test_f7_held_out_demonstrations_within_one_and_two_sigma():
    """7 training demonstrations drawn from 3 synthetic subjects x 10, the other 23 held out;
    mean over 8 independent datasets (one dataset's split is itself a random draw)."""
    c = np.array([coverage(seed) for seed in range(8)])
    one, two = c.mean(0)
    assert abs(one - 0.68) <= 0.10, c
    assert abs(two - 0.95) <= 0.04, c


def test_f7_fails_with_the_proper_inverse_wishart_prior_of_paper_b_md():
    """The measurement behind the default nu0 (planners/promp.py docstring): nu0 = Dn + 2."""
    one, two = np.array([coverage(seed, nu0=47.0) for seed in range(4)]).mean(0)
    assert one < 0.3 and two < 0.5


# -- F8: 43 demonstrations with the ProMP-level oracle ------------------------------------------
def f8_count(delta0_deg, noise_deg=0.0, max_appended=120):
    """Healthy: the 7 demonstrations projected onto the basis (noise-free). Patient: the
    healthy mean plus a smooth offset whose worst joint has RMS ``delta0_deg``. Append the
    patient's demonstration (plus seeded smooth noise) until max_j RMSE(new mean, patient)
    < 2 deg; return the total count of demonstrations in the model (initial 7 included)."""
    q, dq = stack_phase([resample(d) for d in healthy_demonstrations(3, 10, seed=1)][:7])
    z = np.linspace(0, 1, q.shape[1])
    phi, dphi, _ = gaussian_basis(z, 15)
    W = lstsq_weights(q, dq).reshape(7, 3, 15)
    q_h, dq_h = np.einsum("td,kid->kti", phi, W), np.einsum("td,kid->kti", dphi, W)
    w_mean = W.mean(0)
    shape = np.array([np.sin(np.pi * z * (i + 1)) for i in range(3)]).T        # (N_z, 3)
    dw = np.linalg.lstsq(phi, shape, rcond=None)[0].T                          # (3, D)
    rms = np.sqrt(np.mean((phi @ dw.T) ** 2, axis=0))
    dw *= (delta0_deg * DEG * np.array([0.6, 1.0, 0.8]) / rms)[:, None]
    q_p = phi @ (w_mean + dw).T
    dq_p = dphi @ (w_mean + dw).T
    pm = ProMP().fit(q_h, dq_h, tol=1e-12)
    rng = np.random.default_rng(11)
    for _ in range(max_appended):
        noise = np.zeros((2,) + q_p.shape)
        if noise_deg:
            a = rng.normal(0, noise_deg * DEG * math.sqrt(0.5), (4, 3))
            k = np.arange(1, 5) * np.pi
            noise = np.array([np.sin(np.outer(z, k)) @ a, (np.cos(np.outer(z, k)) * k) @ a])
        pm.append(q_p + noise[0], dq_p + noise[1], tol=1e-12)
        if pm.rmse(q_p).max() < 2.0 * DEG:
            return pm.k
    raise AssertionError("no convergence")


@pytest.mark.parametrize("delta0, expected", [(12.0 + 1e-6, 43), (12.1, 43), (12.2856, 43),
                                              (11.999, 42), (12.2858, 44)])
def test_f8_count_is_43_exactly_for_delta0_in_12_to_12_286_noise_free(delta0, expected):
    """7 Delta0 / (7 + k) < 2 deg with k appended: k = 36, i.e. 43 demonstrations including the
    initial 7, exactly for Delta0 in [12, 86/7 = 12.2857...) deg; 42 just below, 44 above."""
    assert 7 * 12.0 / 42 == 2.0 and 7 * (86 / 7) / 43 == pytest.approx(2.0)
    assert f8_count(delta0) == expected


@pytest.mark.slow
def test_f8_count_with_repetition_noise_is_within_two_of_43():
    assert abs(f8_count(12.15, noise_deg=1.0) - 43) <= 2
