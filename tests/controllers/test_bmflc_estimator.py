"""Standalone BMFLC (LMS, Veluvolu & Ang 2011): the recursion against a plain loop written here,
tracking of a synthetic 3-6 Hz quasi-periodic tremor, amplitude recovery, block and errors."""

from __future__ import annotations

import numpy as np
import pytest

from controllers._common import ControllerConfigError
from controllers.bmflc import BMFLC, BMFLCBlock, band_frequencies

FS = 1000.0


def quasi_periodic_tremor(t, seed=3, n=5, band=(3.0, 6.0)):
    """Sum of sines at random off-grid frequencies in the band with a slow amplitude envelope."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(*band, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    a = rng.uniform(0.5, 1.0, n)
    env = 1.0 + 0.3 * np.sin(2 * np.pi * 0.15 * t)[:, None]
    return (a * env * np.sin(2 * np.pi * f * t[:, None] + ph)).sum(axis=1)


def test_band_frequencies_include_both_ends():
    f = band_frequencies(3.0, 6.0, 0.1)
    assert f.size == 31
    assert f[0] == 3.0 and abs(f[-1] - 6.0) < 1e-12
    np.testing.assert_allclose(np.diff(f), 0.1, rtol=1e-12)


def test_lms_recursion_matches_a_plain_loop():
    t = np.arange(2000) / FS
    s = quasi_periodic_tremor(t)
    est = BMFLC(3.0, 6.0, 0.1, mu=0.01)
    y = est.run(t, s)
    # the recursion written out scalar by scalar
    f = 3.0 + 0.1 * np.arange(31)
    w = np.zeros(62)
    y_ref = np.zeros_like(s)
    for k, tk in enumerate(t):
        x = np.concatenate([np.sin(2 * np.pi * f * tk), np.cos(2 * np.pi * f * tk)])
        y_ref[k] = w @ x
        w = w + 2 * 0.01 * x * (s[k] - y_ref[k])
    np.testing.assert_allclose(y, y_ref, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(est.w[0], w, rtol=1e-11, atol=1e-12)


def test_tracks_a_quasi_periodic_tremor():
    t = np.arange(0, 20, 1 / FS)
    s = np.stack([quasi_periodic_tremor(t, seed=3), quasi_periodic_tremor(t, seed=11)], axis=1)
    y = BMFLC(mu=0.01, n_ch=2).run(t, s)
    after = t >= 2.0
    ratio = np.mean((s - y)[after] ** 2, axis=0) / np.mean(s[after] ** 2, axis=0)
    assert np.all(ratio < 1e-2), ratio          # measured about 1e-3 (-30 dB)


def test_recovers_the_amplitude_of_an_on_grid_sine():
    t = np.arange(0, 40, 1 / FS)
    s = 0.7 * np.sin(2 * np.pi * 4.5 * t + 0.4)
    est = BMFLC(mu=0.0005)
    est.run(t, s)
    amp = est.amplitudes()[0]
    i = int(np.argmin(np.abs(est.basis.frequencies_hz - 4.5)))
    assert abs(amp[i] - 0.7) < 0.03               # measured 0.688 (slow LMS convergence)
    assert np.delete(amp, i).max() < 0.01


def test_block_equals_the_estimator():
    blk = BMFLCBlock({"n_ch": 2, "mu_lms": 0.005})
    est = BMFLC(mu=0.005, n_ch=2)
    blk.reset()
    t = np.arange(500) / FS
    s = np.stack([quasi_periodic_tremor(t, 1), quasi_periodic_tremor(t, 2)], axis=1)
    for k, tk in enumerate(t):
        blk.s.v[:] = s[k]
        blk.step(float(tk))
        y = est.update(float(tk), s[k])
        np.testing.assert_array_equal(blk.s_hat.v, y)
        np.testing.assert_allclose(blk.e.v, s[k] - y)
    assert blk.s_hat.unit == "rad" and blk.period_s == 0.001


@pytest.mark.parametrize("kwargs, match", [
    ({"mu": 0.05}, "LMS is unstable for mu >= 1/n_f"),
    ({"mu": -1.0}, "mu: must be > 0"),
    ({"f_low_hz": 6.0, "f_high_hz": 3.0}, "expected 0 < f_low < f_high"),
    ({"step_hz": 0.0}, "step: must be > 0"),
    ({"n_ch": 0}, "n_ch: must be >= 1"),
])
def test_bad_estimator_parameters(kwargs, match):
    with pytest.raises(ControllerConfigError, match=match):
        BMFLC(**kwargs)


def test_bad_block_parameters():
    from pydantic import ValidationError
    with pytest.raises(ControllerConfigError, match="Nyquist frequency 500 Hz"):
        BMFLCBlock({"f_low_hz": 400.0, "f_high_hz": 600.0, "mu_lms": 1e-4})
    with pytest.raises(ValidationError, match="f_low_hz < f_high_hz"):
        BMFLCBlock({"f_low_hz": 6.0, "f_high_hz": 3.0})
    with pytest.raises(ValidationError, match="mu"):
        BMFLCBlock({"mu": 0.01})
    with pytest.raises(ValidationError, match=r"mu_lms must be in \(0, 1/n_f = 0.03226\) with "
                                              r"31 frequencies"):
        BMFLCBlock({"mu_lms": 0.05})
    assert BMFLCBlock.Params.tunable_fields() == ("mu_lms",)
    blk = BMFLCBlock()
    with pytest.raises(ValueError, match="'step_hz' is fixed during a run; tunable: mu_lms"):
        blk.set_parameter("step_hz", 0.2)
    assert blk.p.step_hz == 0.1
    with pytest.raises(ValidationError, match="mu_lms must be in"):
        blk.set_parameter("mu_lms", 0.5)
    assert blk.p.mu_lms == 0.01 and blk.est.mu == 0.01     # a refused value changes nothing
    blk.set_parameter("mu_lms", 0.002)
    assert blk.est.mu == 0.002
