"""Parameter sweeps and Monte-Carlo runs through Dask (``distributed``).

Each variant is one independent run: the scenario plus a list of ``--set`` overrides. Runs go
to a local cluster of worker *processes* by default (Exudyn holds the GIL while it solves, so
threads would not run in parallel), or to any Dask scheduler address a lab gives. Every
variant is validated in this process before anything is sent, so a typo fails at once and the
built-in FMUs are built once, not per worker.

A Dask task does not run its variant itself: it starts ``exocosim run`` in a child process and
waits for it. So a variant that crashes (a segfault in an FMU), exits or hangs past the
timeout ends only that child: the worker survives, Dask has nothing to retry, and the row says
what happened; the other variants go on.

    exocosim sweep scenarios/paper_a/fig6_m25.yaml --grid planner.m=25,50,100 --seeds 3

writes ``<out>/<name>-sweep-<stamp>/`` with one folder per variant, named by the variant
(``01_planner.m=25_seed=0``), and the summary ``sweep.parquet`` / ``sweep.csv``: per variant
its parameters, status (complete, incomplete, crashed, failed), exit code, error, folder, wall
time, real-time factor and every metric. ``exocosim compare`` reads a sweep folder.
"""

from __future__ import annotations

import itertools
import json
import logging
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

log = logging.getLogger(__name__)

SUMMARY = "sweep"
_UNSAFE = re.compile(r"[^A-Za-z0-9_.+=,-]")


@dataclass(frozen=True)
class Variant:
    overrides: tuple[str, ...]

    @property
    def label(self) -> str:
        return " ".join(self.overrides) or "(base)"

    def folder(self, index: int) -> str:
        """``03_planner.m=25_seed=1``: the variant's folder in the sweep folder."""
        body = _UNSAFE.sub("_", "_".join(self.overrides)) or "base"
        return f"{index + 1:02d}_{body}"[:100]

    def parameters(self) -> dict[str, Any]:
        import yaml

        out = {}
        for item in self.overrides:
            name, _, value = item.partition("=")
            out[name] = yaml.safe_load(value)
        return out


def grid(axes: dict[str, list[Any]], seeds: int | None = None, base_seed: int = 0
         ) -> list[Variant]:
    """The full factorial of ``axes`` (``{"planner.m": [25, 50]}``), times ``seeds`` seeds."""
    names = list(axes)
    combos = list(itertools.product(*(axes[n] for n in names))) if names else [()]
    out = []
    for combo in combos:
        sets = tuple(f"{n}={v}" for n, v in zip(names, combo))
        if seeds:
            out.extend(Variant(sets + (f"seed={base_seed + s}",)) for s in range(seeds))
        else:
            out.append(Variant(sets))
    return out


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["planner.m=25,50", "human.ki=0,0.0625"]`` -> axes; values read as YAML scalars."""
    import yaml

    axes: dict[str, list[Any]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not values or not name.strip():
            raise ValueError(f"--grid expects NAME=V1,V2,..., found {item!r}")
        axes[name.strip()] = [yaml.safe_load(v) for v in values.split(",")]
    return axes


def run_variant(source: str, overrides: tuple[str, ...], folder: str,
                options: dict[str, Any]) -> dict[str, Any]:
    """Run one variant in a child ``exocosim run`` and describe how it ended (a Dask task)."""
    cmd = [sys.executable, "-m", "cosim.cli", "run", source, "--no-progress",
           "--folder", folder]
    for item in overrides:
        cmd += ["--set", item]
    for flag in ("timeout", "step_timeout", "grace"):
        if options.get(flag) is not None:
            cmd += [f"--{flag.replace('_', '-')}", f"{options[flag]}s"]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    row: dict[str, Any] = {"variant": " ".join(overrides) or "(base)", "exit_code":
                           proc.returncode, "wall_time_s": time.monotonic() - t0}
    record = _record(Path(folder))
    if proc.returncode < 0:
        name = signal.Signals(-proc.returncode).name
        row.update(status="crashed", complete=False,
                   error=f"the run was killed by {name}" + _crash_line(Path(folder)))
    elif record.get("status") in ("complete", "incomplete"):
        row.update(status=record["status"], complete=bool(record["complete"]),
                   error=record.get("error"), real_time_factor=record.get("real_time_factor"))
    else:
        last = [x for x in proc.stderr.strip().splitlines() if x.startswith("error")]
        row.update(status="failed", complete=False,
                   error=(last[-1] if last else proc.stderr.strip()[-500:]) or
                   f"exit status {proc.returncode}")
    return row


def _record(folder: Path) -> dict:
    try:
        return json.loads((folder / "run.json").read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _crash_line(folder: Path) -> str:
    crash = folder / "crash.txt"
    if not crash.exists():
        return ""
    frames = [x.strip() for x in crash.read_text().splitlines() if x.strip().startswith("File")]
    return f" in {frames[0]}" if frames else ""


def sweep(source: str | Path, variants: list[Variant], *, out: str | Path = "results",
          scheduler: str | None = None, workers: int | None = None,
          timeout_s: float | None = None, step_timeout_s: float | None = None,
          grace_s: float | None = None) -> pd.DataFrame:
    """Run every variant; returns the summary (one row per variant, in the given order),
    written as ``sweep.parquet`` and ``sweep.csv`` into the sweep folder
    (``table.attrs["folder"]``)."""
    from .api import plan_scenario
    from .results import check_output

    plans = [plan_scenario(source, list(v.overrides)) for v in variants]  # fail fast
    root = Path(out)
    check_output(root)
    base = root / f"{plans[0].scenario.name}-sweep-{time.strftime('%Y%m%d-%H%M%S')}"
    folder, i = base, 1
    while folder.exists():
        i += 1
        folder = Path(f"{base}-{i}")
    folder.mkdir(parents=True)
    options = {"timeout": timeout_s, "step_timeout": step_timeout_s, "grace": grace_s}
    names = [v.folder(i) for i, v in enumerate(variants)]
    rows = _submit(str(Path(source).resolve()), variants, [str(folder / n) for n in names],
                   options, scheduler, workers)
    table = _summary(variants, names, rows, folder)
    _parquet_safe(table).to_parquet(folder / f"{SUMMARY}.parquet")
    table.to_csv(folder / f"{SUMMARY}.csv", index=False)
    table.attrs["folder"] = str(folder)
    return table


def _submit(source: str, variants: list[Variant], folders: list[str], options: dict,
            scheduler: str | None, workers: int | None) -> list[dict]:
    import warnings

    from dask.distributed import Client, LocalCluster, as_completed

    logging.getLogger("distributed").setLevel(logging.WARNING)
    cluster = None
    with warnings.catch_warnings():  # "Port 8787 is already in use": not the user's concern
        warnings.simplefilter("ignore", UserWarning)
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.WARNING)
            client = Client(cluster)
        else:
            client = Client(scheduler)
    try:
        futures = [client.submit(run_variant, source, v.overrides, f, options, pure=False,
                                 retries=0) for v, f in zip(variants, folders)]
        index = {f.key: i for i, f in enumerate(futures)}
        rows: list[dict] = [{} for _ in variants]
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                rows[i] = fut.result()
            except Exception as exc:  # noqa: BLE001 - the task itself failed (a lost worker)
                rows[i] = {"variant": variants[i].label, "status": "failed",
                           "complete": False, "error": f"{type(exc).__name__}: {exc}"}
            log.info("sweep: %s -> %s", rows[i]["variant"], rows[i]["status"])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows


def _summary(variants: list[Variant], names: list[str], rows: list[dict], folder: Path
             ) -> pd.DataFrame:
    out = []
    for v, name, row in zip(variants, names, rows):
        metrics = {}
        path = folder / name / "metrics.csv"
        if path.exists():
            m = pd.read_csv(path, keep_default_na=False)
            for r in m.itertuples():
                value = pd.to_numeric(r.value, errors="coerce")
                metrics[f"{r.metric} {r.signal}" + (f" [{r.unit}]" if r.unit else "")] = value
        out.append({"variant": v.label, **v.parameters(), "status": row.get("status"),
                    "complete": bool(row.get("complete", False)),
                    "exit_code": row.get("exit_code"), "error": row.get("error"),
                    "folder": name, "wall_time_s": row.get("wall_time_s"),
                    "real_time_factor": row.get("real_time_factor"), **metrics})
    return pd.DataFrame(out)


def _parquet_safe(table: pd.DataFrame) -> pd.DataFrame:
    """Columns of mixed Python types (an axis of 25 and 'auto') as text for Parquet."""
    out = table.copy()
    for c in out.columns:
        if out[c].dtype == object:
            kinds = {type(x) for x in out[c] if x is not None and x == x}
            if len(kinds) > 1:
                out[c] = out[c].map(lambda x: None if x is None else str(x))
    return out
