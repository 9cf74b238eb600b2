"""Demonstrations for paper B's ProMP and VAE grader: the file layout a lab can bring, readers
and writers with located errors, resampling to phase, and the synthetic healthy-subject task.

File layout
-----------
CSV (``.csv``) or Parquet (``.parquet``), one row per sample, SI units, columns named as FMI 2
writes arrays (``q[1]..q[n]``; a single joint may write ``q``):

==============  =========  ==========================================================
column          unit       meaning
==============  =========  ==========================================================
``demo``        --         demonstration id (int or text); only in the one-long-file form
``t``           s          time, strictly increasing within a demonstration
``q[i]``        rad        joint angle of joint i (required)
``qd[i]``       rad/s      joint velocity (optional: central differences of q if absent)
``tau_o[i]``    N.m        SEA output torque K (theta - q) of Eq. (1) (optional; the VAE
                           grader needs it)
==============  =========  ==========================================================

Two forms, both read by :func:`read_demonstrations`:

* one file per demonstration (no ``demo`` column; the demonstration is named after the file),
  or a folder of such files (read in sorted name order);
* one long file with a ``demo`` column; rows of a demonstration keep their file order.

Any other column is an error (a misspelt ``qd[l]`` must not pass unnoticed).
:func:`from_signals` takes the same columns from a co-simulation run's recorded signals
(``plant.q[i]``, ``plant.qd[i]``, ``plant.tau_o[i]``). Errors name the
file, the demonstration, the column and the row (1-based data row; in a CSV file, line =
row + 1).

Phase
-----
:func:`resample` maps a demonstration to ``N_z`` (default 200) points of the phase
``z = (t - t_0) / T_demo`` in [0, 1] (PAPER_B.md §4.1) and stores the velocity in phase units,
``dq/dz = qd * T_demo`` (Eq. (4) reading: playback at duration T gives ``qd = (dq/dz) / T``).

Synthetic healthy subjects
--------------------------
:func:`healthy_demonstrations` generates the task of PAPER_B.md §4.2 (an assumption: the
paper gives no task): a minimum-jerk reach to the mouth and back, T = 6 s, peaks J1 +25 deg,
J2 +50 deg, J4 +100 deg from rest; per subject an amplitude factor N(1, 0.08) and an offset
N(0, 3 deg) per joint and a duration N(6, 0.5) s; per repetition a factor N(1, 0.03) per joint
and a smooth noise of 1 deg RMS that vanishes at both ends. Its ``tau_o`` is a stand-in for
what the SEA carries in passive mode, ``I q'' + c q' + G sin(q)`` plus white sensor noise
(constants in :class:`ReachTask`), for the VAE tests until the co-simulation records real
demonstrations (the lead's Step 1 recording).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, model_validator

from cosim.errors import ExocosimError

__all__ = ["Demonstration", "DemonstrationError", "PhaseDemo", "ReachTask", "from_signals",
           "healthy_demonstrations", "min_jerk_reach", "read_demonstrations", "resample",
           "stack_phase", "write_demonstrations"]

_SUFFIXES = (".csv", ".parquet")
_INDEXED = re.compile(r"^(q|qd|tau_o)(?:\[(\d+)\])?$")


class DemonstrationError(ExocosimError, ValueError):
    """A demonstration file or array is malformed; the message names file, demo, column, row."""


@dataclass
class Demonstration:
    """One demonstration in time: ``t`` (N,) s, ``q`` and ``qd`` (N, n) rad and rad/s,
    ``tau_o`` (N, n) N.m or None."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau_o: np.ndarray | None = None
    name: str = "demo"

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.q = _as_2d(self.q)
        self.qd = _as_2d(self.qd)
        self.tau_o = None if self.tau_o is None else _as_2d(self.tau_o)
        check(self)

    @property
    def n(self) -> int:
        return self.q.shape[1]

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass
class PhaseDemo:
    """A demonstration on the phase grid ``z`` (N_z,): ``q`` (N_z, n) rad, ``dq_dz`` (N_z, n)
    rad per unit phase, ``tau_o`` (N_z, n) N.m or None, and its duration in seconds."""

    z: np.ndarray
    q: np.ndarray
    dq_dz: np.ndarray
    duration_s: float
    tau_o: np.ndarray | None = None
    name: str = "demo"


def _as_2d(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[:, None] if a.ndim == 1 else a


def check(demo: Demonstration, where: str = "") -> None:
    """Shapes, finiteness and increasing time, with the offending array, row and column."""
    at = f"{where}demonstration '{demo.name}'"
    t = demo.t
    _check_time(t, at)
    arrays = {"q": demo.q, "qd": demo.qd}
    if demo.tau_o is not None:
        arrays["tau_o"] = demo.tau_o
    n = demo.q.shape[1]
    for name, a in arrays.items():
        if a.ndim != 2 or a.shape != (t.size, n):
            raise DemonstrationError(f"{at}: {name} has shape {a.shape}, expected "
                                     f"({t.size}, {n}) like q and t")
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            r, c = bad[0]
            raise DemonstrationError(f"{at}: non-finite value {float(a[r, c])!r} in column "
                                     f"'{_col(name, c, n)}' "
                                     f"at row {r + 1}")


def _check_time(t: np.ndarray, at: str) -> None:
    if t.ndim != 1 or t.size < 2:
        raise DemonstrationError(f"{at}: t must be a vector of at least 2 samples, found "
                                 f"shape {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise DemonstrationError(f"{at}: non-finite value {float(t[bad[0]])!r} in column 't' "
                                 f"at row {bad[0] + 1}")
    dt = np.diff(t)
    if (dt <= 0).any():
        r = int(np.argmax(dt <= 0))
        raise DemonstrationError(f"{at}: t must increase strictly; row {r + 2} has t = "
                                 f"{float(t[r + 1])!r} after t = {float(t[r])!r} at row {r + 1}")


def _col(base: str, i: int, n: int) -> str:
    return base if n == 1 else f"{base}[{i + 1}]"


# -- files ---------------------------------------------------------------------------------------
def read_demonstrations(source: str | Path | Sequence[str | Path]) -> list[Demonstration]:
    """Demonstrations from a file, a folder of files, or a list of files (see the module
    docstring for the layout)."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.suffix in _SUFFIXES)
            if not files:
                raise DemonstrationError(f"folder '{path}' has no .csv or .parquet files")
        else:
            files = [path]
    else:
        files = [Path(p) for p in source]
    demos: list[Demonstration] = []
    for f in files:
        demos.extend(_read_file(f))
    n = {d.n for d in demos}
    if len(n) > 1:
        sizes = ", ".join(f"'{d.name}': {d.n}" for d in demos)
        raise DemonstrationError(f"demonstrations have different joint counts ({sizes})")
    return demos


def _read_file(path: Path) -> list[Demonstration]:
    if path.suffix not in _SUFFIXES:
        raise DemonstrationError(f"'{path}': unknown file type '{path.suffix}', expected "
                                 f"{' or '.join(_SUFFIXES)}")
    if not path.exists():
        raise DemonstrationError(f"demonstration file '{path}' not found")
    try:
        df = pd.read_csv(path) if path.suffix == ".csv" else pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - pandas/pyarrow raise many types for bad files
        raise DemonstrationError(f"'{path}': cannot be read as {path.suffix[1:]} ({exc})"
                                 ) from exc
    cols = _columns(df, path)
    if "demo" not in df.columns:
        return [_from_frame(df, cols, path.stem, f"{path}: ")]
    demos = []
    for key, part in df.groupby("demo", sort=False):
        demos.append(_from_frame(part, cols, str(key), f"{path}: "))
    return demos


def _columns(df: pd.DataFrame, path: Path) -> dict[str, list[str]]:
    """Column names per quantity, checked: q[1..n] complete, qd and tau_o all-or-none."""
    found: dict[str, dict[int, str]] = {"q": {}, "qd": {}, "tau_o": {}}
    unknown = []
    for c in df.columns:
        m = _INDEXED.match(str(c))
        if m:
            found[m.group(1)][int(m.group(2) or 1)] = str(c)
        elif c not in ("t", "demo"):
            unknown.append(str(c))
    if "t" not in df.columns:
        raise DemonstrationError(f"'{path}': column 't' (time in s) missing; found "
                                 f"{', '.join(map(str, df.columns))}")
    if unknown:
        raise DemonstrationError(f"'{path}': unknown column(s) {', '.join(map(repr, unknown))}; "
                                 "expected demo, t, q[i], qd[i], tau_o[i]")
    n = len(found["q"])
    if n == 0:
        raise DemonstrationError(f"'{path}': no joint angle columns q[1]..q[n]; found "
                                 f"{', '.join(map(str, df.columns))}")
    out = {}
    for base, got in found.items():
        if base != "q" and not got:
            continue
        want = {i: (base if n == 1 and base in got.values() else f"{base}[{i}]")
                for i in range(1, n + 1)}
        missing = [want[i] for i in want if i not in got]
        extra = [got[i] for i in got if i not in want]
        if missing or extra:
            raise DemonstrationError(f"'{path}': {base} columns must be {base}[1]..{base}[{n}]"
                                     f" like q; missing: {', '.join(missing) or 'none'}, "
                                     f"unexpected: {', '.join(extra) or 'none'}")
        out[base] = [got[i] for i in range(1, n + 1)]
    return out


def _from_frame(df: pd.DataFrame, cols: dict[str, list[str]], name: str,
                where: str) -> Demonstration:
    def values(columns: list[str]) -> np.ndarray:
        try:
            return df[columns].to_numpy(dtype=float)
        except (ValueError, TypeError):
            for c in columns:
                num = pd.to_numeric(df[c], errors="coerce")
                bad = np.flatnonzero(num.isna() & df[c].notna())
                if bad.size:
                    r = bad[0]
                    raise DemonstrationError(
                        f"{where}demonstration '{name}': column '{c}' row {r + 1} holds "
                        f"{df[c].iloc[r]!r}, not a number") from None
            raise

    t = values(["t"])[:, 0]
    q = values(cols["q"])
    at = f"{where}demonstration '{name}'"
    if "qd" in cols:
        qd = values(cols["qd"])
    else:
        _check_time(t, at)
        qd = np.gradient(q, t, axis=0)
    tau = values(cols["tau_o"]) if "tau_o" in cols else None
    try:
        return Demonstration(t, q, qd, tau, name)
    except DemonstrationError as exc:
        raise DemonstrationError(f"{where}{exc}") from None


def from_signals(signals: pd.DataFrame, component: str = "plant", *, n: int = 3,
                 start_s: float | None = None, stop_s: float | None = None,
                 name: str = "demo") -> Demonstration:
    """A demonstration from a run's recorded signals (``RunResult.signals``: time index in s,
    columns ``<component>.q[i]``, ``.qd[i]``, ``.tau_o[i]``, the plant contract's names),
    cut to [start_s, stop_s] and with the time starting at 0. ``qd`` and ``tau_o`` are
    optional as in the file layout."""
    df = signals
    if start_s is not None or stop_s is not None:
        t = df.index.to_numpy()
        keep = np.ones(t.size, dtype=bool)
        if start_s is not None:
            keep &= t >= start_s - 1e-12
        if stop_s is not None:
            keep &= t <= stop_s + 1e-12
        df = df[keep]
    cols = {base: [f"{component}.{_col(base, i, n)}" for i in range(n)]
            for base in ("q", "qd", "tau_o")}
    missing = [c for c in cols["q"] if c not in df.columns]
    if missing:
        raise DemonstrationError(f"from_signals: columns {', '.join(missing)} not recorded; "
                                 f"recorded: {', '.join(map(str, df.columns[:12]))}")
    frame = pd.DataFrame({"t": df.index.to_numpy() - df.index.to_numpy()[0]})
    for base, names in cols.items():
        if all(c in df.columns for c in names):
            for i, c in enumerate(names):
                frame[_col(base, i, n)] = df[c].to_numpy()
    return _from_frame(frame, _columns(frame, Path(f"<signals of '{component}'>")), name, "")


def write_demonstrations(demos: Iterable[Demonstration], path: str | Path, *,
                         fmt: str = "csv") -> list[Path]:
    """Write demonstrations. ``path`` ending in ``.csv`` or ``.parquet``: one long file with a
    ``demo`` column; otherwise a folder with one ``<name>.<fmt>`` file per demonstration."""
    path = Path(path)
    demos = list(demos)
    if path.suffix in _SUFFIXES:
        frame = pd.concat([_frame(d, with_demo=True) for d in demos], ignore_index=True)
        _write(frame, path)
        return [path]
    if fmt not in ("csv", "parquet"):
        raise DemonstrationError(f"write_demonstrations: fmt must be 'csv' or 'parquet', "
                                 f"found {fmt!r}")
    path.mkdir(parents=True, exist_ok=True)
    names = [d.name for d in demos]
    if len(set(names)) != len(names):
        raise DemonstrationError(f"write_demonstrations: names must be unique to write one "
                                 f"file each, found {names}")
    out = []
    for d in demos:
        out.append(path / f"{d.name}.{fmt}")
        _write(_frame(d, with_demo=False), out[-1])
    return out


def _frame(d: Demonstration, with_demo: bool) -> pd.DataFrame:
    cols: dict[str, np.ndarray | list] = {}
    if with_demo:
        cols["demo"] = [d.name] * d.t.size
    cols["t"] = d.t
    parts = [("q", d.q), ("qd", d.qd)] + ([("tau_o", d.tau_o)] if d.tau_o is not None else [])
    for base, a in parts:
        for i in range(d.n):
            cols[_col(base, i, d.n)] = a[:, i]
    return pd.DataFrame(cols)


def _write(frame: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".csv":
        frame.to_csv(path, index=False, float_format="%.17g")
    else:
        frame.to_parquet(path, index=False)


# -- phase ---------------------------------------------------------------------------------------
def resample(demo: Demonstration, n_z: int = 200) -> PhaseDemo:
    """The demonstration on ``n_z`` phase points (linear interpolation), dq/dz = qd T_demo."""
    if n_z < 2:
        raise DemonstrationError(f"resample: n_z must be >= 2, found {n_z}")
    T = demo.duration_s
    z_samples = (demo.t - demo.t[0]) / T
    z = np.linspace(0.0, 1.0, n_z)

    def on_z(a: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(z, z_samples, a[:, i]) for i in range(a.shape[1])])

    tau = None if demo.tau_o is None else on_z(demo.tau_o)
    return PhaseDemo(z, on_z(demo.q), on_z(demo.qd) * T, T, tau, demo.name)


def stack_phase(demos: Sequence[PhaseDemo]) -> tuple[np.ndarray, np.ndarray]:
    """``(q, dq_dz)`` arrays of shape (k, N_z, n) from phase demonstrations on one grid."""
    if not demos:
        raise DemonstrationError("stack_phase: no demonstrations")
    z0 = demos[0].z
    for d in demos:
        if d.z.shape != z0.shape or not np.array_equal(d.z, z0):
            raise DemonstrationError(f"stack_phase: demonstration '{d.name}' is on another "
                                     f"phase grid ({d.z.size} points) than '{demos[0].name}' "
                                     f"({z0.size}); resample both with the same n_z")
    return np.stack([d.q for d in demos]), np.stack([d.dq_dz for d in demos])


# -- synthetic healthy subjects (PAPER_B.md §4.2, assumptions) -----------------------------------
class ReachTask(BaseModel):
    """The healthy-subject task and its variability (PAPER_B.md §4.2; all assumed, A)."""

    model_config = ConfigDict(extra="forbid")

    duration_s: float = Field(6.0, gt=0, description="nominal duration of reach and return")
    peaks_deg: list[float] = Field([25.0, 50.0, 100.0], description="J1, J2, J4 peak from rest")
    amplitude_sd: float = Field(0.08, ge=0, description="subject amplitude factor N(1, sd)")
    offset_sd_deg: float = Field(3.0, ge=0, description="subject offset N(0, sd) per joint")
    duration_sd_s: float = Field(0.5, ge=0, description="subject duration N(T, sd)")
    repetition_sd: float = Field(0.03, ge=0, description="repetition factor N(1, sd)")
    smooth_noise_deg: float = Field(1.0, ge=0, description="RMS of the smooth repetition noise")
    noise_modes: int = Field(4, ge=1, description="sin(k pi t/T), k = 1..modes, in that noise")
    rate_hz: float = Field(250.0, gt=0, description="sampling rate of the recording")
    # stand-in passive-mode torque I q'' + c q' + G sin(q): G from PAPER_B.md §3 segment data
    # (shoulder: upper arm + forearm straight, 10.5 N.m; elbow: forearm + hand, 2.9 N.m)
    inertia_kg_m2: list[float] = Field([0.45, 0.45, 0.07], description="stand-in inertia")
    damping_nms_rad: list[float] = Field([0.5, 0.5, 0.5], description="stand-in damping")
    gravity_nm: list[float] = Field([10.5, 10.5, 2.9], description="stand-in gravity torque")
    tau_noise_nm: float = Field(0.05, ge=0, description="white noise on tau_o (potentiometers)")

    @model_validator(mode="after")
    def _sizes(self) -> ReachTask:
        n = len(self.peaks_deg)
        for name in ("inertia_kg_m2", "damping_nms_rad", "gravity_nm"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"ReachTask.{name} needs one value per joint ({n}, as "
                                 f"peaks_deg), found {len(getattr(self, name))}")
        return self


def min_jerk_reach(t: np.ndarray, duration_s: float, peaks: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reach from rest to ``peaks`` in T/2 and back in T/2, each a minimum-jerk segment
    (s = 10 u^3 - 15 u^4 + 6 u^5). Returns q, qd, qdd of shape (len(t), n); rest outside."""
    half = duration_s / 2.0
    tt = np.clip(np.asarray(t, dtype=float), 0.0, duration_s)
    back = tt > half
    u = np.where(back, tt - half, tt) / half
    s = u ** 3 * (10 - 15 * u + 6 * u ** 2)
    ds = 30 * u ** 2 * (1 - u) ** 2 / half
    dds = 60 * u * (1 - u) * (1 - 2 * u) / half ** 2
    sign = np.where(back, -1.0, 1.0)
    prof = np.where(back, 1.0 - s, s)
    inside = (np.asarray(t) >= 0) & (np.asarray(t) <= duration_s)
    peaks = np.asarray(peaks, dtype=float)
    q = prof[:, None] * peaks
    qd = (inside * sign * ds)[:, None] * peaks
    qdd = (inside * sign * dds)[:, None] * peaks
    return q, qd, qdd


def healthy_demonstrations(n_subjects: int = 3, repetitions: int = 10, seed: int = 0,
                           task: ReachTask | None = None) -> list[Demonstration]:
    """Seeded synthetic demonstrations of healthy subjects (see the module docstring), named
    ``s<subject>_r<repetition>`` and ordered subject by subject. Subject s draws from the
    stream ``default_rng([seed, s])``, so the first r repetitions of a subject are the same
    whatever ``repetitions`` and ``n_subjects`` are."""
    task = task or ReachTask()
    if n_subjects < 1 or repetitions < 1:
        raise DemonstrationError(f"healthy_demonstrations: n_subjects and repetitions must be "
                                 f">= 1, found {n_subjects}, {repetitions}")
    deg = math.pi / 180.0
    peaks = np.asarray(task.peaks_deg) * deg
    n = peaks.size
    demos = []
    for s in range(n_subjects):
        # one stream per subject: more repetitions or subjects never change the earlier ones
        rng = np.random.default_rng([seed, s])
        amp = rng.normal(1.0, task.amplitude_sd, n)
        offset = rng.normal(0.0, task.offset_sd_deg * deg, n)
        T = max(float(rng.normal(task.duration_s, task.duration_sd_s)), 0.25 * task.duration_s)
        t = np.arange(int(round(T * task.rate_hz)) + 1) / task.rate_hz
        T = float(t[-1])
        for r in range(repetitions):
            factor = amp * rng.normal(1.0, task.repetition_sd, n)
            q, qd, qdd = min_jerk_reach(t, T, peaks * factor)
            nq, nqd, nqdd = _smooth_noise(rng, t, T, n, task.smooth_noise_deg * deg,
                                          task.noise_modes)
            q, qd, qdd = q + offset + nq, qd + nqd, qdd + nqdd
            tau = (np.asarray(task.inertia_kg_m2) * qdd + np.asarray(task.damping_nms_rad) * qd
                   + np.asarray(task.gravity_nm) * np.sin(q)
                   + rng.normal(0.0, task.tau_noise_nm, q.shape))
            demos.append(Demonstration(t, q, qd, tau, f"s{s + 1}_r{r + 1}"))
    return demos


def _smooth_noise(rng: np.random.Generator, t: np.ndarray, T: float, n: int, rms: float,
                  modes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sum_k a_k sin(k pi t / T), a_k ~ N(0, rms^2 * 2 / modes): expected RMS over [0, T] is
    ``rms``; zero at both ends. Returns the noise and its first two time derivatives."""
    k = np.arange(1, modes + 1)
    a = rng.normal(0.0, rms * math.sqrt(2.0 / modes), (modes, n))
    w = k * math.pi / T
    arg = np.outer(t, w)
    return np.sin(arg) @ a, (np.cos(arg) * w) @ a, -(np.sin(arg) * w ** 2) @ a
