"""Fixtures for the C signal FMUs: built once per session into a temporary folder through
:func:`fmus.registry.builtin_path`, and a small driver over fmpy's FMI 2 / FMI 3 classes that
records the FMU's log messages."""

from __future__ import annotations

import shutil
from collections.abc import Iterator, Sequence
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

from fmus import registry


@pytest.fixture(scope="session")
def signal_fmu(tmp_path_factory: pytest.TempPathFactory):
    """signal_fmu(name, fmi_version="2.0", n=2) -> Path of the built FMU (cached)."""
    build_dir = tmp_path_factory.mktemp("signal_fmus")
    cache: dict[tuple[str, str, int], Path] = {}

    def get(name: str, fmi_version: str = "2.0", n: int = 2) -> Path:
        key = (name, fmi_version, n)
        if key not in cache:
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(registry, "BUILD_DIR", build_dir)
                # load only this provider, so these tests do not depend on the import of the
                # others (the registry re-raises the ModuleNotFoundError of a provider whose
                # package is missing); both attributes are restored on leaving
                mp.setattr(registry, "_PROVIDERS", ("fmus.signal_build",))
                mp.setattr(registry, "_loaded", False)
                cache[key] = registry.builtin_path(name, fmi_version, n=n)
        return cache[key]

    return get


class Driver:
    """One instance of an FMU through fmpy's FMI 2 or FMI 3 class, addressed by variable
    name. ``messages`` collects (status, message) of every log call of the FMU."""

    def __init__(self, path: Path, unzip_dir: str, name: str = "inst", logging_on: bool = False):
        self.md = fmpy.read_model_description(str(path))
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        ident = self.md.coSimulation.modelIdentifier
        if self.fmi3:
            self.fmu = FMU3Slave(guid=self.md.instantiationToken, unzipDirectory=unzip_dir,
                                 modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log3)
        else:
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip_dir,
                                 modelIdentifier=ident, instanceName=name)
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
            self._callbacks = cb
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        self.open = True

    def _log2(self, env, instance, status, category, message):
        self.messages.append((status, message.decode()))

    def _log3(self, env, status, category, message):
        self.messages.append((status, message.decode()))

    def log_text(self) -> str:
        return "\n".join(m for _, m in self.messages)

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, values: dict[str, object]) -> None:
        for name, value in values.items():
            v = self.vars[name]
            t = v.type
            if t in ("Real", "Float64"):
                (self.fmu.setFloat64 if self.fmi3 else self.fmu.setReal)([v.valueReference],
                                                                         [float(value)])
            elif t in ("Integer", "Int32"):
                (self.fmu.setInt32 if self.fmi3 else self.fmu.setInteger)([v.valueReference],
                                                                          [int(value)])
            elif t == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self.fmu.setString([v.valueReference], [str(value)])

    def get(self, names: Sequence[str]) -> np.ndarray:
        vrs = [self.vr(n) for n in names]
        get = self.fmu.getFloat64 if self.fmi3 else self.fmu.getReal
        return np.array(get(vrs), dtype=float)

    def get_int(self, name: str) -> int:
        get = self.fmu.getInt32 if self.fmi3 else self.fmu.getInteger
        return int(get([self.vr(name)])[0])

    def get_string(self, name: str) -> str:
        value = self.fmu.getString([self.vr(name)])[0]
        return value.decode() if isinstance(value, bytes) else value

    def setup(self, params: dict[str, object] | None = None, start: float = 0.0) -> None:
        """Sets parameters, enters and leaves initialization mode."""
        if not self.fmi3:
            self.fmu.setupExperiment(startTime=start)
        self.set(params or {})
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=start)
        else:
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def reset(self) -> None:
        self.fmu.reset()

    def close(self) -> None:
        if self.open:
            try:
                self.fmu.terminate()
            except Exception:  # noqa: BLE001 - terminate is refused after an error; free anyway
                pass
            self.fmu.freeInstance()
            self.open = False


@pytest.fixture
def open_fmu(tmp_path: Path) -> Iterator:
    """open_fmu(path, name="inst", logging_on=False) -> Driver, freed after the test."""
    drivers: list[Driver] = []
    unzipped: dict[Path, str] = {}

    def make(path: Path, name: str = "inst", logging_on: bool = False) -> Driver:
        if path not in unzipped:
            unzipped[path] = fmpy.extract(str(path), str(tmp_path / f"unzip{len(unzipped)}"))
        d = Driver(path, unzipped[path], name=name, logging_on=logging_on)
        drivers.append(d)
        return d

    yield make
    for d in drivers:
        d.close()
    for folder in unzipped.values():
        shutil.rmtree(folder, ignore_errors=True)


def run(driver: Driver, inputs: dict[str, np.ndarray], outputs: Sequence[str], h: float,
        steps: int, t0: float = 0.0) -> np.ndarray:
    """Steps driver `steps` times; before step k sets every input name to inputs[name][k];
    returns the outputs after each step, shape (steps, len(outputs)). Time is t0 + k h."""
    out = np.empty((steps, len(outputs)))
    names = list(inputs)
    for k in range(steps):
        if names:
            driver.set({n: inputs[n][k] for n in names})
        driver.step(t0 + k * h, h)
        out[k] = driver.get(outputs)
    return out


@pytest.fixture
def run_fmu():
    """The :func:`run` helper (tests cannot import conftest under importlib mode)."""
    return run


class PlantDriver:
    """One instance of a pythonfmu plant FMU (FMI 2), its inputs and outputs in the model
    description's order; collects the FMU's log messages. Closing keeps pythonfmu's library
    loaded and leaves an instance that went Fatal allocated (see cosim/fmu.py: pythonfmu 0.7
    would release its Python objects twice)."""

    def __init__(self, path: Path, unzip_dir: str, name: str):
        from cosim.fmu import guard_pythonfmu_exit

        self.md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.input_names = [v.name for v in self.md.modelVariables if v.causality == "input"]
        self.output_names = [v.name for v in self.md.modelVariables
                             if v.causality == "output"]
        self.messages: list[str] = []
        self.fatal = False
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self._cb = cb
        self.fmu.instantiate(callbacks=cb, loggingOn=True)
        guard_pythonfmu_exit(self.fmu.dll)
        self.in_vrs = [self.vr[n] for n in self.input_names]
        self.out_vrs = [self.vr[n] for n in self.output_names]

    def _log(self, env, instance, status, category, message):
        self.messages.append(message.decode())
        self.fatal = self.fatal or status >= 4

    def init(self, params: dict[str, object] | None = None) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        for name, value in (params or {}).items():
            if isinstance(value, bool):
                self.fmu.setBoolean([self.vr[name]], [value])
            elif isinstance(value, int):
                self.fmu.setInteger([self.vr[name]], [value])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float, u: Sequence[float]) -> np.ndarray:
        self.fmu.setReal(self.in_vrs, list(u))
        self.fmu.doStep(t, h)
        return self.outputs()

    def outputs(self) -> np.ndarray:
        return np.array(self.fmu.getReal(self.out_vrs))

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except fmpy.fmi1.FMICallException:
            pass                    # terminate is refused after an error; free anyway
        if not self.fatal:
            self.fmu.fmi2FreeInstance(self.fmu.component)


@pytest.fixture
def open_plant_fmu(tmp_path: Path) -> Iterator:
    """open_plant_fmu(path, name="plant") -> PlantDriver, closed after the test."""
    drivers: list[PlantDriver] = []
    unzipped: dict[Path, str] = {}

    def make(path: Path, name: str = "plant") -> PlantDriver:
        if path not in unzipped:
            unzipped[path] = fmpy.extract(str(path), str(tmp_path / f"unzip{len(unzipped)}"))
        drivers.append(PlantDriver(path, unzipped[path], name))
        return drivers[-1]

    yield make
    for d in drivers:
        d.close()


@pytest.fixture(scope="session")
def plant_fmu(tmp_path_factory: pytest.TempPathFactory):
    """plant_fmu(name, **structural) -> Path of a built-in plant FMU (cached per session)."""
    build_dir = tmp_path_factory.mktemp("plant_fmus")
    cache: dict[tuple, Path] = {}

    def get(name: str, **structural: int) -> Path:
        key = (name, tuple(sorted(structural.items())))
        if key not in cache:
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(registry, "BUILD_DIR", build_dir)
                mp.setattr(registry, "_PROVIDERS", ("fmus.python_plant",))
                mp.setattr(registry, "_loaded", False)
                mp.setattr(registry, "_REGISTRY", {})
                cache[key] = registry.builtin_path(name, **structural)
        return cache[key]

    return get
