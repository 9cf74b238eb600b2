"""The library calls behind the CLI: validate, run, and write a run folder.

Validating imports the scenario schema, the plan and what the scenario names (block classes,
FMU model descriptions); the master, results and reports (pandas, matplotlib, scipy.signal)
are imported only by the calls that run.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .graph import loop_summary
from .plan import Plan, build_plan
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
             progress: bool | None = None, timeout_s: float | None = None,
             step_timeout_s: float | None = None) -> RunResult:
    """Run a scenario in memory and return its :class:`RunResult` (nothing written). Ctrl-C
    stops it at the next tick boundary (``error_kind == "interrupted"``)."""
    from .interrupts import guard
    from .master import Master

    plan = source if isinstance(source, Plan) else plan_scenario(source, overrides)
    with guard(timeout_s=timeout_s, step_timeout_s=step_timeout_s) as stop, \
            Master(plan) as master:
        master.build(stop)
        return master.run(progress=progress, stop=stop)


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
        report: bool = True, folder: str | Path | None = None, timeout_s: float | None = None,
        step_timeout_s: float | None = None, grace_s: float = 5.0,
        exit_on_hang: bool = False, crash_log: bool = False) -> Run:
    """Run a scenario and write its folder (signals, resolved scenario, run record, report).

    The output is checked before anything is built (:func:`cosim.results.check_output`); the
    folder is made after the components are built, and the signals stream into it during the
    run. ``folder`` gives the exact folder instead of a new one under ``out``.

    Ctrl-C and SIGTERM stop the run at the next tick boundary; ``timeout_s`` bounds its wall
    time and ``step_timeout_s`` one component call. A call that does not return (a hung C
    FMU; see :mod:`cosim.interrupts`) has its run's results written from the watchdog, which
    then ends the process if ``exit_on_hang`` (the command line does). ``crash_log``: a
    segfault or abort writes the Python stacks to ``crash.txt`` in the folder."""
    from .interrupts import EXIT_CODES, guard
    from .master import Master, RunResult
    from .results import RunFolder, check_output

    plan = plan_scenario(source, overrides)
    root = Path(folder).parent if folder is not None else Path(
        out if out is not None else RESULTS_ROOT)
    check_output(root, plan)
    state: dict = {}

    def on_hang(message: str, stop) -> None:  # noqa: ANN001 - the watchdog's Stop
        rf, master = state.get("folder"), state.get("master")
        if rf is not None:
            ticks = max(stop.where[1], 0)
            recorder = getattr(master, "recorder", None)
            if recorder is not None:
                try:
                    recorder.finish(ticks)
                except Exception as exc:  # noqa: BLE001 - say it, keep going to the record
                    rf.notes.append(f"writing the last rows failed: {exc}")
            kind = stop.kind if stop.kind in EXIT_CODES else "hang"
            rf.finish(RunResult.stopped(plan, ticks, message, kind,
                                        time.monotonic() - state["t0"]), csv=csv,
                      report=report)
            _close_crash_log(state)
        if exit_on_hang:
            import sys

            where = f"; results kept in {rf.path}" if rf is not None else ""
            print(f"error: {message}{where}", file=sys.stderr, flush=True)
            os._exit(EXIT_CODES.get(stop.kind, 1))

    state["t0"] = time.monotonic()
    with guard(timeout_s=timeout_s, step_timeout_s=step_timeout_s, grace_s=grace_s,
               on_hang=on_hang) as stop:
        with Master(plan) as master:
            state["master"] = master
            master.build(stop)
            rf = state["folder"] = RunFolder.create(plan, root, folder, overrides)
            if crash_log:
                _open_crash_log(state, rf.path)
            result = master.run(progress=progress, recorder=rf.sink(), stop=stop)
            stop.phase = "finish"
            rf.finish(result, csv=csv, report=report)
            result.attach(rf.path)
            stop.phase = "close"
        _close_crash_log(state)
    return Run(result, plan, rf.path)


def _open_crash_log(state: dict, folder: Path) -> None:
    import faulthandler

    state["crash"] = open(folder / "crash.txt", "w")  # noqa: SIM115 - kept open for the run
    faulthandler.enable(state["crash"], all_threads=True)


def _close_crash_log(state: dict) -> None:
    import faulthandler

    f = state.pop("crash", None)
    if f is None:
        return
    faulthandler.disable()
    f.close()
    path = Path(f.name)
    if path.exists() and path.stat().st_size == 0:
        path.unlink()
