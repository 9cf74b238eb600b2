"""Cost of ``isolate: true`` per step: the same components in the master's process and each in
a child process, alternately, in one run of this script.

The scenario is N trivial C FMUs (the built-in ``sensor_filter``, one channel, filter and
noise off: a pass-through) chained ``f1.y -> f2.u -> ...`` at 1 kHz, as in bench_master.py.
The isolated run pays, per step of each isolated component, one send of (t, dt, inputs) and
one receive of the outputs over a socket pair, and the two context switches.

    python benchmarks/bench_isolate.py [--fmus 1] [--seconds 2] [--repeats 3]

With several isolated components each child must be scheduled in turn: on a loaded 2-core
machine the cost per step grows with their number (3 children: about 4 times that of 1).
"""

from __future__ import annotations

import argparse
import statistics
import time


def scenario(n_fmus: int, seconds: float, isolate: bool) -> dict:
    """bench_master.py's chain, every component isolated or none."""
    from bench_master import scenario as chain

    scn = chain(n_fmus, seconds, "2.0")
    for comp in scn["components"].values():
        comp["isolate"] = isolate
    return scn


def per_tick(scn: dict) -> tuple[float, float]:
    """(seconds per tick of the run, seconds to build: starting the children)."""
    from cosim.api import plan_scenario
    from cosim.master import Master

    plan = plan_scenario(scn)
    with Master(plan) as m:
        t0 = time.perf_counter()
        m.build()
        built = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = m.run(progress=False)
        wall = time.perf_counter() - t0
    assert res.complete, res.error
    return wall / plan.n_ticks, built


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fmus", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    plain, iso, start = [], [], []
    for _ in range(args.repeats):
        plain.append(per_tick(scenario(args.fmus, args.seconds, False))[0])
        t, b = per_tick(scenario(args.fmus, args.seconds, True))
        iso.append(t)
        start.append(b)
    p, i, s = (statistics.median(x) for x in (plain, iso, start))
    step = (i - p) / args.fmus
    print(f"{args.fmus} FMUs at 1 kHz, {args.repeats} repeats: in process {p * 1e6:.1f} us/tick,"
          f" isolated {i * 1e6:.1f} us/tick; {step * 1e6:.1f} us more per isolated step; "
          f"starting {args.fmus} children {s:.2f} s")
    print(f"BENCH isolate_extra_us_per_step {step * 1e6:.2f} us")
    print(f"BENCH isolate_over_in_process {i / p:.2f} ratio")
    print(f"BENCH isolate_start_s_per_component {s / args.fmus:.3f} s")


if __name__ == "__main__":
    main()
