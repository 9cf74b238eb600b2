"""Several runs side by side (``exocosim compare``): one column per run folder, never merged.

Runs are told apart by folder, not by scenario name: two runs of one scenario with different
``--set`` values are two columns. The table's first rows are the parameters that differ among
the runs (read from each folder's ``scenario.resolved.yaml``), then one row per metric and
signal (``metrics.csv``), with its unit. A metric a run could not compute (a window past its
end) is NaN in that column, not an error. A sweep folder (``exocosim sweep``) stands for its
variants, in the sweep's order, labelled by variant.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import pandas as pd

log = logging.getLogger(__name__)

SWEEP_TABLE = "sweep.csv"


def run_folders(paths: list[Path]) -> list[tuple[str, Path]]:
    """``(label, folder)`` of every run the paths name; a sweep folder gives its variants."""
    out: list[tuple[str, Path]] = []
    for p in map(Path, paths):
        if (p / SWEEP_TABLE).exists():
            table = pd.read_csv(p / SWEEP_TABLE, keep_default_na=False)
            for row in table.itertuples():
                if row.folder:
                    out.append((str(row.variant), p / row.folder))
        elif (p / "run.json").exists() or (p / "signals.parquet").exists():
            out.append((p.name, p))
        else:
            raise FileNotFoundError(f"{p}: not a run folder (no run.json) nor a sweep folder "
                                    f"(no {SWEEP_TABLE})")
    return _unique(out)


def _unique(runs: list[tuple[str, Path]]) -> list[tuple[str, Path]]:
    """Labels made unique by prefixing parent folders (a/run-1, b/run-1), never merged."""
    labels = [lab for lab, _ in runs]
    if len(set(labels)) == len(labels):
        return runs
    out = []
    for lab, path in runs:
        if labels.count(lab) > 1:
            lab = f"{path.parent.name}/{path.name}" if path.name == lab else f"{lab} ({path})"
        out.append((lab, path))
    seen: dict[str, int] = {}
    final = []
    for lab, path in out:
        seen[lab] = seen.get(lab, 0) + 1
        final.append((lab if seen[lab] == 1 else f"{lab} #{seen[lab]}", path))
    return final


def _flat(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(data, list) and prefix.split(".")[-1] in ("connections", "events",
                                                            "metrics", "figures", "signals"):
        return {prefix: json.dumps(data, sort_keys=True, default=str)}
    return {prefix: data}


def _parameters(folder: Path) -> dict[str, Any]:
    import yaml

    path = folder / "scenario.resolved.yaml"
    if not path.exists():
        return {}
    flat = _flat(yaml.safe_load(path.read_text()) or {})
    return {k: v for k, v in flat.items() if not k.startswith(("report.", "description"))}


def _metrics(label: str, folder: Path) -> pd.DataFrame:
    path = folder / "metrics.csv"
    if not path.exists():
        log.warning("%s: no metrics.csv (the scenario asks for none)", folder)
        return pd.DataFrame(columns=["metric", "signal", "unit", label])
    t = pd.read_csv(path, keep_default_na=False, dtype={"unit": str, "signal": str})
    t["value"] = pd.to_numeric(t["value"].replace("", "nan"), errors="coerce")
    # the same metric and signal twice in one run stay two rows
    t["metric"] = [m if i == 0 else f"{m} #{i + 1}"
                   for m, i in zip(t["metric"], t.groupby(["metric", "signal"]).cumcount())]
    return t[["metric", "signal", "unit", "value"]].rename(columns={"value": label})


def compare(paths: list[Path]) -> pd.DataFrame:
    """The runs side by side: rows (what, name, unit), one column per run (see the module)."""
    runs = run_folders(paths)
    if not runs:
        return pd.DataFrame()
    params = {label: _parameters(folder) for label, folder in runs}
    keys = list(dict.fromkeys(k for p in params.values() for k in p))
    varied = [k for k in keys if len({json.dumps(p.get(k), default=str)
                                      for p in params.values()}) > 1]
    rows = [{"what": "parameter", "name": k, "unit": "",
             **{lab: params[lab].get(k) for lab, _ in runs}} for k in varied]
    top = pd.DataFrame(rows, columns=["what", "name", "unit", *[lab for lab, _ in runs]])
    metrics = None
    for label, folder in runs:
        m = _metrics(label, folder)
        metrics = m if metrics is None else metrics.merge(m, on=["metric", "signal", "unit"],
                                                          how="outer", sort=False)
    metrics = metrics.rename(columns={"metric": "what", "signal": "name"})
    table = pd.concat([top, metrics], ignore_index=True)
    return table.set_index(["what", "name", "unit"])[[lab for lab, _ in runs]]
