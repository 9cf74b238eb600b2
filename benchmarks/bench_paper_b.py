"""Speed of paper B's learning and planning parts (planners/promp.py, vae.py, mpc.py).

* ``mpc_solve_ms_cvxpy`` / ``mpc_solve_ms_clarabel`` / ``mpc_solve_ms_fast``: median wall time
  of one MPC solve (Eq. (10)-(13), n = 3, N_p = 25, dt = 20 ms) through the cvxpy problem,
  through Clarabel on the same data with in-place updates, and through the fast path (the
  Riccati interior-point kernel with its KKT-checked polish, numba), on the same sequence of
  parameter values: the ProMP reference along the task, a score s in [0, 4], a gradient
  ds/dq ~ N(0, 2^2); the two solutions' costs (Eq. (13)) must agree with cvxpy's to 1e-6
  relative to the size of the reference term y^T Q y at the default tolerance (1e-8), else
  the script stops. Solvers alternate per repeat.
* ``vae_score_grad_us``: median time of one ``VAEGrader.score_grad`` call (score of Eq. (8)
  and its gradient for Eq. (9)) with the default backend (numba when it imports), and
  ``vae_score_grad_us_numpy`` for the numpy reference.
* ``promp_append_ms``: one warm-started EM refit after appending a demonstration to a ProMP
  of 42 (the individualization step of PAPER_B.md §4.8).

* ``vi_controller_step_us``, ``friction_adaptation_step_us``, ``observer_step_us``: median
  time of one ``step`` of controllers/impedance.py, friction.py and observer.py at n = 3 with
  the reduced model's numba kernel (and ``..._numpy_model_us`` with the numpy reference model,
  the baseline in the same run), over changing inputs written outside the timed region.
* ``paper_b_fig7_realtime_factor``: simulated over wall time of scenarios/paper_b/
  fig7_compensation.yaml (Exudyn plant FMU, 20 s, Table II's psi instead of psi0_from;
  target: at least 5x).
* ``paper_b_fig11_realtime_factor`` (and ``..._cpu``), the episode's component times, and
  the closed-loop MPC lines (``paper_b_episode_mpc_*``, ``mpc_replay_*``): see
  benchmarks/bench_paper_b_episode.py (part ``episode``).

The machine may be shared: the load average is printed, and the real-time factors are also
given against CPU time (``..._cpu``).

    python benchmarks/bench_paper_b.py [--solves 200] [--repeats 3] [--calls 20000]
                                       [--parts mpc,vae,promp,control,episode]
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # this checkout, not an install

from planners.demos import healthy_demonstrations, resample, stack_phase  # noqa: E402
from planners.mpc import SafeMPC  # noqa: E402
from planners.promp import ProMP  # noqa: E402
from planners.vae import VAEGrader  # noqa: E402

T_S, N_P, DT_S = 6.0, 25, 0.02


def healthy_data(seed: int = 1):
    demos = healthy_demonstrations(3, 14, seed=seed)              # 42 demonstrations
    q, dq = stack_phase([resample(d) for d in demos])
    return demos, q, dq


def mpc_cases(promp: ProMP, count: int, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    cases = []
    for t0 in np.linspace(0.0, T_S, count):
        z = np.clip((t0 + DT_S * np.arange(N_P + 1)) / T_S, 0, 1)
        q, qd, _ = promp.mean(z, T_S)
        x0 = np.concatenate([[rng.uniform(0, 4)], q[0] + rng.normal(0, 0.02, 3),
                             np.clip(qd[0] + rng.normal(0, 0.05, 3), -1.4, 1.4)])
        cases.append(dict(x0=x0, g=rng.normal(0, 2, 3), y_ref=np.vstack([q[1:].T, qd[1:].T])))
    return cases


def bench_mpc(promp: ProMP, solves: int, repeats: int) -> dict[str, float]:
    cases = mpc_cases(promp, solves)
    mpcs = {name: SafeMPC(solver=name) for name in ("cvxpy", "clarabel", "fast")}
    for mpc in mpcs.values():                       # first solve: cvxpy canonicalizes here
        mpc.solve(**cases[0])
    times = {k: [] for k in mpcs}
    worst = du = 0.0
    for _ in range(repeats):
        for name, mpc in mpcs.items():
            for case in cases:
                times[name].append(mpc.solve(**case).solve_time_s)
    tight = SafeMPC(solver="cvxpy", tol=1e-13)
    for case in cases[:: max(1, solves // 20)]:
        b = mpcs["cvxpy"].solve(**case)
        for name in ("fast", "clarabel"):
            a = mpcs[name].solve(**case)
            if not (a.ok and b.ok):
                raise SystemExit(f"MPC solve failed: {name} {a.status}, cvxpy {b.status}")
            # relative to the size of the cost's terms: the reference term y^T Q y alone
            # (Eq. (13) nearly cancels it when the plan tracks well)
            size = 1.0 + abs(b.cost) + float(np.sum(mpcs[name].w_state[1:, None]
                                                    * case["y_ref"] ** 2))
            worst = max(worst, abs(a.cost - b.cost) / size)
        du = max(du, float(np.abs(mpcs["fast"].solve(**case).U - tight.solve(**case).U).max()))
    if worst > 1e-6:
        raise SystemExit(f"fast path and cvxpy reach costs {worst:.3g} apart (relative)")
    print(f"mpc: {solves} solves x {repeats} repeats; at tolerance 1e-8 the costs agree to "
          f"{worst:.1e} (relative); fast vs cvxpy at tolerance 1e-13: U to {du:.1e} rad/s^2 "
          f"(cvxpy's gap-based stop leaves U off along the flat directions of the cost)")
    return {f"mpc_solve_ms_{k}": 1e3 * float(np.median(v)) for k, v in times.items()}


def bench_vae(demos, calls: int) -> dict[str, float]:
    qs, taus = np.vstack([d.q for d in demos]), np.vstack([d.tau_o for d in demos])
    trained = VAEGrader(backend="numpy").fit(qs, taus, steps=500)
    out = {}
    for backend, key in (("auto", "vae_score_grad_us"), ("numpy", "vae_score_grad_us_numpy")):
        g = VAEGrader(backend=backend)
        g.theta[:], g.mean[:], g.sd[:], g.kappa = (trained.theta, trained.mean, trained.sd,
                                                   trained.kappa)
        rows = np.random.default_rng(0).integers(0, qs.shape[0], 64)
        q = [np.ascontiguousarray(qs[r]) for r in rows]
        tau = [np.ascontiguousarray(taus[r]) for r in rows]
        per = []
        for _ in range(5):
            t0 = time.perf_counter()
            for i in range(calls):
                g.score_grad(q[i & 63], tau[i & 63])
            per.append((time.perf_counter() - t0) / calls)
        print(f"vae: backend {g.backend}, {calls} calls x 5")
        out[key] = 1e6 * float(np.median(per))
    return out


def bench_promp(q: np.ndarray, dq: np.ndarray) -> dict[str, float]:
    base = ProMP().fit(q[:7], dq[:7])
    for j in range(35):                              # 42 demonstrations
        base.append(q[7 + j], dq[7 + j])
    times = []
    for j in range(5):
        pm = copy.deepcopy(base)
        t0 = time.perf_counter()
        pm.append(q[j], dq[j])
        times.append(time.perf_counter() - t0)
    return {"promp_append_ms": 1e3 * float(np.median(times))}


def median_step_us(block, calls: int, seed: int = 0) -> float:
    """Median wall time of one ``block.step`` in us over ``calls`` steps with random inputs."""
    rng = np.random.default_rng(seed)
    block.reset()
    inputs = list(block.inputs.values())
    data = [[rng.normal(0.5, 0.3, port.size) for port in inputs] for _ in range(calls)]
    times = np.empty(calls)
    for k in range(calls):
        for port, v in zip(inputs, data[k]):
            port.v[:] = np.abs(v) if port.name == "s" else v
        t0 = time.perf_counter()
        block.step(k * block.period_s)
        times[k] = time.perf_counter() - t0
    return 1e6 * float(np.median(times[calls // 10:]))


def bench_control(calls: int) -> dict[str, float]:
    from controllers.friction import FrictionAdaptation
    from controllers.impedance import VariableImpedanceController
    from controllers.observer import InteractionObserver

    numpy_model = {"model_params": {"backend": "numpy"}}
    blocks = {"vi_controller_step_us": VariableImpedanceController({}),
              "vi_controller_step_numpy_model_us": VariableImpedanceController(numpy_model),
              "friction_adaptation_step_us": FrictionAdaptation({}),
              "observer_step_us": InteractionObserver({}),
              "observer_step_numpy_model_us": InteractionObserver(numpy_model)}
    out = {name: median_step_us(b, calls) for name, b in blocks.items()}
    print(f"control blocks: {calls} steps each")
    return out


def bench_fig7(seconds: float = 20.0) -> dict[str, float]:
    import logging

    import exocosim
    from plant.sea_arm.model import SeaArmModel

    logging.getLogger("cosim").setLevel(logging.ERROR)
    scenario = Path(__file__).resolve().parents[1] / "scenarios/paper_b/fig7_compensation.yaml"
    psi = SeaArmModel().psi.tolist()
    res = exocosim.simulate(scenario, [f"duration={seconds}s", "friction.psi0_from=null",
                                       f"friction.psi0={psi}"], progress=False)
    if not res.complete:
        raise SystemExit(f"fig7_compensation failed: {res.error}")
    print(f"fig7_compensation: {seconds:g} s simulated in {res.wall_time_s:.2f} s")
    return {"paper_b_fig7_realtime_factor": res.real_time_factor}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solves", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--parts", default="mpc,vae,promp,control,episode",
                    help="comma-separated subset of mpc, vae, promp, control, episode")
    args = ap.parse_args(argv)
    parts = set(args.parts.split(","))
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores")
    demos, q, dq = healthy_data()
    results: dict[str, float] = {}
    if "mpc" in parts:
        results.update(bench_mpc(ProMP().fit(q[:7], dq[:7]), args.solves, args.repeats))
    if "vae" in parts:
        results.update(bench_vae(demos, args.calls))
    if "promp" in parts:
        results.update(bench_promp(q, dq))
    if "control" in parts:
        results.update(bench_control(min(args.calls, 3000)))
        results.update(bench_fig7())
    if "episode" in parts:
        from bench_paper_b_episode import bench_episode

        results.update(bench_episode())
    for name, value in results.items():                 # the unit is in the name
        print(f"BENCH {name} {value:.4g} {unit_of(name)}")


def unit_of(name: str) -> str:
    if "_factor" in name:
        return "x"
    if "iterations" in name:
        return "iterations"
    if name.endswith("_failures") or "_failures_" in name:
        return "solves"
    return "us" if "_us" in name else "ms"


if __name__ == "__main__":
    main()
