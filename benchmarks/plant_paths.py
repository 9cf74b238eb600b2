"""Two ways to step a plant package at 1 ms, shared by the plant benchmarks: its pythonfmu FMU
driven as the master drives it (raw fmi2SetReal / fmi2DoStep / fmi2GetReal on preallocated
ctypes buffers) and its stepper called directly through the calls the FMU's slave makes
(set_inputs, advance_to, outputs). Blocks of steps of both are interleaved by
:func:`measure`, so machine load affects both alike."""

from __future__ import annotations

import ctypes
import statistics
import time
from collections.abc import Callable
from typing import Any

H = 1e-3


class FMUPath:
    """A plant FMU through fmpy's raw FMI 2 functions with preallocated buffers."""

    def __init__(self, path: str, unzip: str, name: str, parameters: dict[str, object]):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        from cosim.fmu import guard_pythonfmu_exit

        md = read_model_description(path)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        ins = [v.name for v in md.modelVariables if v.causality == "input"]
        outs = [v.name for v in md.modelVariables if v.causality == "output"]
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        guard_pythonfmu_exit(self.fmu.dll)
        self.fmu.setupExperiment(startTime=0.0)
        for key, value in parameters.items():
            if isinstance(value, bool):
                self.fmu.setBoolean([vr[key]], [value])
            else:
                self.fmu.setReal([vr[key]], [float(value)])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.n_in, self.n_out = len(ins), len(outs)
        self.vin = (ctypes.c_uint32 * self.n_in)(*[vr[n] for n in ins])
        self.vout = (ctypes.c_uint32 * self.n_out)(*[vr[n] for n in outs])
        self.bin = (ctypes.c_double * self.n_in)()
        self.bout = (ctypes.c_double * self.n_out)()
        f = self.fmu._functions
        self.set_, self.step_, self.get_ = f["fmi2SetReal"], f["fmi2DoStep"], f["fmi2GetReal"]
        self.k = 0

    def run(self, rows: list[list[float]]) -> float:
        set_, step_, get_, c = self.set_, self.step_, self.get_, self.fmu.component
        vin, vout, bin_, bout, n_in, n_out = (self.vin, self.vout, self.bin, self.bout,
                                              self.n_in, self.n_out)
        t0 = time.perf_counter()
        for row in rows:
            bin_[:] = row
            set_(c, vin, n_in, bin_)
            if step_(c, self.k * H, H, 1) != 0:
                raise RuntimeError(f"fmi2DoStep failed at step {self.k}")
            get_(c, vout, n_out, bout)
            self.k += 1
        return (time.perf_counter() - t0) / len(rows)

    def close(self) -> None:
        self.fmu.terminate()
        # keep pythonfmu's library loaded: fmpy's freeInstance unloads it, and its destructor
        # then touches the interpreter (heap corruption at process exit)
        self.fmu.fmi2FreeInstance(self.fmu.component)


class DirectPath:
    """A plant package's stepper, through the calls the FMU's slave makes."""

    def __init__(self, stepper: Any):
        self.s = stepper
        self.k = 0

    def run(self, rows: list[list[float]]) -> float:
        s = self.s
        t0 = time.perf_counter()
        for u in rows:
            s.set_inputs(u)
            s.advance_to(self.k * H + H)
            s.outputs()
            self.k += 1
        return (time.perf_counter() - t0) / len(rows)

    def close(self) -> None:
        self.s.close()


def measure(paths: dict[str, FMUPath | DirectPath], row: Callable[[int], list[float]],
            steps: int, repeats: int) -> dict[str, tuple[float, float]]:
    """Median (wall, CPU) seconds per step of each path, blocks interleaved; the first block
    of each path warms it up and is not counted."""
    walls: dict[str, list[float]] = {n: [] for n in paths}
    cpus: dict[str, list[float]] = {n: [] for n in paths}
    for r in range(repeats + 1):
        rows = [row(k) for k in range(r * steps, (r + 1) * steps)]
        for name, path in paths.items():
            c0 = time.process_time()
            wall = path.run(rows)
            if r:
                walls[name].append(wall)
                cpus[name].append((time.process_time() - c0) / len(rows))
    return {n: (statistics.median(walls[n]), statistics.median(cpus[n])) for n in paths}
