"""Master overhead: N trivial FMUs at 1 kHz through the master vs a bare loop of raw fmpy calls.

The FMUs are the built-in C ``sensor_filter`` with one channel, noise and filter off (a
pass-through), chained ``f1.y -> f2.u -> ...``. The bare loop does what a hand-written MATLAB
or Python loop would do at best: per FMU per tick one raw SetReal, DoStep and GetReal on
preallocated ctypes buffers, the output buffer of one FMU being the input buffer of the next,
and one recorded value per tick. Both run in the same process, alternately, and the medians
are compared.

    python benchmarks/bench_master.py [--fmus 10] [--seconds 5] [--repeats 5]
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


def master_run(scn: dict, stream: bool = False) -> float:
    """Seconds per tick of Master.run; ``stream``: the recorded rows go to a run folder's
    append log (what ``exocosim run`` does) instead of memory."""
    import tempfile
    from pathlib import Path

    from cosim.api import plan_scenario
    from cosim.master import Master
    from cosim.signal_log import LogSink

    plan = plan_scenario(scn)
    with tempfile.TemporaryDirectory() as tmp, Master(plan) as m:
        m.build()
        sink = LogSink(Path(tmp)) if stream else None
        t0 = time.perf_counter()
        res = m.run(progress=False, recorder=sink)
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fmus", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmi", default="2.0", choices=["2.0", "3.0"])
    args = ap.parse_args()
    from fmus import registry

    path = str(registry.builtin_path("sensor_filter", args.fmi, n=1))
    scn = scenario(args.fmus, args.seconds, args.fmi)
    n_ticks = round(args.seconds / 0.001)
    master, stream, bare, bare_c = [], [], [], []
    for _ in range(args.repeats):
        master.append(master_run(scn))
        stream.append(master_run(scn, stream=True))
        bare.append(bare_run(path, args.fmus, n_ticks, args.fmi))
        bare_c.append(bare_run(path, args.fmus, n_ticks, args.fmi, preconverted=True))
    m, ms, b, bc = (statistics.median(x) for x in (master, stream, bare, bare_c))
    print(f"{args.fmus} FMUs (FMI {args.fmi}), {n_ticks} ticks, {args.repeats} repeats")
    print(f"master: {m * 1e6:.2f} us/tick (streaming to disk {ms * 1e6:.2f})   bare fmpy loop: "
          f"{b * 1e6:.2f} us/tick   bare pre-converted ctypes loop: {bc * 1e6:.2f} us/tick")
    tag = args.fmi.replace(".", "")
    print(f"BENCH master_us_per_tick_fmi{tag} {m * 1e6:.3f} us")
    print(f"BENCH master_stream_us_per_tick_fmi{tag} {ms * 1e6:.3f} us")
    print(f"BENCH master_stream_over_bare_ctypes_fmi{tag} {ms / bc:.3f} ratio")
    print(f"BENCH bare_us_per_tick_fmi{tag} {b * 1e6:.3f} us")
    print(f"BENCH bare_ctypes_us_per_tick_fmi{tag} {bc * 1e6:.3f} us")
    print(f"BENCH master_over_bare_fmi{tag} {m / b:.3f} ratio")
    print(f"BENCH master_over_bare_ctypes_fmi{tag} {m / bc:.3f} ratio")


if __name__ == "__main__":
    main()
