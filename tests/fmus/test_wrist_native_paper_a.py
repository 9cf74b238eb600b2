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


class _NativeExocosim:
    """What the findings module sees as ``exocosim``: every simulate gets the override (its
    cache of runs then holds native runs only); the runs are counted."""

    runs: list[str] = []

    def __getattr__(self, name: str):
        return getattr(exocosim, name)

    def simulate(self, source, overrides=None, **kwargs):
        self.runs.append(str(source))
        return exocosim.simulate(source, [*(overrides or []), SWAP], **kwargs)


def _findings():
    spec = importlib.util.spec_from_file_location("paper_a_findings_with_native", FINDINGS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.exocosim = _NativeExocosim()
    return module


def _cases(module) -> list[tuple[str, dict]]:
    """Every test of the findings module with each of its parametrizations."""
    cases = []
    for name, f in sorted(vars(module).items()):
        if not (name.startswith("test_") and inspect.isfunction(f)):
            continue
        marks = [m for m in getattr(f, "pytestmark", []) if m.name == "parametrize"]
        kwargs = [{}]
        for m in marks:
            arg, values = m.args[0], m.args[1]
            kwargs = [{**k, arg: v} for k in kwargs for v in values]
        cases += [(name, k) for k in kwargs]
    return cases


FINDINGS_MODULE = _findings()
CASES = _cases(FINDINGS_MODULE)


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


@pytest.mark.parametrize("name, kwargs", CASES,
                         ids=[n + "".join(f"[{v}]" for v in k.values()) for n, k in CASES])
def test_paper_a_finding_holds_with_the_native_wrist(name, kwargs, request):
    """The finding ``name`` of tests/evals/test_paper_a_findings.py (with its parameters), every
    run of it with the native wrist (the module's exocosim.simulate appends the override)."""
    test = getattr(FINDINGS_MODULE, name)
    fixtures = {p: request.getfixturevalue(p) for p in inspect.signature(test).parameters
                if p not in kwargs}
    test(**kwargs, **fixtures)
    assert _NativeExocosim.runs, "no finding ran a scenario"
