"""Paper B's closed loop: the real-time factor of an episode with the Exudyn plant FMU, where
its time goes, and the MPC solves it makes (counted in the loop, then replayed).

* ``paper_b_fig11_realtime_factor``: simulated over wall time of scenarios/paper_b/
  episode.yaml (8 s; Fig. 11 runs this episode twice), one run after a warm-up run;
  ``..._cpu``: simulated over the process's CPU time in the same run, which is what an
  unloaded core gives when the machine is shared (target: at least 5x).
* ``paper_b_episode_mpc_*``: the planner's solves in that run, recorded through
  ``SafeMPC.trace``: mean and max solver iterations (interior-point iterations; the
  polish's factorizations are counted apart), median and 99th-percentile solve time in the
  loop, failed solves.
* ``mpc_replay_solve_ms_{fast,clarabel,cvxpy}``: the recorded solver inputs solved again by
  each solver (median), and ``mpc_replay_iterations_{...}``; the fast path's largest
  difference in U from cvxpy at tolerance 1e-13 is printed beside them.
* ``..._soft``: the same for the episode as it was before main's 112de7f (the wearer's
  impaired_scale [0.85, 0.8, 0.8], offset [0.05, 0, 0], band 2 std), whose score stays above
  s_safe, so the soft constraint's slack is active in about a quarter of the solves.

Per component, the time per simulated second (the master's sampled timing, cosim/master.py)
is printed too: it says what decides the real-time factor.

    python benchmarks/bench_paper_b_episode.py [--save-qps FILE]

``--save-qps`` writes every 10th recorded solve of both episodes to an .npz (the cases of
tests/planners/test_mpc_closed_loop.py).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))            # this checkout, not an installed copy
sys.path.insert(0, str(ROOT / "benchmarks"))

from cosim.api import plan_scenario  # noqa: E402
from cosim.master import Master  # noqa: E402
from planners.mpc import SafeMPC  # noqa: E402

EPISODE = ROOT / "scenarios/paper_b/episode.yaml"
#: the episode before main's 112de7f: the score stays above s_safe (slack active)
SOFT = ["human.impaired_scale=[0.85,0.8,0.8]", "human.impaired_offset=[0.05,0.0,0.0]",
        "planner.band_sigma=2.0"]
INPUTS = ("x0", "g", "y_ref", "d_s", "s_safe")


def run_episode(scenario: Path, overrides: list[str] | None = None, warm_up: bool = True
                ) -> dict:
    """One run of ``scenario`` (after a warm-up run that loads the numba caches and the
    FMUs' shared libraries): wall and CPU time, the component times and the MPC trace."""
    logging.getLogger("cosim").setLevel(logging.ERROR)
    plan = plan_scenario(scenario, overrides)
    for _ in range(2 if warm_up else 1):
        with Master(plan) as master:
            master.build()
            planner = master.components.get("planner")
            mpc = getattr(getattr(planner, "block", None), "mpc", None)
            if mpc is not None:
                mpc.trace = []
            cpu0, wall0 = time.process_time(), time.perf_counter()
            res = master.run(progress=False)
            cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        if not res.complete:
            raise SystemExit(f"{scenario.name} stopped at {res.stopped_at}: {res.error}")
    return {"simulated_s": res.simulated_s, "wall_s": wall, "cpu_s": cpu,
            "components_s": res.component_time_s, "trace": mpc.trace if mpc else []}


def loop_figures(trace: list[dict], suffix: str = "") -> dict[str, float]:
    its = np.array([c["iterations"] for c in trace])
    ms = 1e3 * np.array([c["solve_time_s"] for c in trace])
    pol = np.array([c["polishes"] for c in trace])
    fails = sum(c["status"] not in ("Solved", "AlmostSolved") for c in trace)
    print(f"closed loop{suffix}: {len(trace)} solves, iterations {np.bincount(its).tolist()} "
          f"(count per iteration number), polish factorizations mean {pol.mean():.2f}, "
          f"failed {fails}")
    return {f"paper_b_episode_mpc_iterations_mean{suffix}": float(its.mean()),
            f"paper_b_episode_mpc_iterations_max{suffix}": float(its.max()),
            f"paper_b_episode_mpc_solve_ms{suffix}": float(np.median(ms)),
            f"paper_b_episode_mpc_solve_ms_p99{suffix}": float(np.percentile(ms, 99)),
            f"paper_b_episode_mpc_failures{suffix}": float(fails)}


def replay(trace: list[dict], suffix: str = "", repeats: int = 3) -> dict[str, float]:
    """The recorded inputs through each solver at its default tolerance (solvers alternate
    per repeat); fast against cvxpy at 1e-13 in U."""
    cases = [{k: c[k] for k in INPUTS} for c in trace]
    mpcs = {name: SafeMPC(solver=name) for name in ("fast", "clarabel", "cvxpy")}
    times = {k: [] for k in mpcs}
    its = {k: [] for k in mpcs}
    mpcs["cvxpy"].solve(**cases[0])                         # canonicalization, once
    for _ in range(repeats):
        for name, mpc in mpcs.items():
            for case in cases:
                r = mpc.solve(**case)
                times[name].append(r.solve_time_s)
                its[name].append(r.iterations)
    oracle = SafeMPC(solver="cvxpy", tol=1e-13)
    du = max(float(np.abs(mpcs["fast"].solve(**c).U - oracle.solve(**c).U).max())
             for c in cases[::5])
    print(f"replay{suffix}: {len(cases)} solves x {repeats}; fast vs cvxpy at tol 1e-13: "
          f"max |dU| {du:.1e} rad/s^2 (cvxpy's own accuracy on these solves: see "
          f"tests/planners/test_mpc_closed_loop.py)")
    out = {}
    for name in mpcs:
        out[f"mpc_replay_solve_ms_{name}{suffix}"] = 1e3 * float(np.median(times[name]))
        out[f"mpc_replay_iterations_{name}{suffix}"] = float(np.mean(its[name]))
    return out


def component_lines(run: dict) -> None:
    per_s = {k: 1e3 * v / run["simulated_s"] for k, v in run["components_s"].items()}
    rest = 1e3 * run["wall_s"] / run["simulated_s"] - sum(per_s.values())
    print("time per simulated second (ms): " + ", ".join(f"{k} {v:.0f}" for k, v in
                                                       per_s.items()) + f", master {rest:.0f}")


def save_qps(path: Path, traces: list[list[dict]], every: int = 10) -> None:
    rows = [c for tr in traces for c in tr[::every]]
    np.savez_compressed(path, **{k: np.array([c[k] for c in rows]) for k in INPUTS})
    print(f"wrote {len(rows)} solves to {path}")


def bench_episode(save: Path | None = None) -> dict[str, float]:
    results: dict[str, float] = {}
    traces = []
    for suffix, overrides in (("", None), ("_soft", SOFT)):
        run = run_episode(EPISODE, overrides)
        if suffix == "":
            rt = run["simulated_s"]
            results["paper_b_fig11_realtime_factor"] = rt / run["wall_s"]
            results["paper_b_fig11_realtime_factor_cpu"] = rt / run["cpu_s"]
            print(f"episode: {rt:g} s simulated in {run['wall_s']:.2f} s wall, "
                  f"{run['cpu_s']:.2f} s CPU")
            component_lines(run)
        results.update(loop_figures(run["trace"], suffix))
        results.update(replay(run["trace"], suffix))
        traces.append(run["trace"])
    if save is not None:
        save_qps(save, traces)
    return results


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save-qps", type=Path, default=None)
    args = ap.parse_args(argv)
    from bench_paper_b import unit_of

    for name, value in bench_episode(args.save_qps).items():
        print(f"BENCH {name} {value:.4g} {unit_of(name)}")


if __name__ == "__main__":
    main()
