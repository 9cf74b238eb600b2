"""Run folders: checked before the run, written during it, completed at its end; loaded back
with one call.

A run folder holds

* ``run.json`` — written when the run starts (``"status": "running"``, the process id) and
  rewritten when it ends: versions, seed, wall time, real-time factor, time per component,
  FMUs used (path, SHA-256, FMI version), ``complete`` and the error if any. A folder whose
  ``run.json`` still says ``running`` after its process has gone belongs to a run that was
  killed or crashed (see ``crash.txt`` when the command line wrote one);
* the signals: during the run an append log (:mod:`cosim.signal_log`), at the end
  ``signals.parquet`` (one column per recorded scalar, indexed by time ``t`` in seconds; units,
  component rates and the recording step in the Parquet schema metadata, key ``exocosim``)
  and ``signals_<every>ms.parquet`` for signals recorded at a lower rate;
* ``scenario.resolved.yaml`` — the scenario as it ran, after includes and ``--set``;
* ``metrics.csv`` and ``report.md`` (+ ``fig_*.png``) when the scenario asks for them.

:func:`check_output` runs before anything is built: the output root must be a folder (or
creatable), writable, and have room for what the run will write (:func:`estimate`).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
import sys
import threading
import time
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import ExocosimError
from .recorder import Layout
from .signal_log import HEADER, META_KEY, LogSink, RecordError, read_header, read_logs, to_parquet
from .units import format_bytes

if TYPE_CHECKING:
    import pandas as pd

    from .master import RunResult
    from .plan import Plan

SIGNALS = "signals.parquet"
RUN_RECORD = "run.json"
#: free space kept beyond the estimate: the log and its Parquet copy coexist for a moment
SPACE_FACTOR = 2.0


class OutputError(ExocosimError, OSError):
    """The output folder cannot take the run (not a folder, not writable, too little space)."""


def versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("exocosim", "numpy", "scipy", "pandas", "fmpy", "pythonfmu", "exudyn",
                "pydantic", "cvxpy", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def estimate(plan: Plan) -> int:
    """Bytes the signals of a complete run of ``plan`` take in the log (Parquet is at most
    about as large)."""
    return Layout.of(plan).bytes_per_run(plan.n_ticks)


def describe_size(plan: Plan) -> str:
    """``records 4 signals (1 group) over 10001 rows: about 390.7 KiB``."""
    layout = Layout.of(plan)
    n = sum(len(g.columns) for g in layout.groups)
    rows = ", ".join(f"{g.rows(plan.n_ticks)} rows every {g.every * plan.h * 1e3:g} ms"
                     for g in layout.groups)
    return (f"records {n} signal{'s' if n != 1 else ''} ({rows}): about "
            f"{format_bytes(layout.bytes_per_run(plan.n_ticks))} on disk")


def check_output(root: Path, plan: Plan | None = None) -> None:
    """Refuse an output root that is a file, cannot be created or written, or lacks room."""
    root = Path(root)
    probe = root
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        where = "is a file" if probe == root else f"lies under the file {probe}"
        raise OutputError(f"--out {root} {where}; give a folder (it is created if missing)")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"--out {root}: cannot write into {probe} (permission denied)")
    if plan is None:
        return
    need = estimate(plan)
    free = shutil.disk_usage(probe).free
    if need * SPACE_FACTOR > free:
        raise OutputError(
            f"--out {root}: the run will write about {format_bytes(need)} of signals "
            f"({describe_size(plan)}), and twice that for a moment while converting; "
            f"{probe} has {format_bytes(free)} free. Record fewer signals, record at a lower "
            "rate (record: {every: 10 ms, signals: [...]}), shorten the run or write "
            "elsewhere")


def run_dir_for(plan: Plan, root: Path) -> Path:
    """A new folder ``<root>/<name>-<stamp>[-i]`` (the name is one path segment, checked by
    the scenario schema)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{plan.scenario.name}-{stamp}"
    out, i = base, 1
    while out.exists():
        i += 1
        out = Path(f"{base}-{i}")
    if out.resolve().parent != Path(root).resolve():
        raise OutputError(f"run folder {out} would lie outside {root}")
    return out


#: run.json is written padded to this size at the start, so that the last record fits in
#: place when the disk has filled up during the run
RECORD_RESERVE = 32 * 1024


def _write_json(path: Path, record: dict) -> None:
    """Write atomically (a crash leaves the old or the new file, never half of one); when the
    disk is full, overwrite the reserved space of the old file in place instead."""
    text = json.dumps(record, indent=2, default=str) + "\n"
    tmp = path.with_suffix(".json.tmp")
    try:
        tmp.write_text(text.ljust(RECORD_RESERVE))
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        if not path.exists() or path.stat().st_size < len(text):
            raise
        with open(path, "r+") as f:
            f.write(text.ljust(path.stat().st_size))


class RunFolder:
    """The folder of one run, from its creation to its last file. :meth:`finish` may be called
    from the watchdog thread while the main thread is stuck in a component; it runs once."""

    def __init__(self, path: Path, plan: Plan):
        self.path = path
        self.plan = plan
        self.layout = Layout.of(plan)
        self.started = time.time()
        self._lock = threading.Lock()
        self.finished = False
        self.notes: list[str] = []

    @classmethod
    def create(cls, plan: Plan, root: Path | None = None, folder: Path | None = None,
               overrides: list[str] | None = None) -> RunFolder:
        """Check the output, make the folder and write the first ``run.json``."""
        target = Path(folder) if folder is not None else None
        root = target.parent if target is not None else Path(root or "results")
        check_output(root, plan)
        if target is None:
            target = run_dir_for(plan, root)
        try:
            target.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise OutputError(f"run folder {target} exists already; give a new one") from None
        except OSError as exc:
            raise OutputError(f"cannot create the run folder {target}: {exc}") from None
        self = cls(target, plan)
        self.overrides = list(overrides or [])
        self._write_record({"status": "running", "pid": os.getpid(),
                            "started": time.strftime("%Y-%m-%dT%H:%M:%S")})
        return self

    def sink(self) -> LogSink:
        return LogSink(self.path)

    # -- the end -----------------------------------------------------------------------------
    def finish(self, result: RunResult, *, csv: bool = False, report: bool = True) -> bool:
        """Convert the signals, write the resolved scenario, the run record and the report.
        Returns False if the folder was finished already. A write error is recorded in the
        run (``result.error``) and said in ``notes``; what was written stays."""
        with self._lock:
            if self.finished:
                return False
            self.finished = True
        from .scenario import resolved_yaml

        header = read_header(self.path)
        try:
            if header is not None:
                to_parquet(self.path, header)
            if csv:
                self._csv()
            (self.path / "scenario.resolved.yaml").write_text(resolved_yaml(self.plan.scenario))
        except (RecordError, OSError) as exc:
            self._failed_write(result, exc)
        result.attach(self.path)
        try:
            self._write_record(self._final(result))
        except OSError as exc:
            self._failed_write(result, exc)
            return True
        if report:
            try:
                from .report import write_report

                write_report(result, self.plan, self.path)
            except OSError as exc:
                self._failed_write(result, exc)
        return True

    def _failed_write(self, result: RunResult, exc: BaseException) -> None:
        msg = str(exc) if isinstance(exc, RecordError) else f"writing results failed: {exc}"
        self.notes.append(msg)
        if result.error is None:
            result.complete = False
            result.error, result.error_kind = msg, "RecordError"

    def _csv(self) -> None:
        df = load(self.path)
        df.to_csv(self.path / "signals.csv")

    def _final(self, result: RunResult) -> dict[str, Any]:
        return {
            "status": "complete" if result.complete else "incomplete",
            "complete": result.complete,
            "stopped_at_s": result.stopped_at,
            "error": result.error,
            "error_kind": result.error_kind,
            "terminated": result.reason,
            "notes": self.notes,
            "simulated_s": result.simulated_s,
            "wall_time_s": result.wall_time_s,
            "real_time_factor": result.real_time_factor,
            "component_time_s": result.component_time_s,
            "backends": result.info.get("backends", {}),
        }

    def _write_record(self, extra: dict[str, Any]) -> None:
        plan = self.plan
        fmus = {name: {"path": str(cp.fmu_info.path), "sha256": cp.fmu_info.sha256,
                       "fmi_version": cp.fmu_info.fmi_version, "model": cp.fmu_info.model_name,
                       "generation_tool": cp.fmu_info.generation_tool}
                for name, cp in plan.components.items() if cp.fmu_info is not None}
        record: dict[str, Any] = {
            "scenario": plan.scenario.name,
            "source": str(plan.source) if plan.source else None,
            "overrides": getattr(self, "overrides", []),
            **extra,
            "seed": plan.scenario.seed,
            "component_seeds": {n: cp.seed for n, cp in plan.components.items()},
            "step_s": plan.h,
            "duration_s": plan.scenario.duration,
            "record_every_s": self.layout.every_s(),
            "algorithm": plan.algorithm,
            "order": plan.order,
            "delays_ticks": plan.delays,
            "fmus": fmus,
            "isolated": [n for n, c in plan.scenario.components.items() if c.isolate],
            "versions": versions(),
            "command": sys.argv,
            "written": time.strftime("%Y-%m-%dT%H:%M:%S"),
        }
        _write_json(self.path / RUN_RECORD, record)


# -- loading ---------------------------------------------------------------------------------
def load(run_dir: str | Path, columns: list[str] | None = None) -> pd.DataFrame:
    """The signals of a run folder as a DataFrame indexed by time, with ``attrs['units']``,
    ``attrs['rates_hz']`` (component rates), ``attrs['every_s']`` (recording step per column)
    and ``attrs['run']`` (the run record).

    Signals recorded at several rates are joined on time (a slower column is NaN between its
    rows). A folder whose run was killed or crashed has only the append log: its whole rows are
    read, and ``attrs['run']['recovered']`` says how far it got."""

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"{run_dir}: no such run folder")
    record = _read_record(run_dir)
    parts = sorted(run_dir.glob("signals*.parquet"), key=lambda p: (p.name != SIGNALS, p.name))
    if parts:
        frames = [_read_parquet(p, columns) for p in parts]
    elif (run_dir / HEADER).exists():
        frames = _read_partial(run_dir, columns, record)
    else:
        raise FileNotFoundError(f"{run_dir} is not a run folder: {SIGNALS} is missing")
    df = frames[0]
    for other in frames[1:]:
        attrs = {k: {**df.attrs.get(k, {}), **other.attrs.get(k, {})}
                 for k in ("units", "rates_hz", "every_s")}
        df = df.join(other, how="outer")
        df.attrs.update(attrs)
    if record:
        df.attrs["run"] = record
    return df if len(frames) == 1 else df.astype({c: float for c in df.columns})


def _read_record(run_dir: Path) -> dict:
    rec = run_dir / RUN_RECORD
    if not rec.exists():
        return {}
    with contextlib.suppress(json.JSONDecodeError):
        return json.loads(rec.read_text())
    return {}


def _read_parquet(path: Path, columns: list[str] | None) -> pd.DataFrame:
    import pyarrow.parquet as pq

    schema = pq.read_schema(path)
    want = None
    if columns is not None:
        want = [c for c in columns if c in schema.names]
    table = pq.read_table(path, columns=None if want is None else ["t", *want])
    df = table.to_pandas()
    if df.index.name != "t" and "t" in df.columns:
        df = df.set_index("t")
    meta = json.loads((schema.metadata or {}).get(META_KEY, b"{}"))
    df.attrs["units"] = {c: u for c, u in meta.get("units", {}).items() if c in df.columns}
    df.attrs["rates_hz"] = {c: r for c, r in meta.get("rates_hz", {}).items()
                            if c in df.columns}
    every = meta.get("every_s")
    df.attrs["every_s"] = {c: every for c in df.columns} if every is not None else {}
    return df


def _read_partial(run_dir: Path, columns: list[str] | None, record: dict) -> list:
    import pandas as pd

    header = read_header(run_dir)
    frames, until = [], []
    for g, rows in read_logs(run_dir, header):
        cols = g["columns"]
        df = pd.DataFrame(rows[:, 1:], index=pd.Index(rows[:, 0], name="t"), columns=cols)
        if columns is not None:
            df = df[[c for c in cols if c in columns]]
        df.attrs["units"] = {c: header["units"].get(c) for c in df.columns}
        df.attrs["rates_hz"] = {c: header["rates_hz"].get(c) for c in df.columns}
        df.attrs["every_s"] = {c: g["every"] * header["h"] for c in df.columns}
        frames.append(df)
        until.append(float(rows[-1, 0]) if len(rows) else None)
    record["recovered"] = {"from": "append log (the run did not finish)",
                           "rows": [len(f) for f in frames], "until_s": until}
    return frames
