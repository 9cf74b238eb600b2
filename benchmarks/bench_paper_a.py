"""Real-time factor of paper A's scenarios (Fig. 8 by default), with the share of each
component, so that the slow part is named.

    python benchmarks/bench_paper_a.py [--scenario fig8_disturbed] [--seconds 20] [--repeats 3]
                                       [--plant exudyn|native]

The factor is simulated seconds per wall-clock second of the tick loop (build and FMU
instantiation excluded), the median over repeats; ``..._cpu`` uses the process CPU time of the
same loop (the cost of the code on a machine shared with other jobs, where wall time includes
waiting for a core; the load average is printed). ``--plant native`` swaps the wrist for
``wrist_plant_native`` (the reduced model in C) with one ``--set plant.fmu=...``, as a user
would, and tags the figures ``<fig>_native_...``.
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # this checkout, not an install

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios" / "paper_a"
#: --plant: the scenario's own plant, or the native C wrist swapped in
PLANTS = {"exudyn": [], "native": ["plant.fmu=wrist_plant_native"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="fig8_disturbed")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plant", choices=PLANTS, default="exudyn")
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    from cosim.api import plan_scenario
    from cosim.master import Master

    rtfs, cpus, shares = [], [], []
    for _ in range(args.repeats):
        plan = plan_scenario(SCENARIOS / f"{args.scenario}.yaml",
                             [f"duration={args.seconds}", *PLANTS[args.plant]])
        with Master(plan) as master:
            master.build()
            c0 = time.process_time()
            res = master.run(progress=False)
            cpus.append(args.seconds / (time.process_time() - c0))
        assert res.complete, res.error
        rtfs.append(res.real_time_factor)
        shares.append(res.component_time_s)
    rtf = statistics.median(rtfs)
    print(f"{args.scenario}: {args.seconds:g} s simulated, {args.repeats} repeats, "
          f"real-time factors {[round(r, 2) for r in rtfs]}")
    total = {k: statistics.median(s[k] for s in shares) for k in shares[0]}
    wall = args.seconds / rtf
    for name, t in sorted(total.items(), key=lambda kv: -kv[1]):
        print(f"  {name:<12} {t:7.3f} s  {100 * t / wall:5.1f} % of the loop, "
              f"{1e6 * t / (args.seconds * 1000):7.1f} us per ms simulated")
    tag = args.scenario.split("_")[0] + ("_native" if args.plant == "native" else "")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"BENCH {tag}_realtime_factor {rtf:.2f} x")
    print(f"BENCH {tag}_realtime_factor_cpu {statistics.median(cpus):.2f} x")
    print(f"BENCH {tag}_us_per_tick {1e6 / (rtf * 1000):.1f} us")


if __name__ == "__main__":
    main()
