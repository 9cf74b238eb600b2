"""The library calls behind the CLI: validate, run, and write a run folder.

Validating imports the scenario schema, the plan and what the scenario names (block classes,
FMU model descriptions); the master, results and reports (pandas, matplotlib, scipy.signal)
are imported only by the calls that run.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .plan import Plan, build_plan, loop_summary
from .scenario import load_scenario

if TYPE_CHECKING:
    from .master import RunResult

log = logging.getLogger(__name__)

#: default root of run folders: ./results
RESULTS_ROOT = Path("results")


def plan_scenario(source: str | Path | dict, overrides: list[str] | None = None) -> Plan:
    """Load and resolve a scenario without running it (raises ScenarioError on problems)."""
    scn, loc = load_scenario(source, overrides)
    plan = build_plan(scn, loc)
    if scn.study is not None:
        study_class(scn, loc)          # the study's class and parameters are checked too
    if plan.unconnected:
        log.warning("unconnected inputs keep their start values: %s", ", ".join(plan.unconnected))
    for loop in plan.loops:
        log.warning("direct-feedthrough loop, broken by a one-tick delay: %s",
                    loop_summary(loop))
    return plan


def simulate(source: str | Path | dict | Plan, overrides: list[str] | None = None, *,
             progress: bool | None = None) -> RunResult:
    """Run a scenario in memory and return its :class:`RunResult` (nothing written)."""
    from .master import Master

    plan = source if isinstance(source, Plan) else plan_scenario(source, overrides)
    with Master(plan) as master:
        return master.run(progress=progress)


def study_class(scn, loc):  # noqa: ANN001, ANN201 - Scenario, Located -> type[Study]
    """The scenario's study class, its parameters validated (located errors)."""
    from pydantic import ValidationError

    from .errors import ScenarioError
    from .scenario import pydantic_errors
    from .study import resolve_study

    try:
        cls = resolve_study(scn.study.model_dump())
    except ScenarioError as exc:
        raise ScenarioError([loc.problem(("study", "kind"), exc.problems[0].message)]) from None
    try:
        cls.Params(**scn.study.parameters)
    except ValidationError as exc:
        raise ScenarioError([loc.problem(("study", "parameters", *path), err["msg"])
                             for path, err in pydantic_errors(exc)]) from None
    return cls


def run_study(source: str | Path | dict, overrides: list[str] | None = None, *,
              out: str | Path | None = None, progress: bool | None = None):  # noqa: ANN201
    """Run the study a scenario names (``study:``); its episodes are runs of the scenario.
    Returns the :class:`cosim.study.StudyResult`."""
    scn, loc = load_scenario(source, overrides)
    if scn.study is None:
        from .errors import ScenarioError

        raise ScenarioError(f"{source}: has no 'study' section")
    plan_scenario(source, overrides)                    # the episode must be valid as a run
    study = study_class(scn, loc)(scn.study.parameters, source, list(overrides or []),
                                  scn.name)
    return study.run(Path(out) if out is not None else RESULTS_ROOT, progress)


@dataclass
class Run:
    result: RunResult
    plan: Plan
    folder: Path


def run(source: str | Path | dict, overrides: list[str] | None = None, *,
        out: str | Path | None = None, progress: bool | None = None, csv: bool = False,
        report: bool = True) -> Run:
    """Run a scenario and write its folder (signals, resolved scenario, run record, report)."""
    from .master import Master
    from .report import write_report
    from .results import run_dir_for, write_run

    plan = plan_scenario(source, overrides)
    with Master(plan) as master:
        result = master.run(progress=progress)
    folder = run_dir_for(plan, Path(out) if out is not None else RESULTS_ROOT)
    write_run(result, plan, folder, csv=csv)
    if report:
        write_report(result, plan, folder)
    return Run(result, plan, folder)
