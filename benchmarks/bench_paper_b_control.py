"""Step cost of paper B's interaction-control blocks (controllers/friction.py, observer.py,
impedance.py) at n = 3, with the reduced model's numba kernel (backend "auto") and, as the
baseline in the same run, the numpy reference model (``model_params: {backend: numpy}``).

Each figure is the median wall time of one ``step`` over many calls with changing inputs
(written outside the timed region), in microseconds, and the share of the 4 ms block period.

    python benchmarks/bench_paper_b_control.py [--calls 3000]

Prints ``BENCH <name> <value> <unit>`` lines at the end.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controllers.friction import FrictionAdaptation  # noqa: E402
from controllers.impedance import VariableImpedanceController  # noqa: E402
from controllers.observer import InteractionObserver  # noqa: E402


def median_step_us(block, calls: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    block.reset()
    inputs = list(block.inputs.values())
    data = [[rng.normal(0.5, 0.3, port.size) for port in inputs] for _ in range(calls)]
    times = np.empty(calls)
    for k in range(calls):
        for port, v in zip(inputs, data[k]):
            port.v[:] = v
        if "s" in block.inputs:
            block.inputs["s"].v[0] = abs(block.inputs["s"].v[0]) * 4.0
        t0 = time.perf_counter()
        block.step(k * block.period_s)
        times[k] = time.perf_counter() - t0
    return float(np.median(times[calls // 10:]) * 1e6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=3000)
    args = ap.parse_args()
    numpy_model = {"model_params": {"backend": "numpy"}}
    rows = [
        ("vi_controller_step_us", VariableImpedanceController({})),
        ("vi_controller_step_numpy_model_us", VariableImpedanceController(numpy_model)),
        ("friction_adaptation_step_us", FrictionAdaptation({})),
        ("observer_step_us", InteractionObserver({})),
        ("observer_step_numpy_model_us", InteractionObserver(numpy_model)),
    ]
    out = []
    for name, block in rows:
        us = median_step_us(block, args.calls)
        out.append((name, us))
        print(f"{name:36s} {us:9.1f} us  ({100 * us * 1e-6 / block.period_s:.2f} % of "
              f"{block.period_s * 1e3:g} ms)")
    for name, us in out:
        print(f"BENCH {name} {us:.2f} us")


if __name__ == "__main__":
    main()
