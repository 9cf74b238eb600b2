"""Gamma^-1 relative to the known parameters, and adaptation restricted to named ones."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.adaptive import AdaptiveController
from plant.wrist import WristModel


def test_nominal_scaling_and_subset():
    names = WristModel().parameter_names()
    p = WristModel().parameters()
    c = AdaptiveController({"Gamma_inv": 2.0, "Gamma_scaling": "nominal",
                            "adapt_parameters": ["hand_Iyy", "K_fe", "hand_mcy"]})
    expected = np.zeros(len(names))
    for n in ("hand_Iyy", "K_fe", "hand_mcy"):
        i = names.index(n)
        expected[i] = 2.0 * (p[i] ** 2 if p[i] != 0 else 1e-8)
    np.testing.assert_allclose(np.diag(c.Gamma_inv), expected, rtol=1e-15)
    assert np.count_nonzero(c.Gamma_inv - np.diag(np.diag(c.Gamma_inv))) == 0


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
