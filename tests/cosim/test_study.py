"""Studies: a scenario that names a study runs it; each episode is an ordinary run."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from cosim.api import plan_scenario, simulate
from cosim.cli import main
from cosim.errors import ScenarioError

HERE = Path(__file__).parent


def scenario(tmp_path: Path, study: dict) -> Path:
    data = {
        "name": "gains", "duration": "0.01 s", "step": "1 ms",
        "components": {
            "src": {"block": f"{HERE / 'blocks_for_tests.py'}:RadSource"},
            "g": {"block": f"{HERE / 'blocks_for_tests.py'}:DegGain"},
        },
        "connections": [{"from": "src.y", "to": "g.u", "units": "ignore"}],
        "study": study,
    }
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def study(**parameters) -> dict:
    return {"kind": f"{HERE / 'study_for_tests.py'}:Gains", "parameters": parameters}


def test_run_runs_the_study_and_each_episode_is_a_run(tmp_path, capsys):
    path = scenario(tmp_path, study(gains=[1.0, 3.0]))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    (folder,) = (tmp_path / "out").iterdir()
    episodes = sorted(p.name.split("-")[0] for p in folder.iterdir() if p.is_dir())
    assert episodes == ["episode_0", "episode_1"]
    finals = [float(x) for x in (folder / "finals.txt").read_text().split()]
    single = simulate(path).signals["g.y[1]"].iloc[-1]   # one run ignores the study key
    assert finals == pytest.approx([single, 3.0 * single])
    assert "finals" in capsys.readouterr().out


def test_study_parameters_and_class_are_checked_at_validate(tmp_path):
    with pytest.raises(ScenarioError, match=r"study\.parameters\.gain"):
        plan_scenario(scenario(tmp_path, study(gain=[2.0])))
    with pytest.raises(ScenarioError, match=r"study\.kind.*not a subclass of cosim.study.Study"):
        plan_scenario(scenario(tmp_path, {"kind": f"{HERE / 'blocks_for_tests.py'}:DegGain"}))
    with pytest.raises(ScenarioError, match=r"study\.kind"):
        plan_scenario(scenario(tmp_path, {"kind": "experiments.nothing.Here"}))
