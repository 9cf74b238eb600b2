"""Start-up costs of the command line: ``--help`` and ``validate`` in fresh processes, against
a bare interpreter in the same run; and the plan of a scenario in one process.

    python benchmarks/bench_startup.py [--scenario fig8_disturbed] [--repeats 7]

Each command runs ``--repeats`` times in a new ``python`` process from this checkout
(``python -m cosim.cli``), after one unmeasured warm-up run (bytecode, numba and FMU caches
and the OS file cache are then warm: "after the first import"). Medians are printed, and the
ratios to ``python -c pass`` measured in between, so that a loaded machine shows as a larger
baseline rather than a slower command. Targets (issue 14): validate of Fig. 8 under 1 s,
``--help`` under 0.5 s.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios" / "paper_a"


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def median_of(cmd: list[str], repeats: int) -> float:
    wall(cmd)  # warm-up, not measured
    return statistics.median(wall(cmd) for _ in range(repeats))


def in_process(scenario: Path, repeats: int) -> tuple[float, float]:
    """Medians of loading the scenario and of planning it, in this process (imports warm)."""
    sys.path.insert(0, str(ROOT))
    import logging

    logging.disable(logging.WARNING)
    from cosim.plan import build_plan
    from cosim.scenario import load_scenario

    build_plan(*load_scenario(scenario))  # imports, FMU builds
    loads, plans = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        scn, loc = load_scenario(scenario)
        t1 = time.perf_counter()
        build_plan(scn, loc)
        t2 = time.perf_counter()
        loads.append(t1 - t0)
        plans.append(t2 - t1)
    return statistics.median(loads), statistics.median(plans)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="fig8_disturbed")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    scenario = SCENARIOS / f"{args.scenario}.yaml"
    py = sys.executable
    bare = median_of([py, "-c", "pass"], args.repeats)
    help_s = median_of([py, "-m", "cosim.cli", "--help"], args.repeats)
    validate_s = median_of([py, "-m", "cosim.cli", "validate", str(scenario)], args.repeats)
    bare_after = median_of([py, "-c", "pass"], args.repeats)
    base = 0.5 * (bare + bare_after)
    load_s, plan_s = in_process(scenario, args.repeats)
    print(f"python -c pass {bare:.3f} / {bare_after:.3f} s (before / after), medians of "
          f"{args.repeats}")
    print(f"BENCH startup_help {help_s:.3f} s")
    print(f"BENCH startup_help_over_bare_python {help_s / base:.2f} ratio")
    print(f"BENCH startup_validate_{args.scenario} {validate_s:.3f} s")
    print(f"BENCH startup_validate_over_bare_python {validate_s / base:.2f} ratio")
    print(f"BENCH load_scenario_{args.scenario} {load_s * 1e3:.1f} ms")
    print(f"BENCH build_plan_{args.scenario} {plan_s * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
