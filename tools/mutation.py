"""Mutation testing of exocosim with cosmic-ray: which small bugs does the test suite miss?

Each target is one module and the tests that should catch bugs in it. For a target, the
script copies the repository's tracked files into a work folder (mutants are written to disk
there, never into your checkout), runs the unmutated tests once (they must pass), then lets
cosmic-ray apply one mutation at a time and run the tests, until every mutant is done or the
time cap is reached. A session is kept in the work folder and resumes where it stopped, so a
long target can be run in several capped runs. Not in CI: a run takes minutes to hours.

    python tools/mutation.py --list
    python tools/mutation.py cosim.metrics cosim.units --time-cap-s 900
    python tools/mutation.py cosim.plan --time-cap-s 1800 --show-survivors

It prints one line per target, ``MUTANTS <target> total <n> skipped <n> done <n> killed <n>
survived <n> incompetent <n>`` (skipped: operators left out, see EXCLUDED_OPERATORS), and with
``--show-survivors`` each surviving mutant (line, operator, the changed line). The machine is
shared: the tests run one at a time (cosmic-ray's local distributor), each with a timeout of
a few times the unmutated run.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Target:
    module: str
    tests: tuple[str, ...]


#: module -> the tests that should kill its mutants (kept small: each mutant reruns them)
TARGETS: dict[str, Target] = {
    "cosim.metrics": Target("cosim/metrics.py", ("tests/cosim/test_metrics.py",)),
    "cosim.units": Target("cosim/units.py", ("tests/cosim/test_units_properties.py",
                                             "tests/cosim/test_scenario_errors.py")),
    "cosim.plan": Target("cosim/plan.py", ("tests/cosim/test_plan_behaviour.py",
                                           "tests/cosim/test_scenario_errors.py",
                                           "tests/cosim/test_master_run.py",
                                           "tests/cosim/test_master_jacobi.py",
                                           "tests/cosim/test_master_c_fmus.py")),
    "cosim.master": Target("cosim/master.py", ("tests/cosim/test_master_run.py",
                                               "tests/cosim/test_master_jacobi.py",
                                               "tests/cosim/test_ticks_properties.py")),
    "planners.svr": Target("planners/svr.py", ("tests/planners/test_svr_planner.py",
                                               "tests/planners/test_svr_math.py")),
    "controllers.adaptive": Target("controllers/adaptive.py", (
        "tests/controllers/test_adaptive_controller.py",
        "tests/controllers/test_adaptive_gamma_options.py",
        "tests/controllers/test_adaptive_limits_properties.py")),
}


def copy_repo(dest: Path) -> None:
    """The tracked files of the checkout (as they are on disk) into ``dest``."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = REPO / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def test_command(target: Target) -> list[str]:
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
            "-o", "addopts=--import-mode=importlib", *target.tests]


def baseline(work: Path, target: Target) -> float:
    """Run the unmutated tests in ``work``; their wall time in seconds. Raises if they fail."""
    t0 = time.perf_counter()
    r = subprocess.run(test_command(target), cwd=work, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{target.module}: the unmutated tests fail in {work}; fix them "
                         f"first:\n{r.stdout[-3000:]}")
    return time.perf_counter() - t0


#: operators left out (skipped): swapping an arithmetic operator for a bitwise one, a shift,
#: %, // or ** on float code, or == for "is", mostly raises at once or repeats what the kept
#: swaps (+ <-> -, * <-> /, comparisons among themselves) already test; keeping them would
#: multiply the run time by about four
EXCLUDED_OPERATORS = (
    r"core/ReplaceBinaryOperator_.*_(BitAnd|BitOr|BitXor|LShift|RShift|FloorDiv|Mod|Pow)$",
    r"core/ReplaceBinaryOperator_(BitAnd|BitOr|BitXor|LShift|RShift|FloorDiv|Mod)_",
    r"core/ReplaceComparisonOperator_.*_(Is|IsNot)$",
    r"core/ReplaceUnaryOperator_.*_(Invert|UAdd)$",
)


def write_config(work: Path, target: Target, timeout_s: float) -> Path:
    cmd = " ".join(test_command(target))
    cfg = work / "cosmic-ray.toml"
    excluded = ", ".join(f"'{e}'" for e in EXCLUDED_OPERATORS)
    cfg.write_text(f"""[cosmic-ray]
module-path = "{target.module}"
timeout = {timeout_s:.0f}
excluded-modules = []
test-command = "{cmd}"

[cosmic-ray.distributor]
name = "local"

[cosmic-ray.filters.operators-filter]
exclude-operators = [{excluded}]
""")
    return cfg


def execute(work: Path, cfg: Path, session: Path, cap_s: float, original: Path,
            target: Target) -> bool:
    """cosmic-ray exec until done or the cap; True when it finished. A run stopped at the cap
    leaves the module mutated on disk: it is restored from ``original``."""
    proc = subprocess.Popen(["cosmic-ray", "exec", str(cfg), str(session)], cwd=work,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        proc.wait(timeout=cap_s)
        return True
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        _stop_tests_in(work)
        shutil.copy2(original, work / target.module)
        return False


def _stop_tests_in(work: Path) -> None:
    """cosmic-ray starts each test run in a session of its own, which outlives its exec:
    stop the runs whose working folder is ``work`` (only this script starts any there)."""
    for proc_dir in Path("/proc").iterdir():
        if not proc_dir.name.isdigit() or int(proc_dir.name) == os.getpid():
            continue
        try:
            if Path(os.readlink(proc_dir / "cwd")) == work:
                os.killpg(int(proc_dir.name), signal.SIGKILL)
        except (OSError, ProcessLookupError):
            continue  # gone, not ours, or not a group leader


def results(work: Path, session: Path) -> list[tuple[dict, dict | None]]:
    out = subprocess.run(["cosmic-ray", "dump", str(session)], cwd=work, check=True,
                         capture_output=True, text=True).stdout
    return [tuple(json.loads(line)) for line in out.splitlines() if line.strip()]


def summarize(name: str, items: list[tuple[dict, dict | None]], source: list[str],
              show: bool) -> dict[str, int]:
    counts = {"total": len(items), "skipped": 0, "done": 0, "killed": 0, "survived": 0,
              "incompetent": 0}
    survivors = []
    for item, result in items:
        if not result:
            continue
        if result.get("worker_outcome") == "skipped":
            counts["skipped"] += 1
            continue
        counts["done"] += 1
        outcome = result.get("test_outcome")
        if result.get("worker_outcome") != "normal" and outcome is None:
            outcome = "incompetent"
        counts[outcome if outcome in counts else "incompetent"] += 1
        if outcome == "survived":
            survivors.append((item["mutations"][0], result))
    print(f"MUTANTS {name} " + " ".join(f"{k} {v}" for k, v in counts.items()))
    if show:
        for m, result in sorted(survivors, key=lambda s: s[0]["start_pos"]):
            line = m["start_pos"][0]
            changed = [d[1:].strip() for d in (result.get("diff") or "").splitlines()
                       if d.startswith("+") and not d.startswith("+++")]
            print(f"  survived {m['module_path']}:{line} {m['operator_name']}: "
                  f"{source[line - 1].strip()}  ->  {changed[0] if changed else '?'}")
    return counts


def run_target(name: str, root: Path, cap_s: float, show: bool, fresh: bool) -> dict:
    target = TARGETS[name]
    work = root / name
    session = work / "session.sqlite"
    if fresh and work.exists():
        shutil.rmtree(work)
    if not session.exists():
        work.mkdir(parents=True, exist_ok=True)
        copy_repo(work)
        t_base = baseline(work, target)
        cfg = write_config(work, target, timeout_s=max(60.0, 4.0 * t_base))
        subprocess.run(["cosmic-ray", "init", str(cfg), str(session)], cwd=work, check=True,
                       capture_output=True)
        subprocess.run(["cr-filter-operators", str(session), str(cfg)], cwd=work, check=True,
                       capture_output=True)
        print(f"{name}: unmutated tests pass in {t_base:.1f} s", flush=True)
    cfg = work / "cosmic-ray.toml"
    original = work / (target.module + ".orig")
    if not original.exists():
        shutil.copy2(work / target.module, original)
    finished = execute(work, cfg, session, cap_s, original, target)
    source = original.read_text().splitlines()
    counts = summarize(name, results(work, session), source, show)
    if not finished:
        print(f"  {name}: stopped at the time cap ({cap_s:g} s); rerun to resume")
    return counts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("targets", nargs="*", help="targets to run (see --list)")
    ap.add_argument("--list", action="store_true", help="list the targets and their tests")
    ap.add_argument("--time-cap-s", type=float, default=900.0,
                    help="wall-time cap per target for this run (default 900 s)")
    ap.add_argument("--workdir", type=Path, default=REPO / "results" / "mutation",
                    help="where the copies and sessions live (default results/mutation)")
    ap.add_argument("--show-survivors", action="store_true")
    ap.add_argument("--fresh", action="store_true", help="drop a target's previous session")
    args = ap.parse_args(argv)
    if args.list or not args.targets:
        for name, t in TARGETS.items():
            print(f"{name:22} {t.module:26} {' '.join(t.tests)}")
        return 0
    unknown = [t for t in args.targets if t not in TARGETS]
    if unknown:
        ap.error(f"unknown target(s) {', '.join(unknown)}; known: {', '.join(TARGETS)}")
    if shutil.which("cosmic-ray") is None:
        ap.error("cosmic-ray is not installed: pip install -e .[test]")
    for name in args.targets:
        run_target(name, args.workdir.resolve(), args.time_cap_s, args.show_survivors,
                   args.fresh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
