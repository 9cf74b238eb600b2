"""sensor_filter FMU: Butterworth design and filtering against scipy, noise, quantization,
pass-through, step-size and parameter checks, reset and independent instances."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss
from fmpy.fmi1 import FMICallException

H = 1e-3
OUTS2 = ["y[1]", "y[2]", "dy[1]", "dy[2]"]


@pytest.fixture(params=["2.0", "3.0"])
def sensor(request, signal_fmu):
    return signal_fmu("sensor_filter", request.param)


def _walk(steps: int, seed: int = 0, channels: int = 2) -> np.ndarray:
    """A random-walk measured angle around 0.3 rad (a test input, not a fixture of the FMU)."""
    rng = np.random.default_rng(seed)
    return 0.3 + np.cumsum(0.01 * rng.standard_normal((steps, channels)), axis=0)


def _inputs(u: np.ndarray) -> dict[str, np.ndarray]:
    return {f"u[{c + 1}]": u[:, c] for c in range(u.shape[1])}


def _coefficients(d, order: int) -> tuple[np.ndarray, np.ndarray]:
    b = d.get([f"filter_b[{i}]" for i in range(1, 10)])
    a = d.get([f"filter_a[{i}]" for i in range(1, 10)])
    assert np.all(b[order + 1:] == 0) and np.all(a[order + 1:] == 0)
    return b[: order + 1], a[: order + 1]


@pytest.mark.parametrize("order", range(1, 9))
@pytest.mark.parametrize("cutoff_hz,step_s", [(2.0, 1e-3), (0.5, 1e-3), (40.0, 4e-3),
                                              (240.0, 1e-3)])
def test_coefficients_match_scipy_butter(signal_fmu, open_fmu, order, cutoff_hz, step_s):
    d = open_fmu(signal_fmu("sensor_filter", "2.0"))
    d.setup({"order": order, "cutoff_hz": cutoff_hz, "step_s": step_s})
    b, a = _coefficients(d, order)
    b_ref, a_ref = ss.butter(order, cutoff_hz, fs=1.0 / step_s)
    np.testing.assert_allclose(b, b_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a, a_ref, rtol=0, atol=1e-9)
    # relative agreement too, since b is tiny for a low cutoff
    np.testing.assert_allclose(b, b_ref, rtol=1e-9)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_output_matches_lfilter(sensor, open_fmu, run_fmu, order):
    d = open_fmu(sensor)
    d.setup({"order": order, "cutoff_hz": 2.0})
    u = _walk(4000)
    out = run_fmu(d, _inputs(u), OUTS2, H, len(u))
    b, a = ss.butter(order, 2.0, fs=1.0 / H)
    for c in range(2):
        ref = ss.lfilter(b, a, u[:, c], zi=ss.lfilter_zi(b, a) * u[0, c])[0]
        # lfilter runs the single transfer function, whose own rounding error grows with the
        # order (~1e-10 at order 3, ~1e-8 at 4): orders >= 4 are compared with sosfilt below
        np.testing.assert_allclose(out[:, c], ref, rtol=0, atol=1e-8)


@pytest.mark.parametrize("order", range(1, 9))
def test_output_matches_sosfilt_for_every_order(sensor, open_fmu, run_fmu, order):
    d = open_fmu(sensor)
    d.setup({"order": order, "cutoff_hz": 2.0})
    u = _walk(3000, seed=order)
    out = run_fmu(d, _inputs(u), OUTS2, H, len(u))
    sos = ss.butter(order, 2.0, fs=1.0 / H, output="sos")
    for c in range(2):
        ref = ss.sosfilt(sos, u[:, c], zi=ss.sosfilt_zi(sos) * u[0, c])[0]
        np.testing.assert_allclose(out[:, c], ref, rtol=0, atol=1e-10)
        # the derivative is the backward difference of the filtered signal, 0 at the start
        dref = np.concatenate([[0.0], np.diff(ref) / H])
        np.testing.assert_allclose(out[:, 2 + c], dref, rtol=0, atol=1e-6)


def test_zero_initial_state_matches_lfilter_from_rest(sensor, open_fmu, run_fmu):
    d = open_fmu(sensor)
    d.setup({"filter_init": 0, "order": 3, "cutoff_hz": 5.0})
    u = _walk(2000)
    out = run_fmu(d, _inputs(u), OUTS2, H, len(u))
    b, a = ss.butter(3, 5.0, fs=1.0 / H)
    np.testing.assert_allclose(out[:, 0], ss.lfilter(b, a, u[:, 0]), rtol=0, atol=1e-9)


def test_pass_through_is_exact(sensor, open_fmu, run_fmu):
    d = open_fmu(sensor)
    d.setup({"filter_on": False, "noise": 0})
    u = _walk(500)
    out = run_fmu(d, _inputs(u), OUTS2, H, len(u))
    assert np.array_equal(out[:, :2], u)
    np.testing.assert_allclose(out[1:, 2:], np.diff(u, axis=0) / H, rtol=1e-12, atol=0)
    assert np.all(out[0, 2:] == 0.0)


def test_white_noise_statistics_and_seeds(sensor, open_fmu, run_fmu):
    std = 0.002
    zeros = {"u[1]": np.zeros(20000), "u[2]": np.zeros(20000)}

    def noise(seed: int) -> np.ndarray:
        d = open_fmu(sensor, name=f"s{seed}")
        d.setup({"filter_on": False, "noise": 1, "noise_std": std, "seed": seed})
        return run_fmu(d, zeros, ["y[1]", "y[2]"], H, 20000)

    a, b, c = noise(7), noise(7), noise(8)
    assert np.array_equal(a, b)
    assert not np.any(a == c)
    for x in (a[:, 0], a[:, 1], c[:, 0]):
        # sample std of 20000 Gaussian samples: relative standard error 0.5 %
        assert abs(np.std(x) / std - 1.0) < 0.03
        assert abs(np.mean(x)) < 4 * std / np.sqrt(len(x))
    # channels are independent streams
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.05
    # white: no correlation between neighbouring samples
    assert abs(np.corrcoef(a[1:, 0], a[:-1, 0])[0, 1]) < 0.05


def _designed_noise_psd(std: float, corner_hz: float, f: np.ndarray) -> np.ndarray:
    """One-sided PSD of the band-limited noise as designed: unit white noise through scipy's
    2nd-order Butterworth high-pass at the corner, scaled to standard deviation ``std``."""
    b, a = ss.butter(2, corner_hz, btype="high", fs=1.0 / H)
    impulse = ss.lfilter(b, a, np.r_[1.0, np.zeros(2 ** 16 - 1)])
    gain2 = std ** 2 / np.sum(impulse ** 2)  # unit variance after the filter, then std^2
    _, resp = ss.freqz(b, a, worN=f, fs=1.0 / H)
    return gain2 * np.abs(resp) ** 2 * 2 * H


def test_band_limited_noise_has_the_designed_high_pass_spectrum(sensor, open_fmu, run_fmu):
    d = open_fmu(sensor)
    std, corner = 0.001, 10.0
    d.setup({"filter_on": False, "noise": 2, "noise_std": std, "noise_corner_hz": corner,
             "seed": 3})
    steps = 60000
    y = run_fmu(d, {"u[1]": np.zeros(steps), "u[2]": np.zeros(steps)}, ["y[1]"], H, steps)[:, 0]
    y = y[1000:]  # past the start-up of the high-pass
    f, p = ss.welch(y, fs=1.0 / H, nperseg=4096)
    ref = _designed_noise_psd(std, corner, f)
    # the spectrum, averaged over octaves (20-1000 bins x 27 segments each), follows the
    # design within 1 dB from half the corner (-12 dB) to near Nyquist; the 0.1 Hz corner of
    # nearly white noise is 5 dB off in the lowest octave
    edges = [5.0, 10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 480.0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        ratio_db = 10 * np.log10(p[sel].mean() / ref[sel].mean())
        assert abs(ratio_db) < 1.0, (lo, hi, ratio_db)
    # under 1 % of the power below the corner (white noise has 2 %, the design 0.27 %)
    below = p[f < corner].sum() / p.sum()
    designed = ref[f < corner].sum() / ref.sum()
    assert below < 0.01
    assert below == pytest.approx(designed, rel=0.3)
    assert abs(np.std(y) / std - 1.0) < 0.03


def test_quantization_in_encoder_counts(sensor, open_fmu, run_fmu):
    d = open_fmu(sensor)
    counts = 4096
    d.setup({"filter_on": False, "quantization_counts": counts})
    u = _walk(1000)
    out = run_fmu(d, _inputs(u), ["y[1]", "y[2]"], H, len(u))
    q = 2 * np.pi / counts
    np.testing.assert_allclose(out, q * np.floor(u / q + 0.5), rtol=0, atol=1e-15)
    assert np.max(np.abs(out - u)) <= q / 2 + 1e-15


def test_step_other_than_step_s_fails_with_message(sensor, open_fmu):
    d = open_fmu(sensor)
    d.setup({"step_s": 0.001})
    d.step(0.0, 0.001)
    with pytest.raises(FMICallException):
        d.step(0.001, 0.004)
    assert "step_s = 0.001" in d.log_text()
    assert "0.004" in d.log_text()


@pytest.mark.parametrize("params,expected", [
    ({"order": 0}, "parameter order = 0 is out of range"),
    ({"order": 9}, "parameter order = 9 is out of range"),
    ({"cutoff_hz": 600.0}, "cutoff_hz = 600 Hz is not below the Nyquist frequency 500 Hz"),
    ({"cutoff_hz": 0.0}, "parameter cutoff_hz = 0 Hz is out of range: it must be > 0"),
    ({"cutoff_hz": float("nan")}, "parameter cutoff_hz = nan Hz is out of range"),
    ({"noise_std": -1.0}, "parameter noise_std = -1 rad is out of range: it must be >= 0"),
    ({"noise": 3}, "parameter noise = 3 is out of range"),
    ({"noise": 2, "noise_corner_hz": 800.0}, "noise_corner_hz = 800 Hz is not below"),
    ({"step_s": -0.001}, "parameter step_s = -0.001 s"),
    ({"quantization_counts": -5}, "parameter quantization_counts = -5 is out of range"),
    ({"n": 3}, "this FMU was built for n = 2 channels"),
])
def test_bad_parameter_fails_initialization_with_message(sensor, open_fmu, params, expected):
    d = open_fmu(sensor)
    with pytest.raises(FMICallException):
        d.setup(params)
    assert expected in d.log_text()
    # the instance survives: reset, fix, initialize again
    d.reset()
    d.setup({})
    d.step(0.0, H)


def test_fixed_parameter_and_output_cannot_be_set_while_stepping(sensor, open_fmu):
    d = open_fmu(sensor)
    d.setup({})
    with pytest.raises(FMICallException):
        d.set({"order": 4})
    assert "parameter 'order' is fixed" in d.log_text()
    with pytest.raises(FMICallException):
        d.set({"y[1]": 1.0})
    assert "'y[1]'" in d.log_text() and "causality output" in d.log_text()


def test_reset_returns_to_the_start(sensor, open_fmu, run_fmu):
    d = open_fmu(sensor)
    params = {"noise": 1, "noise_std": 0.01, "seed": 5, "order": 2}
    u = _walk(300)
    d.setup(params)
    first = run_fmu(d, _inputs(u), OUTS2, H, len(u))
    d.reset()
    assert d.get_int("order") == 3  # start value again
    d.setup(params)
    again = run_fmu(d, _inputs(u), OUTS2, H, len(u))
    assert np.array_equal(first, again)


def test_instances_are_independent(sensor, open_fmu, run_fmu):
    u = _walk(400)
    alone = {}
    for seed in (1, 2):
        d = open_fmu(sensor, name=f"alone{seed}")
        d.setup({"noise": 1, "noise_std": 0.01, "seed": seed})
        alone[seed] = run_fmu(d, _inputs(u), OUTS2, H, len(u))
    a, b = open_fmu(sensor, name="a"), open_fmu(sensor, name="b")
    a.setup({"noise": 1, "noise_std": 0.01, "seed": 1})
    b.setup({"noise": 1, "noise_std": 0.01, "seed": 2})
    out_a, out_b = np.empty_like(alone[1]), np.empty_like(alone[2])
    for k in range(len(u)):  # interleaved
        for d, out in ((a, out_a), (b, out_b)):
            d.set({"u[1]": u[k, 0], "u[2]": u[k, 1]})
            d.step(k * H, H)
            out[k] = d.get(OUTS2)
    assert np.array_equal(out_a, alone[1]) and np.array_equal(out_b, alone[2])


def test_three_channel_build(signal_fmu, open_fmu, run_fmu):
    d = open_fmu(signal_fmu("sensor_filter", "2.0", n=3))
    assert d.vars["n"].start in ("3", 3)
    d.setup({"n": 3})
    u = _walk(1000, channels=3)
    out = run_fmu(d, _inputs(u), ["y[1]", "y[2]", "y[3]"], H, len(u))
    sos = ss.butter(3, 2.0, fs=1.0 / H, output="sos")
    for c in range(3):
        ref = ss.sosfilt(sos, u[:, c], zi=ss.sosfilt_zi(sos) * u[0, c])[0]
        np.testing.assert_allclose(out[:, c], ref, rtol=0, atol=1e-10)
