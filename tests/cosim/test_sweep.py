"""Sweeps through a local Dask cluster of processes: every variant runs once, a crashing one is
recorded and the others go on, one summary table, folders named by variant (item 8)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import numpy as np
import pandas as pd
import pytest

import exocosim
from cosim.compare import compare
from cosim.sweep import Variant, grid, parse_grid, sweep


def test_grid_is_full_factorial_with_seeds():
    axes = parse_grid(["a.k=1,2", "b.m=x,y,z"])
    assert axes == {"a.k": [1, 2], "b.m": ["x", "y", "z"]}
    vs = grid(axes, seeds=2, base_seed=10)
    assert len(vs) == 12 and vs[0].overrides == ("a.k=1", "b.m=x", "seed=10")
    assert vs[0].folder(0) == "01_a.k=1_b.m=x_seed=10"
    assert vs[0].parameters() == {"a.k": 1, "b.m": "x", "seed": 10}
    assert Variant(("x.path=/a b",)).folder(4) == "05_x.path=_a_b"
    with pytest.raises(ValueError, match="NAME=V1,V2"):
        parse_grid(["a.k"])


@pytest.mark.slow
def test_sweep_runs_each_variant_once_and_a_crash_does_not_stop_it(tmp_path, test_fmus,
                                                                  faulty):
    p = tmp_path / "s.yaml"
    p.write_text(f"name: sw\nduration: 0.2\ncomponents:\n"
                 f"  osc: {{fmu: {test_fmus['oscillator']}}}\n"
                 f"  f: {{fmu: {faulty['c']}, parameters: {{at_s: 0.05}}}}\n"
                 "record: [osc.x, f.count]\nmetrics: [{kind: rms, a: osc.x}]\n")
    # f.mode 3 segfaults the run at t = 0.05 s; osc.fail_at 0.1 stops it cleanly at 0.1 s
    variants = grid({"osc.s": [10, 40], "f.mode": [0, 3], "osc.fail_at": [-1, 0.1]})
    table = sweep(p, variants, out=tmp_path / "r", workers=2)
    folder = tmp_path / "r" / os.path.basename(table.attrs["folder"])
    assert len(table) == 8 and table["variant"].tolist() == [v.label for v in variants]
    crashed = table["f.mode"] == 3
    assert table.loc[crashed, "status"].eq("crashed").all()
    assert table.loc[crashed, "exit_code"].eq(-11).all()
    assert table.loc[crashed, "error"].str.startswith("the run was killed by SIGSEGV in File "
                                                      '"').all()
    stopped = ~crashed & (table["osc.fail_at"] == 0.1)
    assert table.loc[stopped, "status"].eq("incomplete").all()
    assert table.loc[~crashed & ~stopped, "status"].eq("complete").all()
    # each variant ran once: one folder each, named by the variant, its steps counted once
    assert sorted(x.name for x in folder.iterdir() if x.is_dir()) == sorted(table["folder"])
    for row in table.itertuples():
        df = exocosim.load(folder / row.folder)
        alone = exocosim.simulate(p, row.variant.split()).signals if row.status != "crashed" \
            else None
        if alone is not None:
            np.testing.assert_array_equal(df["osc.x"], alone["osc.x"])
            np.testing.assert_array_equal(df["f.count"], np.arange(len(df)))
    # the summary on disk: parameters, status, metrics
    on_disk = pd.read_csv(folder / "sweep.csv")
    assert list(on_disk["status"]) == list(table["status"])
    assert pd.read_parquet(folder / "sweep.parquet")["exit_code"].tolist() == list(
        table["exit_code"])
    ok = table["status"] == "complete"
    assert table.loc[ok, "rms osc.x"].notna().all()
    # compare reads the sweep folder: one column per variant
    assert list(compare([folder]).columns) == list(table["variant"])
    exocosim.simulate(p, ["duration=0.01"])  # removes what the crashed runs left behind
    assert not [n for n in os.listdir(tempfile.gettempdir())
                if n.startswith("exocosim-") and n.split("-")[1].isdigit()
                and not os.path.exists(f"/proc/{n.split('-')[1]}")]


@pytest.mark.slow
def test_sweep_cli_keeps_dask_quiet_and_writes_the_summary(tmp_path, test_fmus):
    p = tmp_path / "s.yaml"
    p.write_text(f"name: q\nduration: 0.05\ncomponents:\n"
                 f"  osc: {{fmu: {test_fmus['oscillator']}}}\n")
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(p), "--grid",
                        "osc.s=10,20", "--workers", "2", "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "distributed" not in r.stderr and " - INFO - " not in r.stderr
    assert "01_osc.s=10" in r.stdout and "sweep.csv" in r.stdout
