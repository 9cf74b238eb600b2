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

import numpy as np
import pandas as pd
from scipy import signal as sps

from . import units as _units
from .errors import ScenarioError, UnitError


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a ** 2)))


def lag(a: np.ndarray, b: np.ndarray, dt: float, max_lag_s: float = 2.0) -> float:
    """Delay of ``a`` behind ``b`` in seconds (positive: ``a`` lags), by cross-correlation of
    the mean-removed signals, refined by a parabola through the peak."""
    a = a - a.mean()
    b = b - b.mean()
    n = len(a)
    m = min(int(max_lag_s / dt), n - 1)
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    xc = np.fft.irfft(np.fft.rfft(a, nfft) * np.conj(np.fft.rfft(b, nfft)), nfft)
    lags = np.concatenate([xc[-m:], xc[:m + 1]])  # lags -m..m
    i = int(np.argmax(lags))
    shift = 0.0
    if 0 < i < len(lags) - 1:
        y0, y1, y2 = lags[i - 1], lags[i], lags[i + 1]
        denom = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float((i - m + shift) * dt)


def band_power_db(a: np.ndarray, dt: float, band: tuple[float, float]) -> float:
    """Power of ``a`` in ``band`` (Hz) from a Welch PSD, in dB (10 log10 of unit^2)."""
    fs = 1.0 / dt
    nper = min(len(a), int(4 * fs))
    f, p = sps.welch(a - a.mean(), fs=fs, nperseg=nper)
    sel = (f >= band[0]) & (f <= band[1])
    power = np.trapezoid(p[sel], f[sel]) if sel.sum() > 1 else 0.0
    return float(10 * np.log10(max(power, 1e-300)))


def clip_fraction(a: np.ndarray, limit: float) -> float:
    """Fraction of the samples where ``|a| > limit``: how often a command (recorded before a
    saturation, e.g. the adaptive controller's ``tau_cmd``) was clipped by that limit."""
    return float(np.mean(np.abs(a) > limit))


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
    for spec in specs:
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
            value, unit = _one(spec, a, b, dt, df.attrs.get("units", {}).get(ac))
            label = spec.name or spec.kind
            rows.append({"metric": label, "kind": spec.kind, "signal": ac, "reference": bc or "",
                         "start_s": spec.start, "stop_s": spec.stop, "value": value,
                         "unit": unit})
    return pd.DataFrame(rows, columns=["metric", "kind", "signal", "reference", "start_s",
                                       "stop_s", "value", "unit"])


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


def _one(spec, a, b, dt, unit):  # noqa: ANN001, ANN202 - internal dispatch
    if len(a) == 0:
        return float("nan"), unit or ""
    if spec.kind in ("rmse", "lag") and b is None:
        raise ScenarioError(f"metric {spec.kind} of '{spec.a}' needs a reference 'b'")
    if spec.kind == "rmse":
        return rmse(a, b), unit or ""
    if spec.kind == "rms":
        return rms(a), unit or ""
    if spec.kind == "lag":
        return lag(a, b, dt), "s"
    if spec.kind == "band_power_db":
        if spec.band is None:
            raise ScenarioError(f"metric band_power_db of '{spec.a}' needs 'band: [lo, hi]' Hz")
        return band_power_db(a, dt, spec.band), "dB"
    if spec.kind == "clip_fraction":
        if spec.limit is None:
            raise ScenarioError(f"metric clip_fraction of '{spec.a}' needs 'limit' (the bound "
                                "on |a|, in its unit)")
        return clip_fraction(a, spec.limit), "1"
    if spec.kind == "mean":
        return float(np.mean(a)), unit or ""
    return float(np.max(np.abs(a))), unit or ""
