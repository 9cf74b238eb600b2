"""Run folders round-trip through exocosim.load; the CLI's commands and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd

import exocosim
from cosim.cli import main


def scenario_file(tmp_path, test_fmus, extra=""):
    p = tmp_path / "s.yaml"
    p.write_text(f"""\
name: roundtrip
duration: 0.2
seed: 11
components:
  osc: {{fmu: {test_fmus['oscillator']}, parameters: {{s: 30}}}}
  src: {{fmu: {test_fmus['source']}}}
  g: {{fmu: {test_fmus['gain']}}}
connections:
  - osc.x -> g.u
record: [osc.x, osc.v, g.y, src.y]
metrics:
  - {{kind: rms, a: osc.x}}
  - {{kind: rmse, a: g.y, b: osc.x, start: 0.1 s}}
report:
  figures:
    - {{title: position, signals: [osc.x, g.y]}}
{extra}""")
    return p


def test_run_folder_round_trip(tmp_path, test_fmus):
    run = exocosim.run(scenario_file(tmp_path, test_fmus), out=tmp_path / "results",
                       progress=False)
    df = exocosim.load(run.folder)
    pd.testing.assert_frame_equal(df, run.result.signals)
    assert df.index.name == "t" and len(df) == 201
    rec = json.loads((run.folder / "run.json").read_text())
    assert rec["complete"] and rec["seed"] == 11 and rec["real_time_factor"] > 0
    assert set(rec["component_time_s"]) == {"osc", "src", "g"}
    assert rec["versions"]["fmpy"] and len(rec["fmus"]["osc"]["sha256"]) == 64
    assert (run.folder / "scenario.resolved.yaml").exists()
    metrics = pd.read_csv(run.folder / "metrics.csv")
    x = df["osc.x"].to_numpy()
    assert metrics.loc[0, "value"] == np.sqrt(np.mean(x ** 2))
    late = df[df.index >= 0.1]
    assert np.isclose(metrics.loc[1, "value"],
                      np.sqrt(np.mean((late["g.y"] - late["osc.x"]) ** 2)), rtol=1e-12)
    assert (run.folder / "fig_01_position.png").stat().st_size > 1000
    assert "## Metrics" in (run.folder / "report.md").read_text()
    # the resolved scenario runs again to the same signals
    again = exocosim.simulate(run.folder / "scenario.resolved.yaml")
    pd.testing.assert_frame_equal(again.signals, df)


def test_cli_validate_run_inspect(tmp_path, test_fmus, capsys):
    p = scenario_file(tmp_path, test_fmus)
    assert main(["validate", str(p), "--plan"]) == 0
    out = capsys.readouterr().out
    assert "osc.x -> g.u" in out and "order:" in out
    assert main(["run", str(p), "--out", str(tmp_path / "r"), "--no-progress",
                 "--set", "osc.s=40"]) == 0
    assert "real time" in capsys.readouterr().out
    assert main(["inspect", str(test_fmus["oscillator"])]) == 0
    out = capsys.readouterr().out
    assert "fail_at" in out and "parameter" in out


def test_cli_bad_input_exits_2_with_location(tmp_path, test_fmus, capsys):
    p = scenario_file(tmp_path, test_fmus, extra="bogus: 1\n")
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    line = len(p.read_text().splitlines())
    assert f"{p}:{line} [bogus]" in err and "unknown field 'bogus'" in err


def test_cli_failed_run_exits_1_and_keeps_results(tmp_path, test_fmus):
    p = scenario_file(tmp_path, test_fmus)
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(p), "--no-progress",
                        "--out", str(tmp_path / "r"), "--set", "osc.fail_at=0.1"],
                       capture_output=True, text=True)
    assert r.returncode == 1
    # pythonfmu reports do_step returning False as Discard
    assert "component 'osc': fmi2DoStep returned Discard" in r.stderr
    assert "t = 0.1" in r.stderr
    (folder,) = (tmp_path / "r").iterdir()
    df = exocosim.load(folder)
    assert len(df) == 101 and not df.attrs["run"]["complete"]
    assert "INCOMPLETE" in (folder / "report.md").read_text()


def test_compare_runs_side_by_side(tmp_path, test_fmus, capsys):
    p = scenario_file(tmp_path, test_fmus)
    a = exocosim.run(p, out=tmp_path / "r", progress=False)
    b = exocosim.run(p, ["osc.s=90", "name=stiffer"], out=tmp_path / "r", progress=False)
    assert main(["compare", str(a.folder), str(b.folder)]) == 0
    out = capsys.readouterr().out
    assert a.folder.name in out and b.folder.name in out
    from cosim.compare import compare

    table = compare([a.folder, b.folder])
    assert list(table.columns) == [a.folder.name, b.folder.name]
    assert table.loc[("parameter", "components.osc.parameters.s", "")].tolist() == [30, 90]
    assert table.loc[("parameter", "name", "")].tolist() == ["roundtrip", "stiffer"]
    ma = pd.read_csv(a.folder / "metrics.csv")
    assert table.loc[("rms", "osc.x", "")].iloc[0] == ma["value"].iloc[0]
