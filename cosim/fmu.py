"""FMU components: any FMI 2.0 or 3.0 co-simulation FMU, through fmpy's low-level API.

This is the only module that spells FMI (``valueReference``, ``doStep``). Layers, as in FMPy:
:class:`FMUInfo` reads the model description into plain records; :class:`FMUComponent`
instantiates, sets start values and parameters, initialises, and then steps with preallocated
value-reference and value buffers: one batched ``SetReal``/``SetFloat64`` of the connected
inputs, one ``DoStep`` and one batched ``GetReal``/``GetFloat64`` of all Real outputs per
step. Every FMI call returns through :meth:`FMUComponent._check`, which raises
:class:`~cosim.errors.FMUError` with the function, the status, the time and the FMU's last log
lines (FMPy's single choke point). Discard is an error here on purpose: the master cannot
retry a step.

Call order follows FMI 2.0 section 4.2.4 (state machine of CS) and FMI 3.0 section 4.2
(Instantiated -> InitializationMode -> StepMode -> Terminated): start values and parameters are
set after instantiation and before ``ExitInitializationMode``; tunable parameters may be set
again in step mode (FMI 2.0 table 4.2.4, FMI 3.0 section 2.2.4).

FMI 3 arrays of fixed dimensions are expanded into elements ``name[1]..name[n]``; the whole
array is set at once, so its unconnected elements keep their start values.
"""

from __future__ import annotations

import ctypes
import logging
import shutil
import tempfile
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FMUError, FMUFileError, ScenarioError

log = logging.getLogger(__name__)

_REAL_TYPES = ("Real", "Float64", "Float32")

#: pythonfmu libraries whose exit handler is registered (see guard_pythonfmu_exit)
_GUARDED: dict[int, Any] = {}


def guard_pythonfmu_exit(dll: Any) -> None:
    """Release pythonfmu's interpreter state while Python still runs, at interpreter exit.

    A pythonfmu 0.7 library releases a global ``shared_ptr`` in a library destructor that can
    run after the C++ static destructors have destroyed it; the double free aborts the process
    at exit ("corrupted double-linked list"), after all results are written. Calling its
    exported ``finalizePythonInterpreter`` from an ``atexit`` handler first makes the later
    release a no-op. Harmless for libraries without that symbol.
    """
    handle = getattr(dll, "_handle", None)
    if handle is None or handle in _GUARDED:
        return
    fn = getattr(dll, "finalizePythonInterpreter", None)
    if fn is None:
        return
    import atexit

    fn.restype, fn.argtypes = None, []
    _GUARDED[handle] = fn
    atexit.register(fn)
_INT_TYPES = ("Integer", "Int32", "Int64", "Int16", "Int8", "UInt32", "UInt64", "UInt16",
              "UInt8", "Enumeration")


@dataclass
class Variable:
    """One scalar (or one element of an FMI 3 array) of an FMU, as the master sees it."""

    name: str
    vr: int
    type: str  # Real, Integer, Boolean, String (FMI 3 types folded into these four)
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    start: Any
    description: str = ""
    #: position inside an FMI 3 array (0 for scalars) and the array's total length
    index: int = 0
    length: int = 1
    array: str | None = None
    #: names of inputs this output depends on directly (None: unknown = all inputs)
    depends_on: list[str] | None = None


@dataclass
class FMUInfo:
    """What the master needs of a model description, read once."""

    path: Path
    fmi_version: str
    model_name: str
    model_identifier: str
    guid: str
    description: str
    generation_tool: str
    variables: dict[str, Variable] = field(default_factory=dict)
    can_handle_variable_step: bool = True
    default_step: float | None = None
    #: SHA-256 of the .fmu file as it was read (for the run record)
    sha256: str = ""

    @classmethod
    def read(cls, path: str | Path) -> FMUInfo:
        import hashlib
        import zipfile

        from fmpy import read_model_description

        path = Path(path)
        if not path.is_file():
            raise FMUFileError(f"{path}: no such FMU file")
        try:
            md = read_model_description(str(path), validate=False)
        except (zipfile.BadZipFile, KeyError, OSError) as exc:
            raise FMUFileError(f"{path}: not an FMU (an FMU is a zip archive with a "
                                f"modelDescription.xml): {exc}") from None
        except Exception as exc:  # noqa: BLE001 - lxml and fmpy raise many kinds
            raise FMUFileError(f"{path}: cannot read its modelDescription.xml: "
                                f"{type(exc).__name__}: {exc}") from None
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if md.coSimulation is None:
            raise FMUFileError(f"{path}: the FMU has no co-simulation interface "
                                "(model exchange only); exocosim runs CS FMUs")
        fmi3 = md.fmiVersion.startswith("3")
        info = cls(
            path=path,
            fmi_version="3.0" if fmi3 else "2.0",
            model_name=md.modelName or "",
            model_identifier=md.coSimulation.modelIdentifier,
            guid=md.instantiationToken if fmi3 else md.guid,
            description=md.description or "",
            generation_tool=md.generationTool or "",
            can_handle_variable_step=bool(md.coSimulation.canHandleVariableCommunicationStepSize),
            default_step=(float(md.defaultExperiment.stepSize)
                          if md.defaultExperiment and md.defaultExperiment.stepSize else None),
            sha256=digest,
        )
        for mv in md.modelVariables:
            for var in _expand(mv, fmi3):
                info.variables[var.name] = var
        # direct feedthrough, FMI 2.0 section 2.2.8 / FMI 3.0 section 2.4.8
        for unknown in md.outputs:
            deps = unknown.dependencies
            names = None if deps is None else [d.name for d in deps]
            for var in info.variables.values():
                if var.vr == unknown.variable.valueReference and var.causality == "output":
                    var.depends_on = names
        return info

    def by_causality(self, causality: str, types: Iterable[str] = ("Real",)) -> list[Variable]:
        types = tuple(types)
        return [v for v in self.variables.values() if v.causality == causality
                and v.type in types]


def _fold_type(t: str) -> str:
    if t in _REAL_TYPES:
        return "Real"
    if t in _INT_TYPES:
        return "Integer"
    return t  # Boolean, String, Binary, Clock


def _expand(mv: Any, fmi3: bool) -> list[Variable]:
    unit = mv.unit or (mv.declaredType.unit if mv.declaredType is not None else None)
    base = dict(vr=mv.valueReference, type=_fold_type(mv.type), causality=mv.causality,
                variability=mv.variability, initial=mv.initial, unit=unit,
                description=mv.description or "")
    dims = getattr(mv, "dimensions", None) or []
    if not fmi3 or not dims:
        return [Variable(name=mv.name, start=_parse_start(mv.start, base["type"]), **base)]
    shape = [int(d.start) if d.start is not None else None for d in dims]
    if any(s is None for s in shape):
        log.warning("FMU variable %s has variable dimensions; it is not exposed", mv.name)
        return []
    n = int(np.prod(shape))
    starts = str(mv.start).split() if mv.start is not None else [None] * n
    if len(starts) == 1 and n > 1:
        starts = starts * n
    return [Variable(name=f"{mv.name}[{i + 1}]", start=_parse_start(starts[i], base["type"]),
                     index=i, length=n, array=mv.name, **base) for i in range(n)]


def _parse_start(start: Any, type_: str) -> Any:
    if start is None:
        return None
    if type_ == "Real":
        return float(start)
    if type_ == "Integer":
        return int(start)
    if type_ == "Boolean":
        return str(start).lower() in ("true", "1")
    return start


class FMUComponent:
    """One instance of an FMU in a run (:class:`cosim.component.Component`). Use as a context
    manager or call :meth:`close`.

    The master fills :attr:`u` (connected Real inputs, in :attr:`input_names` order) before
    :meth:`step` and reads :attr:`y` (Real outputs, in :attr:`output_names` order) after it;
    ``y`` may be rebound once to a view of the master's signal buffer (:meth:`bind_outputs`),
    so outputs land there with no copy.
    """

    #: an FMU is its own implementation; nothing to choose
    backend = None

    def __init__(self, name: str, info: FMUInfo, *, logging_on: bool = False):
        self.name = name
        self.info = info
        self.fmi3 = info.fmi_version == "3.0"
        self.log_lines: deque[str] = deque(maxlen=50)
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f"exocosim-{name}-"))
        self._fmu: Any = None
        self._instantiated = False
        self._initialized = False
        self._fatal = False
        from fmpy import extract

        self._unzipdir = extract(str(info.path), unzipdir=str(self._tmpdir))
        self._logging_on = logging_on
        self.output_vars = info.by_causality("output")
        self.output_names = [v.name for v in self.output_vars]
        self.input_vars_all = info.by_causality("input")
        self.y = np.zeros(len(self.output_vars))
        self.u = np.zeros(0)
        self.input_names: list[str] = []
        self._in_n = 0
        self._out_n = 0

    @classmethod
    def from_plan(cls, cp: Any) -> FMUComponent:
        """Instantiate the FMU of a :class:`cosim.plan.ComponentPlan` and set its start values
        and parameters (FMI 2.0 section 4.2.4: after instantiation, before initialization)."""
        comp = cls(cp.name, cp.fmu_info, logging_on=cp.logging)
        try:
            comp.instantiate()
            for var, value in cp.start_values.items():
                comp.set_value(var, value)
        except BaseException:
            comp.close()
            raise
        return comp

    # -- lifecycle ---------------------------------------------------------------------------
    def instantiate(self) -> None:
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        cls = FMU3Slave if self.fmi3 else FMU2Slave
        self._fmu = cls(guid=self.info.guid, unzipDirectory=self._unzipdir,
                        modelIdentifier=self.info.model_identifier, instanceName=self.name)
        try:
            if self.fmi3:
                self._log_cb = self._fmi3_logger()
                self._fmu.instantiate(loggingOn=self._logging_on, logMessage=self._log_cb)
            else:
                self._fmu.instantiate(loggingOn=self._logging_on, callbacks=self._fmi2_callbacks())
        except Exception as exc:  # fmpy raises a bare Exception when instantiate returns NULL
            raise FMUError(self.name, "Instantiate", 3, None,
                           self._last_log() or str(exc)) from exc
        self._instantiated = True
        if "pythonfmu" in self.info.generation_tool.lower():
            guard_pythonfmu_exit(self._fmu.dll)
        if not self.fmi3:
            self._call("fmi2SetupExperiment", self._fmu.component, 0, 0.0, 0.0, 0, 0.0)
        self._bind_raw()

    def _fmi2_callbacks(self) -> Any:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )


        def logger(env, instance, status, category, message):  # noqa: ANN001
            self._record_log(status, category, message)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))  # formats the variadic message in C
        except Exception as exc:  # noqa: BLE001 - the proxy is optional; messages stay raw
            log.debug("fmpy logger proxy unavailable: %s", exc)
        self._callbacks = cb  # keep alive
        return cb

    def _fmi3_logger(self) -> Any:
        def logger(env, status, category, message):  # noqa: ANN001
            self._record_log(status, category, message)

        return logger

    def _record_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        if status >= 4:
            self._fatal = True
        line = f"[{FMUError.STATUS_NAMES.get(status, status)}] {cat}: {text}"
        self.log_lines.append(line)
        (log.warning if status >= 1 else log.debug)("%s %s", self.name, line)

    def _last_log(self) -> str:
        return " | ".join(list(self.log_lines)[-5:])

    def _bind_raw(self) -> None:
        """The hot-path functions: fresh ctypes pointers into the FMU's library with no
        argtypes, called with arguments converted once (fmpy's argtype conversion costs about
        1.4 us per call). Status codes are checked by the caller, as in :meth:`_check`."""
        dll = self._fmu.dll
        names = (("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep") if self.fmi3
                 else ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"))
        fns = []
        for name in names:
            fn = dll[name]  # a new function object: fmpy's argtypes stay on its own
            fn.restype = ctypes.c_int
            fn.argtypes = None
            fns.append(fn)
        self._set_real, self._get_real, self._do_step_raw = fns
        self._set_name, self._get_name, self._step_name = names
        self._c = ctypes.c_void_p(self._fmu.component)
        if self.fmi3:
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last_ok = ctypes.c_double()
            self._no_set_prior = ctypes.c_bool(True)
            self._flag_refs = tuple(ctypes.byref(x) for x in self._flags) + (
                ctypes.byref(self._last_ok),)
        else:
            self._no_set_prior = ctypes.c_int(1)
            self._flag_refs = ()
        self._set_output_buffers()
        self._in_args = None

    def _io_args(self, vr: Any, nvr: int, ptr: Any, n: int) -> tuple:
        if self.fmi3:
            return (self._c, vr, ctypes.c_size_t(nvr), ptr, ctypes.c_size_t(n))
        return (self._c, vr, ctypes.c_size_t(nvr), ptr)

    def _call(self, fname: str, *args: Any) -> int:
        fn = self._fmu._functions[fname]
        status = fn(*args)
        self._check(status, fname)
        return status

    def _check(self, status: int, fname: str, time: float | None = None) -> None:
        if status >= 4:
            self._fatal = True
        if status > 1:  # Discard, Error, Fatal, Pending
            raise FMUError(self.name, fname, status, time, self._last_log())

    # -- buffers -----------------------------------------------------------------------------
    def _vr_array(self, names: list[str]) -> tuple[Any, int]:
        vrs: list[int] = []
        count = 0
        for n in names:
            v = self.info.variables[n]
            if v.index == 0:
                vrs.append(v.vr)
            count += 1
        arr = (ctypes.c_uint32 * len(vrs))(*vrs)
        return arr, count

    def _set_output_buffers(self) -> None:
        self._out_vr, self._out_n = self._vr_array(self.output_names)
        self._out_nvr = len(self._out_vr)
        self._out_ptr = self.y.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._out_args = (self._io_args(self._out_vr, self._out_nvr, self._out_ptr,
                                        self._out_n) if self._out_nvr else None)

    def bind_outputs(self, view: np.ndarray) -> None:
        """Make the FMU write its outputs straight into ``view`` (a slice of the master's
        signal vector, C-contiguous float64)."""
        if view.shape != self.y.shape or not view.flags.c_contiguous or view.dtype != np.float64:
            raise ValueError(f"{self.name}: output view must be contiguous float64 "
                             f"of shape {self.y.shape}")
        view[:] = self.y
        self.y = view
        self._out_ptr = view.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._out_args = (self._io_args(self._out_vr, self._out_nvr, self._out_ptr,
                                        self._out_n) if self._out_nvr else None)

    def bind_inputs(self, view: np.ndarray) -> bool:
        """Read the connected inputs straight from ``view`` (a contiguous slice of the master's
        signal vector), when the connections are an identity copy of consecutive signals.
        Returns True: an FMU always can."""
        if view.shape != self.u.shape or not view.flags.c_contiguous or view.dtype != np.float64:
            raise ValueError(f"{self.name}: input view must be contiguous float64 "
                             f"of shape {self.u.shape}")
        self.u = view
        self._in_ptr = view.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._in_args = self._io_args(self._in_vr, self._in_nvr, self._in_ptr, self._in_n)
        return True

    def connect_inputs(self, names: list[str]) -> list[str]:
        """Declare which Real inputs the master sets each step; returns the buffer order.

        For FMI 3 arrays every element of a touched array is included (an array is set whole).
        """
        chosen: list[str] = []
        seen_arrays: set[str] = set()
        for n in names:
            v = self.info.variables[n]
            if v.array is None:
                if n not in chosen:
                    chosen.append(n)
            elif v.array not in seen_arrays:
                seen_arrays.add(v.array)
                chosen.extend(x.name for x in self.input_vars_all if x.array == v.array)
        self.input_names = chosen
        self.u = np.array([self.info.variables[n].start or 0.0 for n in chosen], dtype=float)
        self._in_vr, self._in_n = self._vr_array(chosen)
        self._in_nvr = len(self._in_vr)
        self._in_ptr = self.u.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._in_args = (self._io_args(self._in_vr, self._in_nvr, self._in_ptr, self._in_n)
                         if self._in_nvr else None)
        return chosen

    # -- values outside the hot path ---------------------------------------------------------
    def set_value(self, name: str, value: Any) -> None:
        """Set one variable (parameter, start value, or an input) by name, typed."""
        var = self.info.variables[name]
        if var.array is not None:
            return self._set_array_element(var, value)
        vr = (ctypes.c_uint32 * 1)(var.vr)
        if var.type == "Real":
            self._set_typed("Float64" if self.fmi3 else "Real", vr, ctypes.c_double, float(value))
        elif var.type == "Integer":
            self._set_typed("Int32" if self.fmi3 else "Integer", vr, ctypes.c_int32, int(value))
        elif var.type == "Boolean":
            ctype = ctypes.c_bool if self.fmi3 else ctypes.c_int32
            self._set_typed("Boolean", vr, ctype, bool(value))
        elif var.type == "String":
            self._set_typed("String", vr, ctypes.c_char_p, str(value).encode("utf-8"))
        else:
            raise ScenarioError(f"component '{self.name}': variable '{name}' has type "
                                f"{var.type}, which exocosim cannot set")

    def _set_typed(self, fmi_type: str, vr: Any, ctype: Any, value: Any) -> None:
        prefix = "fmi3Set" if self.fmi3 else "fmi2Set"
        fname = prefix + fmi_type
        buf = (ctype * 1)(value)
        if self.fmi3:
            self._call(fname, self._fmu.component, vr, 1, buf, 1)
        else:
            self._call(fname, self._fmu.component, vr, 1, buf)

    def _set_array_element(self, var: Variable, value: Any) -> None:
        if var.type != "Real":
            raise ScenarioError(f"component '{self.name}': setting one element of the FMI 3 "
                                f"array '{var.array}' of type {var.type} is not supported")
        elems = [v for v in self.info.variables.values() if v.array == var.array]
        current = self.get_reals([v.name for v in elems]) if self._instantiated else None
        values = current if current is not None else np.array([v.start or 0.0 for v in elems])
        values[var.index] = float(value)
        vr = (ctypes.c_uint32 * 1)(var.vr)
        buf = (ctypes.c_double * len(elems))(*values)
        self._call("fmi3SetFloat64", self._fmu.component, vr, 1, buf, len(elems))

    def get_reals(self, names: list[str]) -> np.ndarray:
        vr, n = self._vr_array(names)
        buf = (ctypes.c_double * n)()
        if self.fmi3:
            self._call("fmi3GetFloat64", self._fmu.component, vr, len(vr), buf, n)
        else:
            self._call("fmi2GetReal", self._fmu.component, vr, len(vr), buf)
        return np.array(buf[:], dtype=float)

    # -- the run -----------------------------------------------------------------------------
    def initialize(self) -> None:
        """Enter and exit initialization mode, then read the initial outputs."""
        c = self._fmu.component
        if self.fmi3:
            self._call("fmi3EnterInitializationMode", c, 0, 0.0, 0.0, 0, 0.0)
        else:
            self._call("fmi2EnterInitializationMode", c)
        if self._in_args is not None:  # connected inputs, current values (FMI 2.0 4.2.4)
            self._push_inputs(0.0)
        if self.fmi3:
            self._call("fmi3ExitInitializationMode", c)
        else:
            self._call("fmi2ExitInitializationMode", c)
        self._initialized = True
        self._pull_outputs(0.0)

    def _push_inputs(self, t: float) -> None:
        s = self._set_real(*self._in_args)
        if s > 1:
            self._check(s, self._set_name, t)

    def _pull_outputs(self, t: float) -> None:
        if self._out_args is not None:
            s = self._get_real(*self._out_args)
            if s > 1:
                self._check(s, self._get_name, t)

    def stepper(self) -> Any:
        """A closure equal to :meth:`step` with every buffer and function bound as a local:
        the master's tick loop calls it. Make it after the buffers are bound."""
        set_real, do_step, get_real = self._set_real, self._do_step_raw, self._get_real
        in_args, out_args, c = self._in_args, self._out_args, self._c
        flag, flags, check = self._no_set_prior, self._flag_refs, self._check
        names = (self._set_name, self._step_name, self._get_name)
        cdouble = ctypes.c_double
        cache: list = [None, None]
        tc = cdouble()  # reused: setting .value is cheaper than a new c_double per step

        def step(t: float, dt: float) -> None:
            if in_args is not None:
                s = set_real(*in_args)
                if s > 1:
                    check(s, names[0], t)
            if dt != cache[0]:
                cache[0], cache[1] = dt, cdouble(dt)
            tc.value = t
            s = do_step(c, tc, cache[1], flag, *flags)
            if s > 1:
                check(s, names[1], t)
            if out_args is not None:
                s = get_real(*out_args)
                if s > 1:
                    check(s, names[2], t + dt)

        return step

    def step(self, t: float, dt: float) -> None:
        """Set the connected inputs from ``u``, advance from ``t`` by ``dt``, read ``y``.
        (Convenient outside the tick loop; the loop calls a :meth:`stepper` closure.)"""
        self.stepper()(t, dt)

    def terminate(self) -> None:
        if self._initialized:
            self._initialized = False
            self._call("fmi3Terminate" if self.fmi3 else "fmi2Terminate", self._fmu.component)

    def close(self) -> None:
        """Terminate if needed, free the instance, unload the library, remove the unzip dir."""
        try:
            if self._fmu is not None and self._instantiated:
                try:
                    self.terminate()
                except FMUError as exc:
                    log.warning("%s: terminate failed while closing: %s", self.name, exc)
                if "pythonfmu" in self.info.generation_tool.lower():
                    # free the instance but keep pythonfmu's library loaded: unloading it runs
                    # a destructor that touches the interpreter (seen as heap corruption at
                    # process exit). After a Fatal status pythonfmu 0.7 has already released
                    # its Python objects (cleanPyObject in handle_py_exception) and would
                    # release them again in its destructor: such an instance is left as is.
                    if self._fatal:
                        log.debug("%s: not freeing a pythonfmu instance after Fatal", self.name)
                    else:
                        free = "fmi3FreeInstance" if self.fmi3 else "fmi2FreeInstance"
                        self._fmu._functions[free](self._fmu.component)
                else:
                    self._fmu.freeInstance()
                self._instantiated = False
        finally:
            self._fmu = None
            shutil.rmtree(self._tmpdir, ignore_errors=True)

    def __enter__(self) -> FMUComponent:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
