"""Gamma^-1 relative to the known parameters, and adaptation restricted to named ones."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.adaptive import AdaptiveController
from plant.wrist import WristModel


def test_nominal_scaling_adapts_relative_parameters_of_the_named_subset():
    # Oracle: "nominal" means Eq. (11b) with Gamma^-1 = g I acting on the parameters relative
    # to the known ones, theta_i = p_i / s_i (s_i = |p_known_i|, 1e-4 where p_known_i = 0, as
    # documented). In theta the regressor is diag(s) J_p, so one Euler step of the law moves
    # theta by -T g P diag(s) J_p xi (P: the named parameters), i.e. p by s times that.
    m = WristModel()
    names, p_known = list(m.parameter_names()), m.parameters()
    chosen = ("hand_Iyy", "K_fe", "hand_mcy")  # hand_mcy is 0 in the known model
    g, T, K1 = 2.0, 0.004, 4.0
    c = AdaptiveController({"Gamma_inv": g, "Gamma_scaling": "nominal", "K1": K1,
                            "adapt_parameters": list(chosen)}, period_s=T)
    c.reset()
    q, qd = np.array([0.05, 0.3]), np.array([0.2, -0.1])
    r, rd, rdd = np.array([0.02, 0.25]), np.array([0.1, 0.05]), np.array([-0.3, 0.4])
    for _ in range(2):  # p_hat is the estimate each step uses: after step 2, step 1's update
        c.q.v[:], c.qd.v[:], c.r.v[:], c.rd.v[:], c.rdd.v[:] = q, qd, r, rd, rdd
        c.step(0.0)
    eps, eps_d = q - r, qd - rd
    xi, zeta, zeta_d = eps_d + K1 * eps, rd - K1 * eps, rdd - K1 * eps_d      # Eq. (12b)
    J = m.regressor(q, qd, zeta, zeta_d)                                      # Eq. (13)
    s = np.where(p_known != 0.0, np.abs(p_known), 1e-4)
    P = np.array([n in chosen for n in names], dtype=float)
    d_theta = -T * g * P * ((s[:, None] * J) @ xi)                            # Eq. (11b)
    # p_hat = p_known + p_tilde_hat is rounded to the ulp of p_known: compare to a few ulps
    err = np.abs((c.p_hat_out.v - p_known) - s * d_theta)
    assert np.all(err <= 4 * np.spacing(np.abs(p_known)) + 1e-12 * np.abs(s * d_theta)), err
    moved = {n for n, d in zip(names, c.p_hat_out.v - p_known) if d != 0.0}
    assert moved == set(chosen)


def test_unknown_parameter_name_is_an_error():
    with pytest.raises(ValueError, match="has no parameter hand_Iqq"):
        AdaptiveController({"adapt_parameters": ["hand_Iqq"]})


def test_share_scales_the_model_based_torque():
    from controllers.adaptive import ModelBasedPD

    rng = np.random.default_rng(3)
    full = ModelBasedPD({"R": 0.1})
    half = ModelBasedPD({"R": 0.1, "share": 0.4})
    m = WristModel()
    for blk in (full, half):
        blk.reset()
    q, qd = np.array([0.05, 0.3]), np.array([0.2, -0.1])
    r, rd, rdd = rng.normal(size=2) * 0.1, rng.normal(size=2) * 0.1, rng.normal(size=2)
    for blk in (full, half):
        blk.q.v[:], blk.qd.v[:], blk.r.v[:], blk.rd.v[:], blk.rdd.v[:] = q, qd, r, rd, rdd
        blk.step(0.0)
    K1 = 4.0
    eps, eps_d = q - r, qd - rd
    zeta, zeta_d, xi = rd - K1 * eps, rdd - K1 * eps_d, eps_d + K1 * eps
    model_part = m.M(q) @ zeta_d + m.C(q, qd) @ zeta + m.h(q, qd)
    np.testing.assert_allclose(full.u2.v, model_part - 0.1 * xi, rtol=1e-12)
    np.testing.assert_allclose(half.u2.v, 0.4 * model_part - 0.1 * xi, rtol=1e-12)
    with pytest.raises(ValueError, match="share"):
        ModelBasedPD({"share": 0.0})
