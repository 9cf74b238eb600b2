"""What a map costs: a chain of C pass-through FMUs at 1 kHz through the master, each FMU
plain or seen through a ``map:`` (its input and output renamed, the output's sign flipped:
the per-step matrix product and take of cosim/mapped.py), alternately in one process; the
medians are compared.

The FMUs are the built-in ``sensor_filter`` with one channel, noise and filter off (y = u).

    python benchmarks/bench_mapping.py [--fmus 5] [--seconds 5] [--repeats 5]

Prints ``BENCH mapped_overhead_per_step <us> us`` (per mapped FMU and step) and
``BENCH mapped_vs_plain <ratio> x`` (wall time of the mapped chain over the plain one).
"""

from __future__ import annotations

import argparse
import statistics


def scenario(n_fmus: int, seconds: float, mapped: bool) -> dict:
    comp = {"fmu": "sensor_filter", "parameters": {"n": 1, "filter_on": False, "noise": 0}}
    if mapped:
        comp = {**comp, "map": {"x": "u[1]", "out": "-y[1]"}}
    inp, out = ("x", "out") if mapped else ("u", "y")
    comps = {f"f{i}": dict(comp) for i in range(1, n_fmus + 1)}
    cons = [f"f{i}.{out} -> f{i + 1}.{inp}" for i in range(1, n_fmus)]
    return {"name": "bench_map", "duration": seconds, "step": 0.001, "components": comps,
            "connections": cons, "record": [f"f{n_fmus}.{out}"]}


def wall(scn: dict) -> float:
    from cosim.api import plan_scenario
    from cosim.master import Master

    with Master(plan_scenario(scn)) as m:
        res = m.run(progress=False)
    assert res.complete, res.error
    return res.wall_time_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmus", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    plain, mapped = scenario(a.fmus, a.seconds, False), scenario(a.fmus, a.seconds, True)
    wall(plain), wall(mapped)                       # build the FMUs, warm up
    tp, tm = [], []
    for _ in range(a.repeats):
        tp.append(wall(plain))
        tm.append(wall(mapped))
    p, m = statistics.median(tp), statistics.median(tm)
    steps = a.seconds / 0.001
    print(f"plain chain of {a.fmus}: {p * 1e6 / steps:.2f} us per tick, mapped: "
          f"{m * 1e6 / steps:.2f} us per tick (medians of {a.repeats})")
    print(f"BENCH mapped_overhead_per_step {(m - p) * 1e6 / steps / a.fmus:.2f} us")
    print(f"BENCH mapped_vs_plain {m / p:.2f} x")


if __name__ == "__main__":
    main()
