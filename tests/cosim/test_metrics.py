"""cosim.metrics against oracles: lag on exact delays and against scipy's group delay of the
Butterworth filters of paper A, band power of sines (A^2 / 2) and white noise (Parseval),
RMSE / RMS / mean / max_abs element by element on vector signals with distinct columns."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy import signal as sps

from cosim import metrics
from cosim.errors import ScenarioError
from cosim.scenario import MetricSpec

DT = 1e-3
FS = 1.0 / DT
#: the paper A evals' windows: 5 s to 15 s of a run at 1 kHz
WINDOW = slice(5000, 15001)


def intention(t: np.ndarray, seed: int) -> np.ndarray:
    """A paper-A-like intention: five sinusoids of random weight and phase in 0.2-0.4 Hz."""
    rng = np.random.default_rng(seed)
    f, ph, w = rng.uniform(0.2, 0.4, 5), rng.uniform(0, 2 * np.pi, 5), rng.uniform(0.5, 1, 5)
    return sum(wk * np.sin(2 * np.pi * fk * t + pk) for wk, fk, pk in zip(w, f, ph))


T_WIN = np.arange(10001) * DT  # a 10 s window


# -- lag -----------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("delay_s", [0.0, 0.001, 0.092, 0.0925, 0.2593, -0.05, 1.5])
def test_lag_of_an_exact_delay(seed, delay_s):
    # a(t) = b(t - d) sampled on the same grid, with an offset a correlation must ignore; the
    # delays include sub-sample ones (0.0925 s, 0.2593 s) and a lead (-0.05 s)
    b = intention(T_WIN, seed)
    a = intention(T_WIN - delay_s, seed) + 0.3
    assert metrics.lag(a, b, DT) == pytest.approx(delay_s, abs=1e-6)
    assert metrics.lag(b, a, DT) == pytest.approx(-delay_s, abs=1e-6)


def _butter_delays(order: int) -> tuple[float, float]:
    """scipy's group delay of the 2 Hz Butterworth low-pass at 0.2, 0.3 and 0.4 Hz (s): its
    smallest and largest value over the intention's band."""
    b, a = sps.butter(order, 2.0, fs=FS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns about its own evaluation near DC
        _, gd = sps.group_delay((b, a), w=[0.2, 0.3, 0.4], fs=FS)
    return float(gd.min() / FS), float(gd.max() / FS)


@pytest.mark.parametrize("order", [3, 5])
@pytest.mark.parametrize("seed", range(6))
def test_lag_of_a_butterworth_output_is_its_group_delay(order, seed):
    # paper A's IIR low-pass (Fig. 8-10) on an intention, read on the evals' window; for a
    # narrow-band signal the correlation peak lies at the filter's delay over the band
    t = np.arange(15001) * DT
    x = intention(t, seed)
    b, a = sps.butter(order, 2.0, fs=FS)
    y = sps.lfilter(b, a, x)
    lo, hi = _butter_delays(order)
    got = metrics.lag(y[WINDOW], x[WINDOW], DT)
    assert 0.99 * lo < got < 1.01 * hi, (got, lo, hi)


def test_lag_with_noise_offsets_small_signals_and_short_windows():
    b = intention(T_WIN, 1)
    a = intention(T_WIN - 0.092, 1)
    # independent noise on a: the peak stays at the delay (it is a correlation coefficient,
    # not a covariance less a norm, whose peak the noise would drag)
    for seed in range(3):
        noisy = a + np.random.default_rng(seed).normal(0.0, 0.3, len(a))
        assert metrics.lag(noisy, b, DT) == pytest.approx(0.092, abs=0.005)
    # a large offset (an angle in encoder counts) and a tiny amplitude change nothing
    assert metrics.lag(a + 1e8, b - 3e7, DT) == pytest.approx(0.092, abs=1e-6)
    assert metrics.lag(1e-4 * a, 1e-4 * b, DT) == pytest.approx(0.092, abs=1e-6)
    # a window of 2^12 samples (no wrap-around of the FFT correlation) and one of 1 s, where
    # the search stops at half the window (overlaps of a few samples correlate perfectly)
    for n in (4096, 1000):
        t = np.arange(n) * DT
        assert metrics.lag(intention(t - 0.05, 2), intention(t, 2), DT) == pytest.approx(
            0.05, abs=1e-6)


def test_lag_outside_the_search_range_is_nan():
    b = intention(T_WIN, 0)
    a = intention(T_WIN - 0.5, 0)
    assert metrics.lag(a, b, DT, max_lag_s=0.3) != metrics.lag(a, b, DT, max_lag_s=0.3)  # NaN
    assert metrics.lag(a, b, DT, max_lag_s=0.6) == pytest.approx(0.5, abs=1e-6)


def test_lag_of_a_constant_signal_is_nan_and_bad_input_is_named():
    b = intention(T_WIN, 0)
    assert math.isnan(metrics.lag(np.full_like(b, 0.2), b, DT))
    with pytest.raises(ValueError, match=r"differ in length \(10001 and 10 samples\)"):
        metrics.lag(b, b[:10], DT)
    with pytest.raises(ValueError, match=r"differ in length \(10 and 10001 samples\)"):
        metrics.lag(b[:10], b, DT)
    for dt in (0.0, -DT):
        with pytest.raises(ValueError, match="lag: dt must be > 0"):
            metrics.lag(b, b, dt)
    with pytest.raises(metrics.WindowTooShort, match="leave no lag to search"):
        metrics.lag(b, b, DT, max_lag_s=DT / 2)


# -- band power ----------------------------------------------------------------------------
@pytest.mark.parametrize("f0", [3.5, 4.37, 5.0, 5.5])
@pytest.mark.parametrize("amplitude", [1e-1, 1e-3])
def test_band_power_of_a_sine_is_half_its_squared_amplitude(f0, amplitude):
    # on top of a large slow intention, as the tremor sits on q in paper A's runs
    x = amplitude * np.sin(2 * np.pi * f0 * T_WIN + 0.4) + 0.4 * intention(T_WIN, 3) + 0.3
    expected = 10 * np.log10(amplitude ** 2 / 2)
    assert metrics.band_power_db(x, DT, (3.0, 6.0)) == pytest.approx(expected, abs=0.02)


def test_band_power_of_a_sine_outside_the_band_is_far_below():
    x = np.sin(2 * np.pi * 8.0 * T_WIN)
    assert metrics.band_power_db(x, DT, (3.0, 6.0)) < 10 * np.log10(0.5) - 60.0


def test_band_power_of_white_noise_follows_parseval():
    # variance s^2 spread evenly over 0..fs/2: the band holds s^2 (hi - lo) / (fs / 2)
    s = 0.1
    x = np.random.default_rng(5).normal(0.0, s, 600_000)
    for lo, hi in [(3.0, 6.0), (10.0, 60.0), (0.0, FS / 2)]:
        got = 10 ** (metrics.band_power_db(x, DT, (lo, hi)) / 10)
        # Welch over 299 half-overlapping 4 s segments: a few % standard error on 3 Hz
        assert got == pytest.approx(s ** 2 * (hi - lo) / (FS / 2), rel=0.06), (lo, hi)
    whole = 10 ** (metrics.band_power_db(x, DT, (0.0, FS / 2)) / 10)
    assert whole == pytest.approx(np.var(x), rel=0.01)


@pytest.mark.parametrize("band,message", [
    ((4.0, 4.2), r"band \[4, 4.2\] Hz holds 1 bin\(s\) of the PSD \(resolution 0.25 Hz"),
    ((4.0, 4.3), r"band \[4, 4.3\] Hz holds 2 bin\(s\)"),
    ((6.0, 3.0), r"band \[6, 3\] Hz must satisfy 0 <= lo < hi <= fs/2 = 500 Hz"),
    ((100.0, 700.0), "must satisfy"),
    ((-1.0, 3.0), "must satisfy"),
    ((3.0, 3.0), "must satisfy"),
])
def test_band_power_bad_band_is_an_error(band, message):
    # on a 10 s window: the scenario's band is wrong, not the window short
    with pytest.raises(ValueError, match=message) as err:
        metrics.band_power_db(np.sin(T_WIN), DT, band)
    assert not isinstance(err.value, metrics.WindowTooShort)


# -- evaluate: element-wise pairing, windows, units ---------------------------------------
def _frame() -> pd.DataFrame:
    """Two 2-vectors whose elements all differ: x = [sin - 0.5, 3 + t], r = [sin + 0.1, 2 t]."""
    t = np.arange(2001) * DT
    df = pd.DataFrame({"x[1]": np.sin(2 * np.pi * t) - 0.5, "x[2]": 3.0 + t,
                       "r[1]": np.sin(2 * np.pi * t) + 0.1, "r[2]": 2.0 * t},
                      index=pd.Index(t, name="t"))
    df.attrs["units"] = {"x[1]": "rad", "x[2]": "N.m", "r[1]": "rad", "r[2]": "N.m"}
    return df


def _values(df: pd.DataFrame, **spec) -> list[float]:
    table = metrics.evaluate(df, [MetricSpec(**spec)])
    return table["value"].tolist()


def test_rmse_pairs_element_i_with_element_i():
    df = _frame()
    t = df.index.to_numpy()
    # closed forms: x1 - r1 = -0.6; x2 - r2 = 3 - t over t = 0..2 s, whose mean square is
    # (sum_k (3 - k h)^2) / n with the sums of k and k^2 (Faulhaber)
    n, N = len(t), len(t) - 1
    s1, s2 = N * (N + 1) / 2, N * (N + 1) * (2 * N + 1) / 6
    ms2 = (9 * n - 6 * DT * s1 + DT ** 2 * s2) / n
    np.testing.assert_allclose(_values(df, kind="rmse", a="x", b="r"), [0.6, math.sqrt(ms2)],
                               rtol=1e-12)
    # a signal against itself is 0 in every element
    assert _values(df, kind="rmse", a="x", b="x") == [0.0, 0.0]


def test_rms_mean_max_abs_per_element_and_window():
    df = _frame()
    # x1 = sin(2 pi t) - 0.5 over whole periods: rms sqrt(1/2 + 1/4), mean -0.5, max |x1| 1.5
    # (at 0.75 s; its largest value is 0.5)
    # x2 = 3 + t on 0.5..1.5 s (both ends inclusive): mean 4, max 4.5, rms from the sums
    t = np.arange(500, 1501) * DT
    ms = 9 + 6 * t.mean() + (t ** 2).mean()
    window = {"start": 0.5, "stop": 1.5}
    # (the first 2000 samples, 0..1.999 s, are two whole periods of x1)
    assert _values(df, kind="rms", a="x[1]", stop=1.999) == pytest.approx([math.sqrt(0.75)],
                                                                          rel=1e-12)
    assert _values(df, kind="rms", a="x[2]", **window) == pytest.approx([math.sqrt(ms)],
                                                                        rel=1e-12)
    mean = _values(df, kind="mean", a="x", stop=1.999)
    assert mean[0] == pytest.approx(-0.5, rel=1e-12)
    assert _values(df, kind="mean", a="x[2]", **window) == pytest.approx([4.0], rel=1e-12)
    assert _values(df, kind="max_abs", a="x", **window) == pytest.approx([1.5, 4.5], rel=1e-12)
    for kind in ("max_abs", "mean", "rms"):
        table = metrics.evaluate(df, [MetricSpec(kind=kind, a="x")])
        assert table["signal"].tolist() == ["x[1]", "x[2]"]
        assert table["unit"].tolist() == ["rad", "N.m"]
    table = metrics.evaluate(df, [MetricSpec(kind="rmse", a="x", b="r")])
    assert table["unit"].tolist() == ["rad", "N.m"] and table["reference"].tolist() == [
        "r[1]", "r[2]"]
    # one sample is enough for the plain statistics; none is an error
    assert metrics.rmse(np.array([3.0]), np.array([-1.0])) == 4.0
    assert metrics.rms(np.array([-2.0])) == 2.0
    with pytest.raises(ValueError, match="rmse: needs at least 1 samples, found 0"):
        metrics.rmse(np.array([]), np.array([]))


def test_lag_and_band_power_through_evaluate():
    t = np.arange(15001) * DT
    df = pd.DataFrame({"q": intention(t, 1), "y": intention(t - 0.092, 1)},
                      index=pd.Index(t, name="t"))
    df.attrs["units"] = {"q": "rad", "y": "rad"}
    table = metrics.evaluate(df, [MetricSpec(kind="lag", a="y", b="q", start=5.0),
                                  MetricSpec(kind="band_power_db", a="q", band=(3.0, 6.0))])
    assert table["value"].iloc[0] == pytest.approx(0.092, abs=1e-6)
    assert table["unit"].tolist() == ["s", "dB re 1 rad^2"]
    assert table["metric"].tolist() == ["lag", "band_power_db"]  # unnamed: the kind
    # a frame that does not start at t = 0 (a loaded excerpt): the step is still 1 ms
    late = df[df.index >= 5.0]
    named = metrics.evaluate(late, [MetricSpec(name="delay", kind="lag", a="y", b="q")])
    assert named["value"].iloc[0] == pytest.approx(0.092, abs=1e-6)
    assert named["metric"].iloc[0] == "delay"
    with pytest.raises(ValueError, match=r"rms: expected a 1-D signal, found shape \(2, 3\)"):
        metrics.rms(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"rms: expected a 1-D signal, found shape \(\)"):
        metrics.rms(np.float64(2.0))


def test_a_metric_that_cannot_be_computed_is_located():
    df = _frame()
    with pytest.raises(ScenarioError, match=r"metrics\[1\] \(tremor\), signal 'x\[1\]': "
                                            r"band_power_db: band \[400, 600\] Hz must"):
        metrics.evaluate(df, [MetricSpec(kind="rms", a="x"),
                              MetricSpec(name="tremor", kind="band_power_db", a="x",
                                         band=(400.0, 600.0))])


def test_a_window_too_short_gives_nan_and_a_warning(caplog):
    # 0.3 s: 300 samples, PSD bins 3.3 Hz apart; a short trial run still gets its report
    df = _frame().iloc[:300]
    table = metrics.evaluate(df, [MetricSpec(name="tremor", kind="band_power_db", a="x[1]",
                                             band=(3.0, 6.0)),
                                  MetricSpec(kind="rms", a="x[1]")])
    assert math.isnan(table["value"].iloc[0]) and table["unit"].iloc[0] == "dB re 1 rad^2"
    assert table["value"].iloc[1] > 0
    assert "metrics[0] (tremor), signal 'x[1]': band_power_db" in caplog.text
    assert "lengthen the window" in caplog.text


def test_unrecorded_or_mismatched_signals_are_named():
    df = _frame()
    # the names recorded for that component are listed, not the others
    df["y[1]"] = 0.0
    with pytest.raises(ScenarioError, match=r"metric signal 'x\.q' was not recorded; "
                                            r"recorded: x\[1\], x\[2\]$"):
        metrics.evaluate(df, [MetricSpec(kind="rms", a="x.q")])
    # an unknown component: the first ten recorded names
    wide = pd.DataFrame({f"c{i}.y": [0.0, 1.0] for i in range(12)})
    with pytest.raises(ScenarioError, match=r"recorded: c0.y, .*, c9.y$"):
        metrics.evaluate(wide, [MetricSpec(kind="rms", a="z.y")])
    for a, b, na, nb in (("x", "r[1]", 2, 1), ("r[2]", "x", 1, 2)):
        with pytest.raises(ScenarioError, match=f"'{a}' has {na} elements, '{b}' has {nb}"
                           .replace("[", r"\[").replace("]", r"\]")):
            metrics.evaluate(df, [MetricSpec(kind="rmse", a=a, b=b)])
