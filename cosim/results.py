"""Run folders: write the signals, the resolved scenario, the run record, metrics and report;
load them back with one call.

A run folder holds

* ``signals.parquet`` — one column per recorded scalar, indexed by time ``t`` in seconds; the
  units and rates are kept in the Parquet schema metadata (key ``exocosim``);
* ``scenario.resolved.yaml`` — the scenario as it ran, after includes and ``--set``;
* ``run.json`` — versions, seed, wall time, real-time factor, time per component, FMUs used
  (path, SHA-256, FMI version), complete or not, and the error if any;
* ``metrics.csv`` and ``report.md`` (+ ``fig_*.png``) when the scenario asks for them.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

from .master import RunResult
from .plan import Plan
from .scenario import resolved_yaml

SIGNALS = "signals.parquet"
RUN_RECORD = "run.json"
_META_KEY = b"exocosim"


def versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("exocosim", "numpy", "scipy", "pandas", "fmpy", "pythonfmu", "exudyn",
                "pydantic", "cvxpy", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def run_dir_for(plan: Plan, root: Path) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = root / f"{plan.scenario.name}-{stamp}"
    out, i = base, 1
    while out.exists():
        i += 1
        out = Path(f"{base}-{i}")
    return out


def write_signals(df: pd.DataFrame, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=True)
    meta = dict(table.schema.metadata or {})
    meta[_META_KEY] = json.dumps({"units": df.attrs.get("units", {}),
                                  "rates_hz": df.attrs.get("rates_hz", {})}).encode()
    pq.write_table(table.replace_schema_metadata(meta), path)


def write_run(result: RunResult, plan: Plan, out_dir: Path, *, csv: bool = False) -> Path:
    """Write everything of one run into ``out_dir`` (created). Returns ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=False)
    write_signals(result.signals, out_dir / SIGNALS)
    if csv:
        result.signals.to_csv(out_dir / "signals.csv")
    (out_dir / "scenario.resolved.yaml").write_text(resolved_yaml(plan.scenario))
    fmus = {name: {"path": str(cp.fmu_info.path), "sha256": cp.fmu_info.sha256,
                   "fmi_version": cp.fmu_info.fmi_version, "model": cp.fmu_info.model_name,
                   "generation_tool": cp.fmu_info.generation_tool}
            for name, cp in plan.components.items() if cp.kind == "fmu"}
    record: dict[str, Any] = {
        "scenario": plan.scenario.name,
        "source": str(plan.source) if plan.source else None,
        "complete": result.complete,
        "stopped_at_s": result.stopped_at,
        "error": result.error,
        "error_kind": result.error_kind,
        "terminated": result.reason,
        "seed": plan.scenario.seed,
        "component_seeds": {n: cp.seed for n, cp in plan.components.items()},
        "step_s": plan.h,
        "duration_s": plan.scenario.duration,
        "simulated_s": result.simulated_s,
        "wall_time_s": result.wall_time_s,
        "real_time_factor": result.real_time_factor,
        "component_time_s": result.component_time_s,
        "backends": result.info.get("backends", {}),
        "algorithm": plan.algorithm,
        "order": plan.order,
        "delays_ticks": plan.delays,
        "fmus": fmus,
        "versions": versions(),
        "command": sys.argv,
        "written": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    (out_dir / RUN_RECORD).write_text(json.dumps(record, indent=2, default=str))
    return out_dir


def load(run_dir: str | Path) -> pd.DataFrame:
    """The signals of a run folder as a DataFrame indexed by time, with ``attrs['units']``,
    ``attrs['rates_hz']`` and ``attrs['run']`` (the run record)."""
    import pyarrow.parquet as pq

    run_dir = Path(run_dir)
    path = run_dir / SIGNALS
    if not path.exists():
        raise FileNotFoundError(f"{run_dir} is not a run folder: {SIGNALS} is missing")
    table = pq.read_table(path)
    df = table.to_pandas()
    meta = json.loads((table.schema.metadata or {}).get(_META_KEY, b"{}"))
    df.attrs["units"] = meta.get("units", {})
    df.attrs["rates_hz"] = meta.get("rates_hz", {})
    rec = run_dir / RUN_RECORD
    if rec.exists():
        df.attrs["run"] = json.loads(rec.read_text())
    return df
