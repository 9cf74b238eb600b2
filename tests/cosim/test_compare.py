"""exocosim compare tells runs apart by folder and never aggregates (issue 13, item 1); empty
metrics of shortened runs are NaN with a reason, windows and units shown right (item 2)."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

import exocosim
from cosim.cli import main
from cosim.compare import compare


def write(tmp_path, test_fmus):
    p = tmp_path / "s.yaml"
    p.write_text(f"""\
name: cmp
duration: 1.0
components:
  osc: {{fmu: {test_fmus['oscillator']}, parameters: {{s: 30, c: 0.5}}}}
  g: {{fmu: {test_fmus['gain']}}}
connections: [osc.x -> g.u]
metrics:
  - {{kind: rms, a: osc.x, start: 0.5 s}}
  - {{kind: lag, a: g.y, b: osc.x, start: 0.5 s, stop: 0.9 s}}
  - {{kind: band_power_db, a: osc.x, band: [0.5, 1.5], start: 0.5 s}}
""")
    return p


def test_runs_of_one_scenario_are_columns_by_folder_never_averaged(tmp_path, test_fmus):
    p = write(tmp_path, test_fmus)
    runs = [exocosim.run(p, [f"osc.s={s}", f"osc.c={c}"], out=tmp_path / "r", progress=False)
            for s, c in itertools.product([20, 80], [0.1, 2.0])]
    table = compare([r.folder for r in runs])
    assert list(table.columns) == [r.folder.name for r in runs]
    # the varied parameters first, one value per run
    assert table.loc[("parameter", "components.osc.parameters.s", "")].tolist() == [20, 20,
                                                                                      80, 80]
    assert table.loc[("parameter", "components.osc.parameters.c", "")].tolist() == [0.1, 2.0,
                                                                                      0.1, 2.0]
    # each column is its own run's value (the oracle: its metrics.csv and its signals)
    values = table.loc[("rms", "osc.x", "")].astype(float).to_numpy()
    for r, v in zip(runs, values):
        x = exocosim.load(r.folder)["osc.x"].loc[0.5 - 1e-12:].to_numpy()
        assert v == pytest.approx(np.sqrt(np.mean(x ** 2)), rel=1e-12)
    assert len(set(values)) == 4
    assert table.loc[("lag", "g.y", "s")].notna().all()


def test_a_shortened_run_has_nan_metrics_with_reasons_and_compare_works(tmp_path, test_fmus,
                                                                         capsys):
    p = write(tmp_path, test_fmus)
    full = exocosim.run(p, out=tmp_path / "r", progress=False)
    short = exocosim.run(p, ["duration=0.3s"], out=tmp_path / "r", progress=False)
    m = pd.read_csv(short.folder / "metrics.csv")
    assert m["value"].isna().all()
    # empty windows keep their kind's unit (lag in s, band power in dB, not the signal's)
    assert m.set_index("kind")["unit"].fillna("").to_dict() == {"rms": "", "lag": "s",
                                                               "band_power_db": "dB"}
    report = (short.folder / "report.md").read_text()
    assert "| 0.5-end s | n/a (the window starts at 0.5 s; the run ended at 0.3 s) |" in report
    assert "| 0.5-0.9 s |" in report and "nan" not in report
    assert main(["compare", str(full.folder), str(short.folder)]) == 0
    out = capsys.readouterr().out
    assert "duration" in out and "nan" in out.lower()
    table = compare([full.folder, short.folder])
    assert table.loc[("rms", "osc.x", ""), short.folder.name] != table.loc[
        ("rms", "osc.x", ""), short.folder.name]  # NaN
    assert table.loc[("parameter", "duration", "")].tolist() == [1.0, 0.3]


def test_folders_of_the_same_name_stay_apart(tmp_path, test_fmus):
    p = write(tmp_path, test_fmus)
    a = exocosim.run(p, folder=tmp_path / "x" / "run", progress=False)
    b = exocosim.run(p, ["osc.s=70"], folder=tmp_path / "y" / "run", progress=False)
    table = compare([a.folder, b.folder])
    assert list(table.columns) == ["x/run", "y/run"]
    with pytest.raises(FileNotFoundError, match="not a run folder"):
        compare([tmp_path])
