"""The adaptive controller's protections (issue 15): the command before the torque limit, the
anti-windup, the projection of the estimates, and the BMFLC's leakage and band-pass, each
against a hand computation; and the numba step against the numpy step with all of them on."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, lfilter

from controllers.adaptive import AdaptiveController
from controllers.bmflc import HarmonicCompensator, band_frequencies

from .test_adaptive_numba import FIG8, FIG9, compare, feed, pair, random_inputs

T = 0.004


def step(ctrl, vals, t):
    feed([ctrl], vals, t)
    return ctrl


def test_command_before_the_limit_and_anti_windup():
    """tau_cmd is J_ue^-T u2; tau its clip. On a clipped step nothing learns (p_tilde_hat and
    the BMFLC weights keep their values); on an unclipped one both change; with
    freeze_when_saturated false they learn on clipped steps too."""
    params = {**FIG9, "tau_max_nm": 0.25, "Gamma_bmflc_inv": 2.0, "backend": "numpy"}
    ctrl = AdaptiveController(params)
    free = AdaptiveController({**params, "freeze_when_saturated": False})
    n_clip = n_free = 0
    for k, vals in enumerate(random_inputs(300, seed=11, raw=True)):
        p0, w0 = ctrl.p_tilde.copy(), ctrl.W.copy()
        step(ctrl, vals, k * T)
        step(free, vals, k * T)
        cmd = ctrl.tau_cmd.v
        J = ctrl.model.J_ue(ctrl.q.v)
        np.testing.assert_allclose(J.T @ cmd, ctrl.u2.v, rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(ctrl.tau.v, np.clip(cmd, -0.25, 0.25))
        if np.any(np.abs(cmd) > 0.25):
            n_clip += 1
            np.testing.assert_array_equal(ctrl.p_tilde, p0)
            np.testing.assert_array_equal(ctrl.W, w0)
        else:
            n_free += 1
            assert not np.array_equal(ctrl.p_tilde, p0) and not np.array_equal(ctrl.W, w0)
    assert n_clip > 20 and n_free > 20
    assert not np.array_equal(free.p_tilde, ctrl.p_tilde)


def test_projection_keeps_the_estimates_in_their_bounds_and_is_eq11b_inside():
    lo, hi = 0.9, 1.2
    bounded = AdaptiveController({**FIG8, "Gamma_inv": 50.0, "p_bounds_rel": [lo, hi],
                                  "backend": "numpy"})
    plain = AdaptiveController({**FIG8, "Gamma_inv": 50.0, "backend": "numpy"})
    pk = bounded.p_known
    adapted = np.flatnonzero(np.diag(bounded.Gamma_inv))
    hit = False
    for k, vals in enumerate(random_inputs(400, seed=12)):
        step(bounded, vals, k * T)
        step(plain, vals, k * T)
        p = pk + bounded.p_tilde
        assert np.all(p[adapted] >= lo * pk[adapted] - 1e-15)
        assert np.all(p[adapted] <= hi * pk[adapted] + 1e-15)
        inside = np.all((p[adapted] > lo * pk[adapted]) & (p[adapted] < hi * pk[adapted]))
        if not hit and inside:                         # until a bound is hit: plain Eq. (11b)
            np.testing.assert_array_equal(bounded.p_tilde, plain.p_tilde)
        hit = hit or not inside
    assert hit
    pl = plain.p_known + plain.p_tilde
    assert np.any((pl[adapted] < lo * pk[adapted]) | (pl[adapted] > hi * pk[adapted]))


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError, match=r"(?s)p_bounds_rel.*0 <= lo <= 1 <= hi"):
        AdaptiveController({**FIG8, "p_bounds_rel": [1.2, 2.0]})


def test_leakage_decays_the_weights_geometrically():
    comp = HarmonicCompensator(band_frequencies(3.0, 6.0, 1.0), 2, 0.5, T, 2.5)
    comp.W[:] = np.random.default_rng(0).normal(size=comp.W.shape)
    w0 = comp.W.copy()
    for k in range(100):
        comp.torque(k * T)
        comp.update(np.zeros(2))
    np.testing.assert_allclose(comp.W, (1 - T * 2.5) ** 100 * w0, rtol=1e-12)
    with pytest.raises(ValueError, match=r"1 - T sigma"):
        HarmonicCompensator(band_frequencies(3.0, 6.0, 1.0), 2, 0.5, T, 300.0)


def test_band_pass_is_scipys_butterworth():
    comp = HarmonicCompensator(band_frequencies(3.0, 6.0, 1.0), 2, 0.5, T,
                               band_hz=(3.0, 6.0))
    x = np.random.default_rng(1).normal(size=(500, 2))
    y = np.array([comp.filter(xk).copy() for xk in x])
    b, a = butter(1, [3.0, 6.0], "bandpass", fs=1 / T)
    np.testing.assert_allclose(y, lfilter(b, a, x, axis=0), rtol=1e-10, atol=1e-13)


VARIANTS = {
    "all_protections": {**FIG9, "tau_max_nm": 0.06, "bmflc_leakage_per_s": 0.4,
                        "bmflc_input_band_hz": (3.0, 6.0), "p_bounds_rel": [0.9, 1.1],
                        "Gamma_inv": 20.0, "Gamma_bmflc_inv": 1.5},
    "no_freeze": {**FIG9, "tau_max_nm": 0.06, "freeze_when_saturated": False,
                  "p_bounds_rel": [0.5, 2.0]},
}


@pytest.mark.parametrize("name", VARIANTS)
def test_numba_equals_numpy_with_the_protections(name):
    ctrls = pair(VARIANTS[name])
    for k, vals in enumerate(random_inputs(1500, seed=13, raw=True)):
        feed(ctrls, vals, k * T)
        compare(ctrls)
    close = ctrls[0]
    assert np.any(np.abs(close.tau_cmd.v) > 0.0) and np.max(np.abs(close.W)) > 0.0
    np.testing.assert_array_equal(ctrls[1].bm.zi == 0.0, close.bm.zi == 0.0)
