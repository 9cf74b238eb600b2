"""Numbers computed from recorded signals: RMSE, RMS, lag, band power, mean, max, and the
fraction of time a command exceeds a limit (``clip_fraction``).

Each function takes plain numpy arrays sampled at a uniform step; :func:`evaluate` applies the
scenario's ``metrics:`` list to a run's DataFrame. A vector name (``planner.r``) expands to its
elements (``planner.r[1]``, ...), one row each.

Units: a metric of two signals (rmse, lag) is computed in the unit of ``a``; ``b`` is
converted into it first (RMSE of a deg signal against a rad signal comes out in deg, right),
and two signals of different quantities (rad against N.m) are refused with both named.
"""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
from scipy import signal as sps

from . import units as _units
from .errors import ScenarioError, UnitError

log = logging.getLogger(__name__)


class WindowTooShort(ValueError):
    """The window holds too few samples for the metric: :func:`evaluate` reports NaN and a
    warning for it (a short trial run), where other bad input is an error."""


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """Root-mean-square of ``a - b`` (two signals of one length)."""
    a, b = _pair(a, b, "rmse", min_len=1)
    return float(np.sqrt(np.mean((a - b) ** 2)))


def rms(a: np.ndarray) -> float:
    a = _signal(a, "rms", min_len=1)
    return float(np.sqrt(np.mean(a ** 2)))


def lag(a: np.ndarray, b: np.ndarray, dt: float, max_lag_s: float = 2.0) -> float:
    """Delay of ``a`` behind ``b`` in seconds (positive: ``a`` lags).

    The lag maximises the correlation coefficient of the overlapping parts, ``a[k + tau]``
    against ``b[k]``, each part with its own mean and norm; a parabola through the peak and its
    two neighbours gives the sub-sample part. Normalising per overlap matters: the plain
    cross-correlation sum shrinks with the overlap (a triangular taper), which pulls its peak
    toward zero lag, by up to the whole delay on windows a few periods long (a 92 ms delay of
    a 0.2-0.4 Hz signal read 0-87 ms on 10 s windows). The search covers
    ``|tau| <= max_lag_s`` and at most half the window, so every overlap holds at least half
    the samples.

    Returns NaN when the peak lies on the edge of the search range (no delay found inside it)
    or a signal is constant over an overlap (no correlation defined).
    """
    a, b = _pair(a, b, "lag")
    if not dt > 0:
        raise ValueError(f"lag: dt must be > 0 s, found {dt!r}")
    n = len(a)
    m = min(int(max_lag_s / dt), n // 2)
    if m < 1:
        raise WindowTooShort(f"lag: {n} samples leave no lag to search (max_lag_s = "
                             f"{max_lag_s:g} s, dt = {dt:g} s); use a longer window")
    rho = _overlap_correlation(a - a.mean(), b - b.mean(), m)
    i = int(np.nanargmax(rho)) if np.isfinite(rho).any() else -1
    if i <= 0 or i >= len(rho) - 1 or not np.isfinite(rho[i - 1:i + 2]).all():
        return float("nan")
    y0, y1, y2 = rho[i - 1], rho[i], rho[i + 1]
    denom = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / denom if denom < 0 else 0.0
    return float((i - m + shift) * dt)


def _overlap_correlation(a: np.ndarray, b: np.ndarray, m: int) -> np.ndarray:
    """Correlation coefficient of ``a[k + tau]`` with ``b[k]`` over their overlap, for
    ``tau = -m..m``: the cross sums by FFT, each overlap's sums and sums of squares from
    cumulative sums (O(n log n) in all)."""
    n = len(a)
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    xc = np.fft.irfft(np.fft.rfft(a, nfft) * np.conj(np.fft.rfft(b, nfft)), nfft)
    tau = np.arange(-m, m + 1)
    sab = np.concatenate([xc[-m:], xc[:m + 1]])  # sum_k a[k + tau] b[k]
    pos, neg = np.maximum(tau, 0), np.maximum(-tau, 0)
    # the overlap: a[pos : n - neg] against b[neg : n - pos]
    cnt = n - np.abs(tau)
    sa, saa = _window_sums(a, pos, n - neg)
    sb, sbb = _window_sums(b, neg, n - pos)
    cov = sab - sa * sb / cnt
    var = (saa - sa ** 2 / cnt) * (sbb - sb ** 2 / cnt)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(var > 0, cov / np.sqrt(np.where(var > 0, var, 1.0)), np.nan)


def _window_sums(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, ...]:
    c1 = np.concatenate([[0.0], np.cumsum(x)])
    c2 = np.concatenate([[0.0], np.cumsum(x * x)])
    return c1[hi] - c1[lo], c2[hi] - c2[lo]


def band_power_db(a: np.ndarray, dt: float, band: tuple[float, float]) -> float:
    """Power of ``a`` in ``band`` (Hz), in dB (10 log10 of unit^2): the Welch PSD (Hann
    segments of up to 4 s, half overlapping, mean removed) integrated over the band.

    A sine of amplitude A at least two frequency bins (0.5 Hz with 4 s segments) inside the
    band gives A^2 / 2; white noise of variance s^2 gives s^2 (hi - lo) / (fs / 2). A band
    narrower than two bins of the PSD, or not inside 0..fs/2, is an error (WindowTooShort when
    a longer window would give the bins).
    """
    a = _signal(a, "band_power_db")
    fs = 1.0 / dt
    lo, hi = (float(x) for x in band)
    if not 0 <= lo < hi <= fs / 2:
        raise ValueError(f"band_power_db: band [{lo:g}, {hi:g}] Hz must satisfy "
                         f"0 <= lo < hi <= fs/2 = {fs / 2:g} Hz")
    nper = min(len(a), int(4 * fs))
    f, p = sps.welch(a - a.mean(), fs=fs, nperseg=nper)
    sel = (f >= lo) & (f <= hi)
    if sel.sum() < 3:
        # with the longest segments the band is too narrow; else the window is too short
        error = ValueError if nper == int(4 * fs) else WindowTooShort
        raise error(f"band_power_db: band [{lo:g}, {hi:g}] Hz holds {sel.sum()} bin(s) of the "
                    f"PSD (resolution {f[1]:.3g} Hz from {nper} samples per segment); widen the "
                    "band or lengthen the window")
    power = np.trapezoid(p[sel], f[sel])
    return float(10 * np.log10(max(power, 1e-300)))


def clip_fraction(a: np.ndarray, limit: float) -> float:
    """Fraction of the samples where ``|a| > limit``: how often a command (recorded before a
    saturation, e.g. the adaptive controller's ``tau_cmd``) was clipped by that limit."""
    return float(np.mean(np.abs(a) > limit))


def _signal(a: np.ndarray, what: str, min_len: int = 2) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{what}: expected a 1-D signal, found shape {a.shape}")
    if len(a) < min_len:
        raise WindowTooShort(f"{what}: needs at least {min_len} samples, found {len(a)}")
    return a


def _pair(a: np.ndarray, b: np.ndarray, what: str, min_len: int = 2
          ) -> tuple[np.ndarray, np.ndarray]:
    a, b = _signal(a, what, min_len), _signal(b, what, min_len)
    if a.shape != b.shape:
        raise ValueError(f"{what}: the signals differ in length ({len(a)} and {len(b)} samples)")
    return a, b


def columns(df: pd.DataFrame, name: str) -> list[str]:
    if name in df.columns:
        return [name]
    out = [c for c in df.columns if c.startswith(name + "[")]
    if not out:
        close = [c for c in df.columns if c.split("[")[0].split(".")[0] == name.split(".")[0]]
        raise ScenarioError(f"metric signal '{name}' was not recorded; recorded: "
                            f"{', '.join(close or list(df.columns)[:10])}")
    return out


def evaluate(df: pd.DataFrame, specs: list) -> pd.DataFrame:
    """Apply metric specs (cosim.scenario.MetricSpec) to ``df``; one row per element."""
    rows = []
    dt = float(df.index[1] - df.index[0]) if len(df.index) > 1 else 1.0
    for index, spec in enumerate(specs):
        window = df
        if spec.start is not None:
            window = window[window.index >= spec.start - 1e-12]
        if spec.stop is not None:
            window = window[window.index <= spec.stop + 1e-12]
        a_cols = columns(df, spec.a)
        b_cols = columns(df, spec.b) if spec.b else [None] * len(a_cols)
        if len(b_cols) != len(a_cols):
            raise ScenarioError(f"metric {spec.kind}: '{spec.a}' has {len(a_cols)} elements, "
                                f"'{spec.b}' has {len(b_cols)}")
        for ac, bc in zip(a_cols, b_cols):
            a = window[ac].to_numpy()
            b = window[bc].to_numpy() * _b_factor(df, spec, ac, bc) if bc else None
            where = f"metrics[{index}]{f' ({spec.name})' if spec.name else ''}, signal '{ac}'"
            unit = _unit(spec.kind, df.attrs.get("units", {}).get(ac))
            try:
                value = _one(spec, a, b, dt)
            except WindowTooShort as exc:
                log.warning("%s: %s; the value is NaN", where, exc)
                value = float("nan")
            except ScenarioError:
                raise
            except ValueError as exc:
                raise ScenarioError(f"{where}: {exc}") from None
            label = spec.name or spec.kind
            rows.append({"metric": label, "kind": spec.kind, "signal": ac, "reference": bc or "",
                         "start_s": spec.start, "stop_s": spec.stop, "value": value,
                         "unit": unit})
    return pd.DataFrame(rows, columns=["metric", "kind", "signal", "reference", "start_s",
                                       "stop_s", "value", "unit"])


def _unit(kind: str, unit: str | None) -> str:
    if kind == "lag":
        return "s"
    if kind == "band_power_db":
        return f"dB re 1 {unit}^2" if unit else "dB"
    if kind == "clip_fraction":
        return "1"
    return unit or ""


def _b_factor(df: pd.DataFrame, spec, a: str, b: str) -> float:  # noqa: ANN001
    """The factor that turns signal ``b`` into the unit of ``a`` (1 when either is not
    declared); a ScenarioError naming the metric when they are different quantities."""
    known = df.attrs.get("units", {})
    ua, ub = known.get(a), known.get(b)
    try:
        return _units.factor(ub, ua)
    except UnitError as exc:
        why = str(exc).split(";")[0]
        raise ScenarioError(f"metric '{spec.name or spec.kind}' compares '{a}' ({ua}) with "
                            f"'{b}' ({ub}): {why}; compare signals of one quantity") from None


def _one(spec, a, b, dt):  # noqa: ANN001, ANN202 - internal dispatch
    if len(a) == 0:
        return float("nan")
    if spec.kind in ("rmse", "lag") and b is None:
        raise ScenarioError(f"metric {spec.kind} of '{spec.a}' needs a reference 'b'")
    if spec.kind == "rmse":
        return rmse(a, b)
    if spec.kind == "rms":
        return rms(a)
    if spec.kind == "lag":
        return lag(a, b, dt)
    if spec.kind == "band_power_db":
        if spec.band is None:
            raise ScenarioError(f"metric band_power_db of '{spec.a}' needs 'band: [lo, hi]' Hz")
        return band_power_db(a, dt, spec.band)
    if spec.kind == "clip_fraction":
        if spec.limit is None:
            raise ScenarioError(f"metric clip_fraction of '{spec.a}' needs 'limit' (the bound "
                                "on |a|, in its unit)")
        return clip_fraction(a, spec.limit)
    if spec.kind == "mean":
        return float(np.mean(a))
    return float(np.max(np.abs(a)))
