"""Cost of the wrist plant at 1 ms communication steps: the ``wrist_plant`` FMU against the
Exudyn model stepped directly (plant.wrist.stepper.WristStepper), in the same process and run.

Both do the same work per step: set the 8 inputs (they change every step, as tremor and
disturbance torques do), advance 1 ms, read the 9 outputs (q, qd, theta, thetad and the
loop-closure error). The FMU is driven as the master drives it: raw ``fmi2SetReal``,
``fmi2DoStep`` and ``fmi2GetReal`` on preallocated ctypes buffers. Blocks of steps alternate
between the two so that machine load affects both alike; per path the median time per step
over the blocks is used.

    python benchmarks/bench_wrist_plant.py [--steps 2000] [--repeats 7] [--no-fast] [--no-floor]
                                           [--native-only]

Figures: ``wrist_fmu_overhead`` = FMU / direct - 1, wall clock (target <= 20 %), and
``wrist_realtime_factor`` = 1 ms / FMU wall time per step (target >= 15x).
``wrist_realtime_factor_cpu`` uses the process CPU time instead: on a machine shared with other
jobs it is the plant's own cost, which wall time inflates by the waiting for a core (the load
average is printed with the figures). Configurations (suffix of the figure names):

* none: the defaults (input changes handled by the closed-form shift of the integrator's
  accelerations, Newton rtol 1e-5);
* ``_full_restart``: Exudyn re-initialises the integrator at every input change;
* ``_legacy_settings``: the defaults before the shift existed (full restart, Newton rtol 1e-6);
* ``_no_restart``: integrate through the input jumps (first order, see StepperSettings);
* ``_constant_inputs``: nothing changes, so there is nothing to restart.

``..._exudyn_fast`` repeats the default configuration in a child process with
``EXUDYN_MODULE=fast`` (Exudyn's module without range checks, chosen before exudyn is imported;
not the default). ``wrist_pythonfmu_floor_step`` is the same three FMI calls on a pythonfmu FMU
whose slave does nothing: the least any pythonfmu plant costs per step on this machine.

The native FMU ``wrist_plant_native`` (the reduced model in C, RK4 at 1 ms) is driven the same
way, interleaved with the pythonfmu FMU: ``wrist_native_realtime_factor`` = 1 ms / its wall
time per step (target >= 500x), ``..._cpu`` with CPU time, ``wrist_native_speedup`` = the
pythonfmu FMU's time over the native one's (same run). Through Python each step is three
ctypes calls whose own cost (a few us) is most of it; ``wrist_native_realtime_factor_c`` is
the same FMU stepped by a plain-C importer (fmus/c/fmi2_drive.c: set the 8 inputs, doStep,
get the 9 outputs), which is what the FMU itself costs; ``wrist_native_io_floor_step_cpu`` is
the Python loop's set and get alone (no doStep), the floor under the Python-driven figure.
``--native-only`` skips the Exudyn configurations.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import plant_paths  # noqa: E402
from plant_paths import DirectPath, FMUPath, H  # noqa: E402

INPUTS = ["tau_exo[1]", "tau_exo[2]", "tau_human[1]", "tau_human[2]", "tau_tremor[1]",
          "tau_tremor[2]", "tau_dist[1]", "tau_dist[2]"]
OUTPUTS = ["q[1]", "q[2]", "qd[1]", "qd[2]", "theta[1]", "theta[2]", "thetad[1]", "thetad[2]",
           "constraint_error"]
#: label -> (StepperSettings fields, inputs vary)
CONFIGS = {
    "": ({}, True),
    "_full_restart": ({"full_restart": True}, True),
    "_legacy_settings": ({"full_restart": True, "newton_rel_tol": 1e-6}, True),
    "_no_restart": ({"restart_on_input_change": False}, True),
    "_constant_inputs": ({}, False),
}


def input_row(k: int, vary: bool) -> list[float]:
    t = k * H if vary else 0.0
    return [0.3 * math.sin(5 * t) + 0.05, 0.3 * math.sin(4.1 * t) - 0.1,
            0.05 * math.sin(2 * t) + 0.1, 0.05, 0.02 * math.sin(31 * t), 0.02 * math.cos(29 * t),
            0.003 * math.sin(80 * t), 0.003 * math.cos(70 * t)]


def measure(paths: dict[str, FMUPath | DirectPath], vary: bool, steps: int,
            repeats: int) -> dict[str, float]:
    """Median wall (``name``) and CPU (``name_cpu``) time per step of each path, blocks
    interleaved (benchmarks/plant_paths.py); the paths are closed afterwards."""
    try:
        res = plant_paths.measure(paths, lambda k: input_row(k, vary), steps, repeats)
    finally:
        for path in paths.values():
            path.close()
    return {**{n: w for n, (w, _) in res.items()}, **{f"{n}_cpu": c for n, (_, c) in res.items()}}


def floor_fmu(out_dir: Path) -> Path:
    """Build a pythonfmu FMU with the wrist's 8 inputs and 9 outputs whose slave does
    nothing (the cost of the pythonfmu layer alone)."""
    src = out_dir / "exocosim_bench_floor_slave.py"
    src.write_text(
        "from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability\n"
        "from pythonfmu.variables import Real\n\n\n"
        "class BenchFloor(Fmi2Slave):\n"
        "    def __init__(self, **kwargs):\n"
        "        super().__init__(**kwargs)\n"
        "        self._y = [0.0] * 9\n"
        "        for i in range(8):\n"
        "            self.register_variable(Real(f'u{i}', causality=Fmi2Causality.input,\n"
        "                variability=Fmi2Variability.continuous, getter=lambda: 0.0,\n"
        "                setter=lambda x: None))\n"
        "        for i in range(9):\n"
        "            self.register_variable(Real(f'y{i}', causality=Fmi2Causality.output,\n"
        "                variability=Fmi2Variability.continuous, getter=lambda: 0.0))\n\n"
        "    def set_real(self, vrs, values):\n"
        "        self._u = values\n\n"
        "    def get_real(self, vrs):\n"
        "        return self._y\n\n"
        "    def do_step(self, current_time, step_size):\n"
        "        return True\n")
    res = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d",
                          str(out_dir)], cwd=out_dir, capture_output=True, text=True)
    built = sorted(out_dir.glob("*.fmu"))
    if res.returncode != 0 or not built:
        raise RuntimeError(f"building the floor FMU failed: {res.stderr[-2000:]}")
    return built[0]


def run_configs(path: str, unzip: str, steps: int, repeats: int,
                labels: list[str]) -> dict[str, dict[str, float]]:
    from plant.wrist import StepperSettings, WristStepper

    results = {}
    for label in labels:
        settings, vary = CONFIGS[label]
        paths = {"fmu": FMUPath(path, unzip, f"bench{label}", settings),
                 "direct": DirectPath(WristStepper(settings=StepperSettings(**settings)))}
        results[label] = r = measure(paths, vary, steps, repeats)
        print(f"{label or '_default'}: FMU {r['fmu'] * 1e6:.1f} us/step wall "
              f"({r['fmu_cpu'] * 1e6:.1f} CPU), direct {r['direct'] * 1e6:.1f} us/step wall "
              f"({r['direct_cpu'] * 1e6:.1f} CPU); median of {repeats} x {steps}")
    return results


def print_bench(results: dict[str, dict[str, float]], suffix: str = "") -> None:
    for label, r in results.items():
        tag = label + suffix
        print(f"BENCH wrist_direct_step{tag} {r['direct'] * 1e6:.1f} us")
        print(f"BENCH wrist_fmu_step{tag} {r['fmu'] * 1e6:.1f} us")
        print(f"BENCH wrist_fmu_step_cpu{tag} {r['fmu_cpu'] * 1e6:.1f} us")
    for label, r in results.items():
        tag = label + suffix
        print(f"BENCH wrist_fmu_overhead{tag} {100 * (r['fmu'] / r['direct'] - 1):.1f} %")
        print(f"BENCH wrist_realtime_factor_cpu{tag} {H / r['fmu_cpu']:.1f} x")
        print(f"BENCH wrist_realtime_factor{tag} {H / r['fmu']:.1f} x")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--no-fast", action="store_true", help="skip the EXUDYN_MODULE=fast run")
    ap.add_argument("--no-floor", action="store_true", help="skip the pythonfmu floor")
    ap.add_argument("--native-only", action="store_true",
                    help="only the native FMU against the pythonfmu one")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from fmpy import extract

    from fmus import registry

    path = str(registry.builtin_path("wrist_plant"))
    unzip = extract(path)
    native = native_figures(path, unzip, args.steps, args.repeats)
    if args.native_only:
        print_native(native)
        return
    if args.child:          # the EXUDYN_MODULE=fast run: default configuration only
        print_bench(run_configs(path, unzip, args.steps, args.repeats, [""]), "_exudyn_fast")
        return
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} on "
          f"{os.cpu_count()} cores")
    results = run_configs(path, unzip, args.steps, args.repeats, list(CONFIGS))
    floor = None
    if not args.no_floor:
        with tempfile.TemporaryDirectory(prefix="exocosim_floor_") as tmp:
            fpath = str(floor_fmu(Path(tmp)))
            floor = measure({"floor": FMUPath(fpath, extract(fpath), "floor", {})}, True,
                            args.steps, args.repeats)
    child = None
    if not args.no_fast:
        env = {**os.environ, "EXUDYN_MODULE": "fast"}
        child = subprocess.run([sys.executable, __file__, "--child", "--steps", str(args.steps),
                                "--repeats", str(args.repeats)], env=env, capture_output=True,
                               text=True)
        if child.returncode != 0:
            print(f"EXUDYN_MODULE=fast run failed: {child.stderr[-2000:]}")
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")
    print_bench(results)
    if floor is not None:
        print(f"BENCH wrist_pythonfmu_floor_step {floor['floor'] * 1e6:.1f} us")
    if child is not None and child.returncode == 0:
        print("\n".join(line for line in child.stdout.splitlines() if line.startswith("BENCH")))
    print_native(native)


class IOFloorPath(FMUPath):
    """The set and get calls of a step without the doStep: what Python and ctypes cost per
    step before the FMU computes anything."""

    def run(self, rows: list[list[float]]) -> float:
        set_, get_, c = self.set_, self.get_, self.fmu.component
        vin, vout, bin_, bout, n_in, n_out = (self.vin, self.vout, self.bin, self.bout,
                                              self.n_in, self.n_out)
        t0 = time.perf_counter()
        for row in rows:
            bin_[:] = row
            set_(c, vin, n_in, bin_)
            get_(c, vout, n_out, bout)
        return (time.perf_counter() - t0) / len(rows)


def native_figures(path: str, unzip: str, steps: int, repeats: int) -> dict[str, float]:
    """The native FMU against the pythonfmu one (interleaved blocks, raw FMI calls), and from
    the plain-C importer; seconds per step."""
    from fmpy import extract

    from fmus import c_drive, registry

    native = str(registry.builtin_path("wrist_plant_native"))
    paths = {"native": FMUPath(native, extract(native), "native", {}),
             "io": IOFloorPath(native, extract(native), "io", {}),
             "fmu": FMUPath(path, unzip, "pythonfmu", {})}
    out = measure(paths, True, steps, repeats)
    rows = [input_row(k, True) for k in range(50 * steps)]
    with tempfile.TemporaryDirectory(prefix="exocosim_drive_") as tmp:
        exe = c_drive.compile_drive(Path(tmp))
        copy = Path(tmp) / "wrist_plant_native.fmu"
        copy.write_bytes(Path(native).read_bytes())
        c_cpu = statistics.median(
            c_drive.drive(exe, copy, INPUTS, OUTPUTS, H, len(rows), rows).cpu_us_per_step
            for _ in range(repeats))
    return {**out, "c_cpu": 1e-6 * c_cpu}


def print_native(r: dict[str, float]) -> None:
    print(f"native: FMU {r['native'] * 1e6:.2f} us/step wall ({r['native_cpu'] * 1e6:.2f} CPU) "
          f"through fmpy's raw calls, {r['c_cpu'] * 1e6:.3f} us/step CPU from C; pythonfmu "
          f"{r['fmu'] * 1e6:.1f} us/step wall")
    print(f"BENCH wrist_native_fmu_step {r['native'] * 1e6:.2f} us")
    print(f"BENCH wrist_native_io_floor_step_cpu {r['io_cpu'] * 1e6:.2f} us")
    print(f"BENCH wrist_native_fmu_step_c {r['c_cpu'] * 1e6:.3f} us")
    print(f"BENCH wrist_native_speedup {r['fmu'] / r['native']:.1f} x")
    print(f"BENCH wrist_native_realtime_factor_cpu {H / r['native_cpu']:.0f} x")
    print(f"BENCH wrist_native_realtime_factor_c {H / r['c_cpu']:.0f} x")
    print(f"BENCH wrist_native_realtime_factor {H / r['native']:.0f} x")


if __name__ == "__main__":
    main()
