"""exocosim validate runs no user code beyond imports and the class-level declarations of
blocks: no block setup, no FMU instantiation, no unpacking, no compile (issue 13, item 14)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import exocosim
from cosim.cli import main

ROOT = Path(__file__).resolve().parents[2]


def mine() -> set[str]:
    return {n for n in os.listdir(tempfile.gettempdir())
            if n.startswith(f"exocosim-{os.getpid()}-")}


def test_validate_instantiates_no_fmu_and_unpacks_nothing(tmp_path, faulty, monkeypatch,
                                                          capsys):
    marker = tmp_path / "instantiated.txt"
    monkeypatch.setenv("EXOCOSIM_TEST_MARKER", str(marker))
    p = tmp_path / "s.yaml"
    p.write_text(f"name: v\nduration: 0.01\ncomponents:\n"
                 f"  f: {{fmu: {faulty['py']}}}\n  c: {{fmu: {faulty['c']}}}\n"
                 "connections: [f.y -> c.u]\n")
    before = mine()
    assert main(["validate", str(p)]) == 0
    assert not marker.exists() and mine() == before
    capsys.readouterr()
    # the same scenario run: the FMU is instantiated once, and its folder removed afterwards
    assert exocosim.simulate(p).complete
    assert marker.read_text() == "instantiated\n" and mine() == before


def test_validating_a_paper_scenario_imports_no_numba_and_builds_no_block():
    code = ("import sys; from cosim.api import plan_scenario; "
            "plan_scenario('scenarios/paper_a/fig8_disturbed.yaml'); "
            "print('numba' in sys.modules, 'matplotlib' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False"]
