"""Master overhead: N trivial FMUs at 1 kHz through the master vs a bare loop of raw fmpy calls.

The FMUs are the built-in C ``sensor_filter`` with one channel, noise and filter off (a
pass-through), chained ``f1.y -> f2.u -> ...``. The bare loop does what a hand-written MATLAB
or Python loop would do at best: per FMU per tick one raw SetReal, DoStep and GetReal on
preallocated ctypes buffers, the output buffer of one FMU being the input buffer of the next,
and one recorded value per tick. Both run in the same process, alternately, and the medians
are compared.

The mixed-types case chains the test FMU ``types`` of tests/cosim (FMI 3, built here) by one
Float64, one Int32 and one Boolean signal per hop; its bare loop makes the seven raw typed
calls per FMU per tick (SetFloat64, SetInt32, SetBoolean, DoStep, GetFloat64, GetInt32,
GetBoolean). The Real-only case above shows what typed signals cost a system without them.

    python benchmarks/bench_master.py [--fmus 10] [--seconds 5] [--repeats 5] [--case both]
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import time

import numpy as np


def scenario(n_fmus: int, seconds: float, fmi_version: str) -> dict:
    comps = {f"f{i}": {"fmu": "sensor_filter", "fmi_version": fmi_version,
                       "parameters": {"n": 1, "filter_on": False, "noise": 0}}
             for i in range(1, n_fmus + 1)}
    cons = [f"f{i}.y -> f{i + 1}.u" for i in range(1, n_fmus)]
    return {"name": "bench", "duration": seconds, "step": 0.001, "components": comps,
            "connections": cons, "record": [f"f{n_fmus}.y"]}


def master_run(scn: dict) -> float:
    from cosim.api import plan_scenario
    from cosim.master import Master

    plan = plan_scenario(scn)
    with Master(plan) as m:
        m.build()
        t0 = time.perf_counter()
        res = m.run(progress=False)
        wall = time.perf_counter() - t0
    assert res.complete, res.error
    return wall / plan.n_ticks


def bare_run(path: str, n_fmus: int, n_ticks: int, fmi_version: str,
             preconverted: bool = False) -> float:
    """The bare loop. ``preconverted``: call fresh ctypes pointers without argtypes, with
    arguments converted once (what the master's FMU adapter does); otherwise fmpy's raw
    functions, which convert their arguments on every call."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(path)
    unzip = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmi3 = fmi_version == "3.0"
    fmus = []
    for i in range(n_fmus):
        if fmi3:
            f = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"b{i}")
            f.instantiate()
            f.setBoolean([vr["filter_on"]], [False])
            f.enterInitializationMode()
            f.exitInitializationMode()
        else:
            f = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"b{i}")
            f.instantiate()
            f.setupExperiment(startTime=0.0)
            f.setBoolean([vr["filter_on"]], [False])
            f.enterInitializationMode()
            f.exitInitializationMode()
        fmus.append(f)
    vin = (ctypes.c_uint32 * 1)(vr["u[1]"])
    vout = (ctypes.c_uint32 * 1)(vr["y[1]"])
    bufs = [(ctypes.c_double * 1)() for _ in range(n_fmus + 1)]
    names = (("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64") if fmi3
             else ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"))

    def fns(f):  # noqa: ANN001, ANN202
        if not preconverted:
            return [f._functions[n] for n in names]
        out = []
        for n in names:
            fn = f.dll[n]
            fn.restype, fn.argtypes = ctypes.c_int, None
            out.append(fn)
        return out

    calls = [(*fns(f), ctypes.c_void_p(f.component) if preconverted else f.component,
              bufs[i], bufs[i + 1]) for i, f in enumerate(fmus)]
    one = ctypes.c_size_t(1) if preconverted else 1
    flag = (ctypes.c_bool(True) if fmi3 else ctypes.c_int(1)) if preconverted else 1
    hc = ctypes.c_double(0.001) if preconverted else 0.001
    conv = ctypes.c_double if preconverted else float
    rec = np.empty(n_ticks)
    last = bufs[-1]
    flags = [ctypes.byref(ctypes.c_bool()) for _ in range(3)] + [ctypes.byref(ctypes.c_double())]
    h = 0.001
    t0 = time.perf_counter()
    if fmi3:
        for k in range(n_ticks):
            t = conv(k * h)
            for set_, step, get, c, bin_, bout in calls:
                set_(c, vin, one, bin_, one)
                step(c, t, hc, flag, *flags)
                get(c, vout, one, bout, one)
            rec[k] = last[0]
    else:
        for k in range(n_ticks):
            t = conv(k * h)
            for set_, step, get, c, bin_, bout in calls:
                set_(c, vin, one, bin_)
                step(c, t, hc, flag)
                get(c, vout, one, bout)
            rec[k] = last[0]
    wall = time.perf_counter() - t0
    for f in fmus:
        f.terminate()
        f.freeInstance()
    return wall / n_ticks


MIXED = (("y_f64", "u_f64", "Float64", ctypes.c_double), ("y_int32", "u_int32", "Int32",
                                                         ctypes.c_int32),
         ("y_bool", "u_bool", "Boolean", ctypes.c_bool))


def types_fmu(dest: str) -> str:
    import importlib.util
    import sys
    from pathlib import Path

    here = Path(__file__).resolve().parents[1] / "tests" / "cosim" / "c_fmus.py"
    spec = importlib.util.spec_from_file_location("exocosim_test_c_fmus", here)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return str(mod.build("types", "3.0", Path(dest)))


def mixed_scenario(path: str, n_fmus: int, seconds: float) -> dict:
    comps = {f"f{i}": {"fmu": path} for i in range(1, n_fmus + 1)}
    cons = [f"f{i}.{y} -> f{i + 1}.{u}" for i in range(1, n_fmus) for y, u, _, _ in MIXED]
    return {"name": "bench_mixed", "duration": seconds, "step": 0.001, "components": comps,
            "connections": cons, "record": [f"f{n_fmus}.{y}" for y, _, _, _ in MIXED]}


def bare_mixed(path: str, n_fmus: int, n_ticks: int) -> float:
    """fmpy's raw functions, three typed sets, DoStep and three typed gets per FMU per tick."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(path)
    unzip = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmus = []
    for i in range(n_fmus):
        f = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzip,
                      modelIdentifier="types", instanceName=f"b{i}")
        f.instantiate()
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append(f)
    bufs = [[(ct * 1)() for _, _, _, ct in MIXED] for _ in range(n_fmus + 1)]
    vin = [(ctypes.c_uint32 * 1)(vr[u]) for _, u, _, _ in MIXED]
    vout = [(ctypes.c_uint32 * 1)(vr[y]) for y, _, _, _ in MIXED]
    calls = []
    for i, f in enumerate(fmus):
        sets = [(f._functions[f"fmi3Set{t}"], vin[j], bufs[i][j])
                for j, (_, _, t, _) in enumerate(MIXED)]
        gets = [(f._functions[f"fmi3Get{t}"], vout[j], bufs[i + 1][j])
                for j, (_, _, t, _) in enumerate(MIXED)]
        calls.append((f.component, f._functions["fmi3DoStep"], sets, gets))
    flags = [ctypes.byref(ctypes.c_bool()) for _ in range(3)] + [ctypes.byref(ctypes.c_double())]
    rec = np.empty((n_ticks, 3))
    last = bufs[-1]
    t0 = time.perf_counter()
    for k in range(n_ticks):
        t = k * 0.001
        for c, step, sets, gets in calls:
            for fn, v, b in sets:
                fn(c, v, 1, b, 1)
            step(c, t, 0.001, 1, *flags)
            for fn, v, b in gets:
                fn(c, v, 1, b, 1)
        rec[k] = (last[0][0], last[1][0], last[2][0])
    wall = time.perf_counter() - t0
    for f in fmus:
        f.terminate()
        f.freeInstance()
    return wall / n_ticks


def run_mixed(args: argparse.Namespace) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = types_fmu(tmp)
        scn = mixed_scenario(path, args.fmus, args.seconds)
        n_ticks = round(args.seconds / 0.001)
        master, bare = [], []
        for _ in range(args.repeats):
            master.append(master_run(scn))
            bare.append(bare_mixed(path, args.fmus, n_ticks))
    m, b = statistics.median(master), statistics.median(bare)
    print(f"mixed types: {args.fmus} FMUs (FMI 3.0), Float64 + Int32 + Boolean per hop: "
          f"master {m * 1e6:.2f} us/tick, bare fmpy loop {b * 1e6:.2f} us/tick")
    print(f"BENCH master_us_per_tick_mixed {m * 1e6:.3f} us")
    print(f"BENCH bare_us_per_tick_mixed {b * 1e6:.3f} us")
    print(f"BENCH master_over_bare_mixed {m / b:.3f} ratio")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fmus", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmi", default="2.0", choices=["2.0", "3.0"])
    ap.add_argument("--case", default="both", choices=["real", "mixed", "both"])
    args = ap.parse_args()
    if args.case in ("mixed", "both"):
        run_mixed(args)
    if args.case == "mixed":
        return
    from fmus import registry

    path = str(registry.builtin_path("sensor_filter", args.fmi, n=1))
    scn = scenario(args.fmus, args.seconds, args.fmi)
    n_ticks = round(args.seconds / 0.001)
    master, bare, bare_c = [], [], []
    for _ in range(args.repeats):
        master.append(master_run(scn))
        bare.append(bare_run(path, args.fmus, n_ticks, args.fmi))
        bare_c.append(bare_run(path, args.fmus, n_ticks, args.fmi, preconverted=True))
    m, b, bc = (statistics.median(x) for x in (master, bare, bare_c))
    print(f"{args.fmus} FMUs (FMI {args.fmi}), {n_ticks} ticks, {args.repeats} repeats")
    print(f"master: {m * 1e6:.2f} us/tick   bare fmpy loop: {b * 1e6:.2f} us/tick   "
          f"bare pre-converted ctypes loop: {bc * 1e6:.2f} us/tick")
    tag = args.fmi.replace(".", "")
    print(f"BENCH master_us_per_tick_fmi{tag} {m * 1e6:.3f} us")
    print(f"BENCH bare_us_per_tick_fmi{tag} {b * 1e6:.3f} us")
    print(f"BENCH bare_ctypes_us_per_tick_fmi{tag} {bc * 1e6:.3f} us")
    print(f"BENCH master_over_bare_fmi{tag} {m / b:.3f} ratio")
    print(f"BENCH master_over_bare_ctypes_fmi{tag} {m / bc:.3f} ratio")


if __name__ == "__main__":
    main()
