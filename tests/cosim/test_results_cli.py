"""Run folders round-trip through exocosim.load; the CLI's commands and exit codes; the
metrics and the figure of a run against oracles (the oscillator's exact discrete solution,
the curves read back from the PNG)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from scipy.linalg import solve_discrete_lyapunov

import exocosim
from cosim.cli import main

H = 1e-3


def scenario_file(tmp_path, test_fmus, extra=""):
    p = tmp_path / "s.yaml"
    p.write_text(f"""\
name: roundtrip
duration: 0.2
seed: 11
components:
  osc: {{fmu: {test_fmus['oscillator']}, parameters: {{s: 30}}}}
  src: {{fmu: {test_fmus['source']}}}
  g: {{fmu: {test_fmus['gain']}, parameters: {{k: 3}}}}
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


def oscillator_sum_of_squares(k0: int, k1: int, s: float = 30.0, c: float = 0.5,
                              x0: float = 1.0) -> float:
    """sum_{k=k0}^{k1} x_k^2 of the test oscillator (m = 1, semi-implicit Euler at h, no
    force) in closed form: z_k = A^k z_0, and sum_k (A^k)^T Q A^k = X - (A^n)^T X A^n with
    X the solution of the discrete Lyapunov equation A^T X A - X + Q = 0."""
    # v' = v + h (-c v - s x), x' = x + h v'
    A = np.array([[1.0 - H * H * s, H * (1.0 - H * c)], [-H * s, 1.0 - H * c]])  # z = (x, v)
    Q = np.diag([1.0, 0.0])
    X = solve_discrete_lyapunov(A.T, Q)
    z0 = np.array([x0, 0.0])

    def tail(k: int) -> float:
        z = np.linalg.matrix_power(A, k) @ z0
        return float(z @ X @ z)

    return tail(k0) - tail(k1 + 1)


def curve_match(png, t: np.ndarray, y: np.ndarray, color: str, ylim: tuple[float, float],
                tol_px: float = 3.0) -> float:
    """Share of the plot's pixel columns where a pixel of ``color`` lies within ``tol_px`` of
    where the curve (t, y) should be drawn. The axes box is found from its black frame; the
    data limits are matplotlib's default, the data range plus 5 % margins."""
    import matplotlib.image as mpimg
    from matplotlib.colors import to_rgb

    img = mpimg.imread(png)[:, :, :3]
    dark = np.all(img < 0.5, axis=2)
    rows, cols = np.flatnonzero(dark.mean(axis=1) > 0.6), np.flatnonzero(dark.mean(axis=0) > 0.6)
    top, bottom, left, right = rows.min(), rows.max(), cols.min(), cols.max()
    near = np.linalg.norm(img - np.array(to_rgb(color)), axis=2) < 0.25
    t_lo, t_hi = t[0] - 0.05 * np.ptp(t), t[-1] + 0.05 * np.ptp(t)
    y_lo, y_hi = ylim[0] - 0.05 * np.ptp(ylim), ylim[1] + 0.05 * np.ptp(ylim)
    hits = []
    for col in range(left + 3, right - 2):
        tc = t_lo + (col - left) / (right - left) * (t_hi - t_lo)
        if t[0] <= tc <= t[-1]:
            expect = top + (y_hi - np.interp(tc, t, y)) / (y_hi - y_lo) * (bottom - top)
            drawn = np.flatnonzero(near[top:bottom + 1, col]) + top
            hits.append(len(drawn) > 0 and np.min(np.abs(drawn - expect)) <= tol_px)
    assert len(hits) > 0.8 * (right - left)
    return float(np.mean(hits))


def test_run_folder_round_trip(tmp_path, test_fmus):
    wall = time.perf_counter()
    run = exocosim.run(scenario_file(tmp_path, test_fmus), out=tmp_path / "results",
                       progress=False)
    wall = time.perf_counter() - wall
    df = exocosim.load(run.folder)
    pd.testing.assert_frame_equal(df, run.result.signals)
    assert df.index.name == "t" and len(df) == 201
    rec = json.loads((run.folder / "run.json").read_text())
    assert rec["complete"] and rec["seed"] == 11
    # the real-time factor is simulated over wall time, and the run's wall time lies inside
    # what this test measured around the whole call
    assert rec["simulated_s"] == pytest.approx(0.2, rel=1e-12)
    assert 0 < rec["wall_time_s"] <= wall
    assert rec["real_time_factor"] == pytest.approx(0.2 / rec["wall_time_s"], rel=1e-9)
    # (component_time_s: sampled, with the first step counted once; test_master_run.py)
    assert set(rec["component_time_s"]) == {"osc", "src", "g"}
    assert rec["versions"]["fmpy"] and len(rec["fmus"]["osc"]["sha256"]) == 64
    assert (run.folder / "scenario.resolved.yaml").exists()
    # the metrics against the oscillator's exact discrete solution (x_0 .. x_200); g.y = 3 x
    metrics = pd.read_csv(run.folder / "metrics.csv")
    assert metrics["value"].iloc[0] == pytest.approx(
        np.sqrt(oscillator_sum_of_squares(0, 200) / 201), rel=1e-9)
    assert metrics["value"].iloc[1] == pytest.approx(
        2 * np.sqrt(oscillator_sum_of_squares(100, 200) / 101), rel=1e-9)
    # the figure draws both curves where they belong (and not, say, one of them twice)
    t, x, gy = df.index.to_numpy(), df["osc.x"].to_numpy(), df["g.y"].to_numpy()
    ylim = (min(x.min(), gy.min()), max(x.max(), gy.max()))
    png = run.folder / "fig_01_position.png"
    assert curve_match(png, t, x, "C0", ylim) > 0.95
    assert curve_match(png, t, gy, "C1", ylim) > 0.95
    assert curve_match(png, t, -x, "C0", ylim) < 0.5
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
