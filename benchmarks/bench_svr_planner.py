"""Speed of the online LS-SVR planner step (update plus prediction), paper A Eq. (20)-(48).

One step = y of Eq. (31), the kernel column of Eq. (40), gamma of Eq. (39), the recursive
Pi^-1 update of Eq. (41)-(48) and the r2 integration of Eq. (21), at m = mu = 50, n_q = 2
(the size of Fig. 8), driven by a smooth synthetic motion after the window is full. Timed in
the same run, alternately, ``--repeats`` times (medians of all timed steps):

* the numba backend (the compiled steady step of planners/_svr_numba.py);
* the numpy backend (the reference);
* the baseline: the numpy planner whose Pi^-1 is recomputed each step by numpy.linalg.inv of
  Eq. (37) (the Pi matrix itself kept up to date in O(mu));
* both backends through the SVRPlanner block (port copies and the finiteness check included).

The numba and numpy outputs must agree within 1e-6 (rounding, amplified by the window's
conditioning; see planners/_svr_numba.py) and the recursive and inverse ones within 1e-6,
else the script stops. The numba step's compile time (empty cache,
in a subprocess) and its load time from the cache are reported too (``--no-compile`` skips
the subprocess). The load average is printed: the machine may be shared.

    python benchmarks/bench_svr_planner.py [--steps 20000] [--repeats 5] [--m 50] [--mu 50]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from planners._svr_math import OnlineLSSVR
from planners.svr import SVRMotionPlanner, SVRPlanner

CS = 250.0


class InverseLSSVR(OnlineLSSVR):
    """Baseline: Pi (Eq. (37)) kept explicitly, Pi^-1 = numpy.linalg.inv(Pi) at every add."""

    def __init__(self, window: int, n_out: int, c_Q: float):
        super().__init__(window, n_out, c_Q)
        self.Pi = np.zeros_like(self.P)

    def add(self, kz: np.ndarray, z1: np.ndarray, t: int) -> int:
        s, W = self.next_slot(), self.W
        self.Pi[s, :W] = kz[:W]
        self.Pi[:W, s] = kz[:W]
        self.Pi[s, s] = 1.0 + self.c_Q
        self.Pi[s, W] = self.Pi[W, s] = 1.0
        if self.n_active < W:
            self.n_active += 1
            idx = np.append(np.flatnonzero(self.slot_time >= 0), [s, W])
            idx = np.unique(idx)
            self.P[:] = 0.0
            self.P[np.ix_(idx, idx)] = np.linalg.inv(self.Pi[np.ix_(idx, idx)])
        else:
            self.P[:] = np.linalg.inv(self.Pi)
        self.n_added += 1
        self.slot_time[s] = t
        return s

    def slide(self, kz: np.ndarray, t: int) -> int:
        return self.add(kz, self.z1, t)


def motion(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) / CS
    q = np.stack([0.3 * np.sin(2 * np.pi * 0.3 * t) + 0.1 * np.sin(2 * np.pi * 0.23 * t),
                  0.25 * np.sin(2 * np.pi * 0.37 * t + 0.5)], axis=1)
    zd = 0.1 * np.stack([np.cos(2 * np.pi * 0.5 * t), np.sin(2 * np.pi * 0.4 * t)], axis=1)
    xi = 0.05 * np.stack([np.sin(2 * np.pi * 0.7 * t), np.cos(2 * np.pi * 0.2 * t)], axis=1)
    return q, zd, xi


def make(m: int, mu: int, baseline: bool, backend: str = "numpy") -> SVRMotionPlanner:
    pl = SVRMotionPlanner(2, m, mu, 1e-4, 1.0, np.eye(2), CS,
                          backend="numpy" if baseline else backend)
    if baseline:
        pl.svr = InverseLSSVR(mu + 1, 2, 1e-4)
    return pl


def time_core(pl: SVRMotionPlanner, Q, ZD, XI, warm: int) -> tuple[np.ndarray, np.ndarray,
                                                                     float]:
    """Per-step wall times (ns) after ``warm`` steps, the gammas of all steps, and the
    process CPU time per timed step (ns; insensitive to other processes on the machine)."""
    pc = time.perf_counter_ns
    n = Q.shape[0]
    dt = np.empty(n - warm, dtype=np.int64)
    G = np.empty((n, 2))
    pl.reset()
    cpu0 = 0
    for j in range(n):
        if j == warm:
            cpu0 = time.thread_time_ns()
        q, zd, xi = Q[j], ZD[j], XI[j]
        t0 = pc()
        out = pl.step(q, zd, xi)
        t1 = pc()
        if j >= warm:
            dt[j - warm] = t1 - t0
        G[j] = out[4:]
    return dt, G, (time.thread_time_ns() - cpu0) / (n - warm)


def time_block(m: int, mu: int, Q, ZD, XI, warm: int, backend: str) -> np.ndarray:
    blk = SVRPlanner({"m": m, "mu": mu, "backend": backend})
    blk.reset()
    pc = time.perf_counter_ns
    n = Q.shape[0]
    dt = np.empty(n - warm, dtype=np.int64)
    qv, zv, xv = blk.q.v, blk.z_delta.v, blk.xi.v
    for j in range(n):
        qv[:], zv[:], xv[:] = Q[j], ZD[j], XI[j]
        t0 = pc()
        blk.step(j * 0.004)
        t1 = pc()
        if j >= warm:
            dt[j - warm] = t1 - t0
    return dt


_COMPILE = """
import time
t0 = time.perf_counter()
import planners._svr_numba
print(time.perf_counter() - t0)
"""


def compile_seconds(cold: bool) -> float:
    """Seconds to import planners._svr_numba in a fresh process (numba import included),
    with an empty cache (``cold``: the compile) or the normal one (loading the cache)."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        if cold:
            env["NUMBA_CACHE_DIR"] = tmp
        out = subprocess.run([sys.executable, "-c", _COMPILE], env=env, check=True,
                             capture_output=True, text=True,
                             cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return float(out.stdout.split()[-1])


def med_us(samples: list[np.ndarray]) -> float:
    return float(np.median(np.concatenate(samples))) / 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="timed steps per repeat")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--m", type=int, default=50)
    ap.add_argument("--mu", type=int, default=50)
    ap.add_argument("--no-compile", action="store_true", help="skip the cold-compile timing")
    a = ap.parse_args()
    warm = a.m + a.mu + 50
    Q, ZD, XI = motion(a.steps + warm)
    times: dict[str, list[np.ndarray]] = {k: [] for k in
                                          ("numba", "numpy", "inverse", "blk_numba", "blk_numpy")}
    pl_nb, pl_np = make(a.m, a.mu, False, "numba"), make(a.m, a.mu, False, "numpy")
    base = make(a.m, a.mu, True)
    worst_inv = worst_nb = 0.0
    cpu: dict[str, list[float]] = {"numba": [], "numpy": []}
    load0 = os.getloadavg()
    for _ in range(a.repeats):
        dt, G_nb, c = time_core(pl_nb, Q, ZD, XI, warm)
        times["numba"].append(dt)
        cpu["numba"].append(c)
        dt, G, c = time_core(pl_np, Q, ZD, XI, warm)
        times["numpy"].append(dt)
        cpu["numpy"].append(c)
        dt, Gb, _ = time_core(base, Q, ZD, XI, warm)
        times["inverse"].append(dt)
        for backend in ("numba", "numpy"):
            times["blk_" + backend].append(time_block(a.m, a.mu, Q, ZD, XI, warm, backend))
        worst_inv = max(worst_inv, float(np.abs(G - Gb).max() / np.abs(Gb).max()))
        worst_nb = max(worst_nb, float(np.abs(G_nb - G).max() / np.abs(G).max()))
    load1 = os.getloadavg()
    if worst_inv > 1e-6:
        raise SystemExit(f"recursive and direct-inverse planners disagree: max relative gamma "
                         f"difference {worst_inv:.3g} > 1e-6")
    # rounding, amplified by cond(Pi) ~ 3e5 (see planners/_svr_numba.py): the level of the
    # recursion's own deviation from the direct inverse
    tol_nb = 1e-6
    if worst_nb > tol_nb:
        raise SystemExit(f"numba and numpy planners disagree: max relative gamma difference "
                         f"{worst_nb:.3g} > {tol_nb:g}")
    med = {k: med_us(v) for k, v in times.items()}
    p90 = {k: float(np.percentile(np.concatenate(times[k]), 90)) / 1e3
           for k in ("numba", "numpy")}
    cold = None if a.no_compile else compile_seconds(cold=True)
    cached = compile_seconds(cold=False)
    print(f"m = {a.m}, mu = {a.mu}, n_q = 2; {a.repeats} x {a.steps} timed steps each; "
          f"load average {load0[0]:.2f} before, {load1[0]:.2f} after ({os.cpu_count()} CPUs)")
    for k in ("numba", "numpy"):
        print(f"recursive (Eq. 41-48), {k}: median {med[k]:.1f} us, p90 {p90[k]:.1f} us, "
              f"CPU time per step (incl. timer calls) {min(cpu[k]) / 1e3:.1f} us")
    print(f"direct inverse baseline (numpy): median {med['inverse']:.1f} us")
    print(f"through the SVRPlanner block: numba {med['blk_numba']:.1f} us, "
          f"numpy {med['blk_numpy']:.1f} us")
    print(f"max relative gamma difference recursive vs inverse: {worst_inv:.2e}; "
          f"numba vs numpy: {worst_nb:.2e}")
    print(f"numba step: import with compile {'-' if cold is None else f'{cold:.2f}'} s, "
          f"import from the cache {cached:.2f} s (fresh processes, numba import included)")
    print(f"BENCH svr_step_us_numba {med['numba']:.2f} us")
    print(f"BENCH svr_rate_hz_numba {1e6 / med['numba']:.0f} Hz")
    print(f"BENCH svr_step_us {med['numpy']:.2f} us")
    print(f"BENCH svr_rate_hz {1e6 / med['numpy']:.0f} Hz")
    print(f"BENCH svr_inverse_step_us {med['inverse']:.2f} us")
    print(f"BENCH svr_block_step_us_numba {med['blk_numba']:.2f} us")
    print(f"BENCH svr_block_step_us {med['blk_numpy']:.2f} us")
    print(f"BENCH svr_speedup_vs_inverse {med['inverse'] / med['numpy']:.2f} x")
    print(f"BENCH svr_numba_speedup_vs_numpy {med['numpy'] / med['numba']:.2f} x")
    print(f"BENCH svr_numba_speedup_vs_inverse {med['inverse'] / med['numba']:.2f} x")
    if cold is not None:
        print(f"BENCH svr_numba_compile_s {cold:.2f} s")
    print(f"BENCH svr_numba_cache_load_s {cached:.2f} s")


if __name__ == "__main__":
    main()
