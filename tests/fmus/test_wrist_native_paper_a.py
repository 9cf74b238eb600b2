"""Paper A with the native wrist swapped in by one override, ``plant.fmu=wrist_plant_native``,
as a user would: every paper A scenario runs, and every finding of
tests/evals/test_paper_a_findings.py holds (those tests are run here unchanged, with the
override added to each of their runs, so they follow that file as it changes)."""

from __future__ import annotations

import importlib.util
import inspect
import logging
from pathlib import Path

import pytest

import exocosim

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios" / "paper_a").glob("*.yaml"))
FINDINGS = ROOT / "tests" / "evals" / "test_paper_a_findings.py"
SWAP = "plant.fmu=wrist_plant_native"
pytestmark = pytest.mark.slow


def _findings():
    spec = importlib.util.spec_from_file_location("paper_a_findings_with_native", FINDINGS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FINDINGS_MODULE = _findings()
TESTS = sorted(n for n, f in vars(FINDINGS_MODULE).items()
               if n.startswith("test_") and inspect.isfunction(f))


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_paper_a_scenario_runs_with_the_native_wrist(scenario):
    logging.getLogger("cosim").setLevel(logging.ERROR)
    # 2 s of each (their events, such as the planner's stop at 40 s, lie beyond and are
    # dropped; the findings below run the long versions, events included)
    plan = exocosim.plan_scenario(scenario, ["duration=2s", "events=[]", SWAP])
    assert plan.components["plant"].fmu_info.model_name == "wrist_plant_native"
    res = exocosim.simulate(plan, progress=False)
    assert res.complete, res.error
    q = res.signals[["plant.q[1]", "plant.q[2]"]].to_numpy()
    assert q.shape[0] == 2001 and abs(q).max() > 1e-4        # the wrist moves


@pytest.mark.parametrize("name", TESTS)
def test_paper_a_finding_holds_with_the_native_wrist(name, monkeypatch, request):
    """The finding ``name`` of tests/evals/test_paper_a_findings.py, every run of it with the
    native wrist (exocosim.simulate gets the override appended)."""
    simulate = exocosim.simulate
    runs: list[str] = []

    def with_native(source, overrides=None, **kwargs):
        runs.append(str(source))
        return simulate(source, [*(overrides or []), SWAP], **kwargs)

    monkeypatch.setattr(exocosim, "simulate", with_native)
    test = getattr(FINDINGS_MODULE, name)
    test(**{p: request.getfixturevalue(p) for p in inspect.signature(test).parameters})
    assert runs, f"{name} ran no scenario through exocosim.simulate"
