"""Step cost of the paper-A controller blocks (AdaptiveController, EKFKinematics, BMFLCBlock)
and of the wrist's reduced model, numba steps against the numpy/Python reference steps
measured in the same run.

Each figure is the median wall time of one call over many calls with changing inputs (the
inputs are written outside the timed region). Baselines in the same run:

* the wrist model: ``WristModel(backend="python")`` (the pure-Python closed forms) against
  ``backend="numba"``;
* the controller: ``backend="numpy"`` on the Python wrist model (the step as it was before the
  numba kernels), ``backend="numpy"`` on the numba model, and ``backend="numba"``; for the
  Fig. 8 configuration (scenarios/paper_a/adaptive.yaml: 7 adapted parameters, Gamma_scaling
  nominal), Fig. 9 (the same with BMFLC on q_raw), Eq. (49) (all 24 parameters adapted) and
  model-based PD;
* the EKF: ``backend="numpy"`` against ``"numba"``, with the gain frozen (after 1 s; the
  steady case of a run), still varying, and the steady-state gain.

    python benchmarks/bench_controllers.py [--calls 3000]
    python benchmarks/bench_controllers.py --scenario fig8_disturbed [--seconds 10]

``--scenario`` instead runs a paper-A scenario (scenarios/paper_a/) twice in this process, once
with the reference steps (controller and EKF ``backend: numpy``, wrist model
``backend: python``: the code as it was before the kernels) and once as configured (numba),
and prints the real-time factors, the controller's and EKF's time per simulated ms as the
master counts it (its gather of the inputs included), and the largest difference between the
two runs' recorded signals, relative to each signal's largest value (rounding differences
grow in the closed loop; for scale, the same figure for the reference run against itself with
K1 one ulp larger is printed too).

Prints ``BENCH <name> <value> <unit>`` lines at the end: medians in us, speedups as ratios
(reference median / numba median), and the share of the real-time budget of one period.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controllers.adaptive import AdaptiveController  # noqa: E402
from controllers.bmflc import BMFLCBlock  # noqa: E402
from controllers.ekf import EKFKinematics  # noqa: E402
from plant.wrist import WristModel  # noqa: E402

ADAPTED = ["hand_Ixx", "hand_Iyy", "hand_Izz", "K_rud", "K_fe", "D_rud", "D_fe"]
FIG8 = {"K1": 4.0, "R": 0.0625, "Gamma_inv": 1.0, "Gamma_scaling": "nominal",
        "adapt_parameters": ADAPTED,
        "model_params": {"hand_inertia_yy_kgm2": 0.00063, "hand_inertia_zz_kgm2": 0.00094,
                         "stiffness_fe_nm_per_rad": 0.7}}
CONFIGS = {
    "fig8": FIG8,
    "fig9_bmflc": {**FIG8, "bmflc": True, "bmflc_input": "raw"},
    "eq49_all24": {"R": 0.0625, "Gamma_inv": 0.1},
    "pd": {"Gamma_inv": 0.0, "adapt": False},
}


def median_us(prepare: Callable[[int], None], call: Callable[[int], object], n: int) -> float:
    """Median over n calls of ``call(i)``, with ``prepare(i)`` (untimed) before each."""
    ts = np.empty(n)
    pc = time.perf_counter
    for i in range(n):
        prepare(i)
        t0 = pc()
        call(i)
        ts[i] = pc() - t0
    return float(np.median(ts) * 1e6)


def bench_model(n: int, figures: dict) -> None:
    rng = np.random.default_rng(0)
    x = 0.2 * rng.standard_normal((n + 1, 4, 2))
    rows = [WristModel.parameter_names().index(p) for p in ADAPTED]
    noop = lambda i: None
    for backend in ("python", "numba"):
        m = WristModel(backend=backend)
        calls = {
            "M": lambda i, m=m: m.M(x[i, 0]),
            "regressor": lambda i, m=m: m.regressor(x[i, 0], x[i, 1], x[i, 2], x[i, 3]),
            "MChJ": lambda i, m=m: (m.M(x[i, 0]), m.C(x[i, 0], x[i, 1]), m.h(x[i, 0], x[i, 1]),
                                    m.J_ue(x[i, 0])),
        }
        fill, buf = m.bind_control_terms(rows), np.empty(14 + 10 * len(rows))
        calls["control_terms_7rows"] = lambda i, f=fill, b=buf: f(x[i, 0], x[i, 1], b)
        for name, call in calls.items():
            figures[f"model_{name}_{backend}_us"] = (median_us(noop, call, n), "us")
    for name in ("M", "regressor", "MChJ", "control_terms_7rows"):
        figures[f"model_{name}_speedup"] = (figures[f"model_{name}_python_us"][0]
                                            / figures[f"model_{name}_numba_us"][0], "ratio")


def bench_adaptive(n: int, figures: dict) -> None:
    rng = np.random.default_rng(1)
    x = 0.2 * rng.standard_normal((n, 7, 2))
    variants = {"before": ("numpy", "python"), "numpy": ("numpy", "numba"),
                "numba": ("numba", "numba")}
    for label, params in CONFIGS.items():
        for variant, (backend, model_backend) in variants.items():
            model = WristModel(backend=model_backend, **params.get("model_params", {}))
            rest = {k: v for k, v in params.items() if k != "model_params"}
            c = AdaptiveController({**rest, "model": model, "backend": backend})
            assert c.backend == backend
            ports = [c.q, c.qd, c.r, c.rd, c.rdd]
            if rest.get("bmflc_input") == "raw":
                ports += [c.q_raw, c.qd_raw]

            def prepare(i, ports=ports):
                for j, port in enumerate(ports):
                    port.v[:] = x[i, j]
            us = median_us(prepare, lambda i, c=c: c.step(i * 0.004), n)
            figures[f"adaptive_{label}_{variant}_step_us"] = (us, "us")
        before = figures[f"adaptive_{label}_before_step_us"][0]
        fast = figures[f"adaptive_{label}_numba_step_us"][0]
        figures[f"adaptive_{label}_speedup_vs_before"] = (before / fast, "ratio")
        figures[f"adaptive_{label}_numba_rt_fraction"] = (fast * 1e-6 / 0.004, "ratio")


def bench_ekf(n: int, figures: dict) -> None:
    rng = np.random.default_rng(2)
    t = np.arange(1500 + n) * 1e-3
    y = 0.3 * np.sin(2 * np.pi * 0.5 * t)[:, None] + 0.005 * rng.standard_normal((t.size, 2))
    cases = {"frozen": ({}, 1500), "varying": ({"freeze_gain": False}, 0),
             "steady": ({"steady_state": True}, 0)}
    for label, (params, warm) in cases.items():
        for backend in ("numpy", "numba"):
            b = EKFKinematics({**params, "backend": backend})
            b.reset()
            for k in range(warm):                 # the gain freezes after ~0.5 s
                b.y.v[:] = y[k]
                b.step(k * 1e-3)
            assert label != "frozen" or b.kf.frozen_at is not None

            def prepare(i, b=b, warm=warm):
                b.y.v[:] = y[warm + i]
            us = median_us(prepare, lambda i, b=b, warm=warm: b.step((warm + i) * 1e-3), n)
            figures[f"ekf_{label}_{backend}_step_us"] = (us, "us")
        figures[f"ekf_{label}_speedup"] = (figures[f"ekf_{label}_numpy_step_us"][0]
                                           / figures[f"ekf_{label}_numba_step_us"][0], "ratio")
        figures[f"ekf_{label}_numba_rt_fraction"] = (
            figures[f"ekf_{label}_numba_step_us"][0] * 1e-6 / 0.001, "ratio")


def bench_bmflc_lms(n: int, figures: dict) -> None:
    rng = np.random.default_rng(3)
    s = 0.2 * rng.standard_normal((n, 2))
    bm = BMFLCBlock()
    bm.reset()

    def prepare(i):
        bm.s.v[:] = s[i]
    figures["bmflc_lms_step_us"] = (median_us(prepare, lambda i: bm.step(i * 1e-3), n), "us")


def bench_scenario(name: str, seconds: float, figures: dict) -> None:
    import logging

    import exocosim

    logging.disable(logging.WARNING)
    path = Path(__file__).resolve().parents[1] / "scenarios" / "paper_a" / f"{name}.yaml"
    model_params = "{" + ", ".join(f"{k}: {v}" for k, v in FIG8["model_params"].items())
    reference = ["controller.backend=numpy", "ekf.backend=numpy",
                 f"controller.model_params={model_params}, backend: python}}"]
    tag = name.split("_")[0]
    k1_ulp = [f"controller.K1={float(np.nextafter(4.0, 5.0))!r}"]   # K1 = 4 in the scenarios
    signals = {}
    for label, overrides in (("reference", reference), ("numba", []),
                             ("reference_k1_ulp", reference + k1_ulp)):
        res = exocosim.simulate(path, [f"duration={seconds}", *overrides], progress=False)
        if not res.complete:
            raise RuntimeError(f"{name} ({label}) failed: {res.error}")
        signals[label] = res.signals
        if label == "reference_k1_ulp":
            continue
        figures[f"{tag}_{label}_realtime_factor"] = (res.real_time_factor, "x")
        for comp in ("controller", "ekf"):
            us = 1e6 * res.component_time_s[comp] / (seconds * 1000)
            figures[f"{tag}_{label}_{comp}_us_per_ms"] = (us, "us")
    ref = signals["reference"]
    scale = ref.abs().max().replace(0.0, 1.0)
    for label in ("numba", "reference_k1_ulp"):
        diff = float(((signals[label] - ref).abs().max() / scale).max())
        figures[f"{tag}_{label}_vs_reference_max_rel_diff"] = (diff, "ratio")
    figures[f"{tag}_realtime_factor_ratio"] = (figures[f"{tag}_numba_realtime_factor"][0]
                                               / figures[f"{tag}_reference_realtime_factor"][0],
                                               "ratio")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=3000)
    ap.add_argument("--scenario", default=None, help="e.g. fig8_disturbed, fig9_bmflc")
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    figures: dict[str, tuple[float, str]] = {}
    if args.scenario:
        bench_scenario(args.scenario, args.seconds, figures)
        for key, (value, unit) in figures.items():
            print(f"BENCH {key} {value:.4g} {unit}")
        return
    bench_model(args.calls, figures)
    bench_adaptive(args.calls, figures)
    bench_ekf(args.calls, figures)
    bench_bmflc_lms(args.calls, figures)
    for key, (value, unit) in figures.items():
        print(f"BENCH {key} {value:.4g} {unit}")


if __name__ == "__main__":
    main()
