"""Cost of the SEA arm plant (paper B) at 1 ms communication steps, n = 3: the
``sea_arm_plant`` FMU against the Exudyn model stepped directly (plant.sea_arm.SeaArmStepper),
in the same process and run, blocks interleaved.

Both do the same work per step: set the 9 inputs (they change every step), advance 1 ms, read
the 15 outputs. ``sea_arm_fmu_overhead`` = FMU / direct - 1 (wall clock);
``sea_arm_realtime_factor`` = 1 ms / FMU wall time per step (target >= 10x);
``..._cpu`` figures use the process CPU time (the plant's own cost on a shared machine).
The native FMU ``sea_arm_plant_native`` (the reduced model in C, two-stage SDIRK at 0.5 ms
sub-steps) is driven the same way in the same blocks: ``sea_arm_native_realtime_factor``
(wall), ``..._cpu``, ``sea_arm_native_speedup`` over the pythonfmu FMU, and ``..._c``, the
FMU stepped by a plain-C importer (fmus/c/fmi2_drive.c), its own cost without Python.

    python benchmarks/bench_sea_arm.py [--steps 2000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from plant_paths import DirectPath, FMUPath, H, measure  # noqa: E402


def row(k: int) -> list[float]:
    t = k * H
    u = [8.0 * math.sin(2.0 * t + j) for j in range(3)]
    tau_e = [0.5 * math.cos(3.0 * t + j) for j in range(3)]
    dist = [0.05 * math.sin(40.0 * t + j) for j in range(3)]
    return u + tau_e + dist


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()

    import fmpy

    from fmus import c_drive, registry
    from plant.sea_arm.stepper import SeaArmStepper

    fmu = str(registry.builtin_path("sea_arm_plant"))
    native = str(registry.builtin_path("sea_arm_plant_native"))
    with tempfile.TemporaryDirectory(prefix="bench_sea_arm_") as tmp:
        unzip = fmpy.extract(fmu, os.path.join(tmp, "fmu"))
        paths = {"fmu": FMUPath(fmu, unzip, "plant", {}), "direct": DirectPath(SeaArmStepper()),
                 "native": FMUPath(native, fmpy.extract(native, os.path.join(tmp, "nat")),
                                   "native", {})}
        try:
            res = measure(paths, row, args.steps, args.repeats)
        finally:
            for p in paths.values():
                p.close()
        exe = c_drive.compile_drive(Path(tmp))
        copy = Path(tmp) / "sea_arm_plant_native.fmu"
        copy.write_bytes(Path(native).read_bytes())
        md = fmpy.read_model_description(native)
        ins = [v.name for v in md.modelVariables if v.causality == "input"]
        outs = [v.name for v in md.modelVariables if v.causality == "output"]
        rows = [row(k) for k in range(10 * args.steps)]
        c_cpu = 1e-6 * statistics.median(
            c_drive.drive(exe, copy, ins, outs, H, len(rows), rows).cpu_us_per_step
            for _ in range(args.repeats))
    (fmu_wall, fmu_cpu), (dir_wall, _) = res["fmu"], res["direct"]
    nat_wall, nat_cpu = res["native"]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"BENCH sea_arm_direct_step {dir_wall * 1e6:.1f} us")
    print(f"BENCH sea_arm_fmu_step {fmu_wall * 1e6:.1f} us")
    print(f"BENCH sea_arm_realtime_factor {H / fmu_wall:.1f} x")
    print(f"BENCH sea_arm_realtime_factor_cpu {H / fmu_cpu:.1f} x")
    print(f"BENCH sea_arm_fmu_overhead {100 * (fmu_wall / dir_wall - 1):.1f} %")
    print(f"BENCH sea_arm_native_fmu_step {nat_wall * 1e6:.1f} us")
    print(f"BENCH sea_arm_native_fmu_step_c {c_cpu * 1e6:.2f} us")
    print(f"BENCH sea_arm_native_speedup {fmu_wall / nat_wall:.1f} x")
    print(f"BENCH sea_arm_native_realtime_factor_cpu {H / nat_cpu:.0f} x")
    print(f"BENCH sea_arm_native_realtime_factor_c {H / c_cpu:.0f} x")
    print(f"BENCH sea_arm_native_realtime_factor {H / nat_wall:.0f} x")


if __name__ == "__main__":
    main()
