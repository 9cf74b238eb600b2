"""The report of a run: ``metrics.csv``, figures (``fig_*.png``) and ``report.md``.

Figures and metrics come from the scenario (``report.figures``, ``metrics``), so a paper
figure is a few lines of YAML: ``{title: RUD, signals: [human.r1[1], plant.q[1],
planner.r[1]]}`` draws r1, q and r2 of one direction in one panel, as the papers do.
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from .master import RunResult
from .metrics import columns, evaluate
from .plan import Plan


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").lower() or "figure"


def figures(df: pd.DataFrame, specs: list, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    units = df.attrs.get("units", {})
    for i, spec in enumerate(specs):
        fig, ax = plt.subplots(figsize=(8, 3.2))
        cols = [c for n in spec.signals for c in columns(df, n)]
        # one panel, one unit: the first declared one; a signal of another quantity keeps its
        # own and says so in the legend
        ref = next((units[c] for c in cols if units.get(c)), None)
        shown = set()
        for col in cols:
            f, label, shown_unit = _in_unit(units.get(col), ref, col)
            ax.plot(df.index, df[col] * f, label=label, lw=1.0)
            shown.add(shown_unit)
        unit = shown - {None}
        ax.set_ylabel(spec.ylabel or (unit.pop() if len(unit) == 1 else ""))
        ax.set_xlabel("t [s]")
        ax.set_title(spec.title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        fig.tight_layout()
        path = out_dir / f"fig_{i + 1:02d}_{_slug(spec.title)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _in_unit(unit: str | None, ref: str | None, col: str) -> tuple[float, str, str | None]:
    """Factor from ``unit`` to the panel's ``ref``, the legend label and the unit shown."""
    from .errors import UnitError
    from .units import factor

    try:
        return factor(unit, ref), col, ref if unit is not None else None
    except UnitError:
        return 1.0, f"{col} [{unit}]", unit


def write_report(result: RunResult, plan: Plan, out_dir: Path) -> Path:
    """Write metrics.csv, the figures and report.md into ``out_dir``; returns report.md."""
    scn = plan.scenario
    df = result.signals
    table = evaluate(df, scn.metrics) if scn.metrics else pd.DataFrame()
    if not table.empty:
        table.to_csv(out_dir / "metrics.csv", index=False)
    figs = figures(df, scn.report.figures, out_dir) if len(df) > 1 else []
    lines = [f"# {scn.report.title or scn.name}", ""]
    if scn.description:
        lines += [scn.description.strip(), ""]
    status = "complete" if result.complete else f"INCOMPLETE ({result.error})"
    if result.complete and result.reason:
        status = f"complete, {result.reason}"
    lines += [
        "| run | |", "|---|---|",
        f"| status | {status} |",
        f"| simulated | {result.simulated_s:g} s of {scn.duration:g} s |",
        f"| wall time | {result.wall_time_s:.2f} s |",
        f"| real-time factor | {result.real_time_factor:.1f} x |",
        f"| seed | {scn.seed} |",
        f"| base step | {plan.h * 1e3:g} ms, {plan.algorithm} |", "",
    ]
    if not table.empty:
        lines += ["## Metrics", "", "| metric | signal | reference | window | value | unit |",
                  "|---|---|---|---|---|---|"]
        for r in table.itertuples():
            window = _window(r.start_s, r.stop_s)
            lines.append(f"| {r.metric} | {r.signal} | {r.reference} | {window} | "
                         f"{r.value:.6g} | {r.unit} |")
        lines.append("")
    if figs:
        lines += ["## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figs] + [""]
    busy = sorted(result.component_time_s.items(), key=lambda kv: -kv[1])
    lines += ["## Time per component", "", "| component | time [s] |", "|---|---|"]
    lines += [f"| {n} | {s:.3f} |" for n, s in busy] + [""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path


def _window(start: float | None, stop: float | None) -> str:
    if start is None and stop is None:
        return "all"
    a = "0" if start is None else f"{start:g}"
    b = "end" if stop is None else f"{stop:g}"
    return f"{a}-{b} s"


def compare(run_dirs: list[Path]) -> pd.DataFrame:
    """The metrics of several run folders side by side: one row per (metric, signal), one
    column per run (named after its scenario). Runs without metrics.csv are skipped."""
    import json

    tables = []
    for d in run_dirs:
        d = Path(d)
        path = d / "metrics.csv"
        if not path.exists():
            raise FileNotFoundError(f"{d}: no metrics.csv (not a run folder, or a scenario "
                                    "without metrics)")
        name = json.loads((d / "run.json").read_text())["scenario"] if (
            d / "run.json").exists() else d.name
        t = pd.read_csv(path, keep_default_na=False)
        t["run"] = name
        tables.append(t)
    if not tables:
        return pd.DataFrame()
    all_ = pd.concat(tables)
    out = all_.pivot_table(index=["metric", "signal", "unit"], columns="run", values="value",
                           sort=False)
    return out[[t["run"].iloc[0] for t in tables]]
