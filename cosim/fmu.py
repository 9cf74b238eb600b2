"""FMU instances in a run: any FMI 2.0 or 3.0 FMU, through fmpy's low-level API.

:class:`FMUInstance` is what every FMU kind shares: unzip, instantiate through the call table
of the FMU's version (:mod:`cosim.fmi2` / :mod:`cosim.fmi3`; no version branch here), start
values and parameters (structural ones in FMI 3 Configuration Mode, section 4.2.2), typed
values by name, the log, and the cleanup. :class:`FMUComponent` is a co-simulation FMU
(:class:`cosim.component.Component`): per step one batched set per input type, one
``DoStep`` and one batched get per output type, with preallocated value-reference and value
buffers (:mod:`cosim.fmu_io`); the float64 runs land straight in the master's signal vector.
The model-exchange kind is :class:`cosim.me.MEComponent`.

Every FMI call returns through :meth:`FMUInstance.check`, which raises
:class:`~cosim.errors.FMUError` with the function, the status, the time and the FMU's last log
lines (FMPy's single choke point). An FMU asking to stop (FMI 2 Discard with
``fmi2Terminated``, FMI 3 ``terminateSimulation``) raises :class:`~cosim.errors.Terminated`
instead, which ends the run complete. Any other Discard is an error: the master cannot retry
a step.

Call order follows FMI 2.0 section 4.2.4 (state machine of CS) and FMI 3.0 section 4.2
(Instantiated -> [ConfigurationMode] -> InitializationMode -> StepMode -> Terminated): start
values and parameters are set after instantiation and before ``ExitInitializationMode``;
tunable parameters may be set again in step mode (FMI 2.0 table 4.2.4, FMI 3.0 section 2.2.4).
FMI 3 arrays are set whole, so the unconnected elements of a connected array keep their values.
"""

from __future__ import annotations

import ctypes
import logging
import shutil
import tempfile
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import fmi2, fmi3
from .errors import FMUError, ScenarioError, Terminated
from .fmu_info import FMUInfo, Variable
from .fmu_io import TypedIO, raw_function

__all__ = ["FMUComponent", "FMUInfo", "FMUInstance", "Variable", "guard_pythonfmu_exit"]

log = logging.getLogger(__name__)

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

class FMUInstance:
    """One instance of an FMU in a run (the part every FMU kind shares). Use as a context
    manager or call :meth:`close`.

    The master fills :attr:`u` (connected inputs, in :attr:`input_names` order) before a step
    and reads :attr:`y` (outputs, in :attr:`output_names` order) after it; both may be rebound
    once to views of the master's signal vector (:meth:`bind_outputs`, :meth:`bind_inputs`).
    """

    #: "cs" or "me": the interface this kind instantiates
    interface = "cs"
    #: an FMU is its own implementation; nothing to choose
    backend = None

    def __init__(self, name: str, info: FMUInfo, *, logging_on: bool = False):
        self.name = name
        self.info = info
        self.calls: Any = fmi3 if info.fmi_version == "3.0" else fmi2
        self.log_lines: deque[str] = deque(maxlen=50)
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f"exocosim-{name}-"))
        self.fmu: Any = None
        self._instantiated = False
        self._initialized = False
        self._fatal = False
        from fmpy import extract

        self._unzipdir = extract(str(info.path), unzipdir=str(self._tmpdir))
        self._logging_on = logging_on
        #: pythonfmu 0.7 exports need the workarounds of DESIGN.md (Known pitfalls)
        self.pythonfmu = "pythonfmu" in info.generation_tool.lower()
        self.output_names = [v.name for v in info.signals("output")]
        self.y = np.zeros(len(self.output_names))
        self.u = np.zeros(0)
        self.input_names: list[str] = []
        self._in: TypedIO | None = None
        self._out: TypedIO | None = None

    @classmethod
    def from_plan(cls, cp: Any) -> FMUInstance:
        """Instantiate the FMU of a :class:`cosim.plan.ComponentPlan` and set its start values
        and parameters: structural parameters first, in Configuration Mode (FMI 3.0 section
        4.2.2), then the others (FMI 2.0 section 4.2.4: before initialization)."""
        comp = cls(cp.name, cp.fmu_info, logging_on=cp.logging)
        try:
            comp.instantiate()
            structural = {n: v for n, v in cp.start_values.items()
                          if comp.info.variables[n].causality == "structuralParameter"}
            if structural:
                comp.calls.enter_configuration(comp.call, comp.c)
                for var, value in structural.items():
                    comp.set_value(var, value)
                comp.calls.exit_configuration(comp.call, comp.c)
            for var, value in cp.start_values.items():
                if var not in structural:
                    comp.set_value(var, value)
        except BaseException:
            comp.close()
            raise
        return comp

    # -- lifecycle ---------------------------------------------------------------------------
    def instantiate(self) -> None:
        cls = self.calls.fmpy_class(self.interface)
        self.fmu = cls(guid=self.info.guid, unzipDirectory=self._unzipdir,
                       modelIdentifier=self.info.identifiers[self.interface],
                       instanceName=self.name)
        try:
            self._keep = self.calls.instantiate(self.fmu, self.interface, self._logging_on,
                                                self._record_log)
        except Exception as exc:  # fmpy raises a bare Exception when instantiate returns NULL
            raise FMUError(self.name, "Instantiate", 3, None,
                           self._last_log() or str(exc)) from exc
        self._instantiated = True
        if self.pythonfmu:
            guard_pythonfmu_exit(self.fmu.dll)
        self.c = ctypes.c_void_p(self.fmu.component)
        self.calls.setup(self.call, self.c)
        self._out = TypedIO(self, self.output_names, "get")
        self._out.bind(self.y)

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

    def call(self, fname: str, *args: Any) -> int:
        """Call the FMI function ``fname`` (fmpy's argtypes) and check its status."""
        status = self.fmu._functions[fname](*args)
        self.check(status, fname)
        return status

    def raw_call(self, fname: str, *args: Any) -> int:
        """Call ``fname`` without fmpy's argtypes (arguments already C values); checked."""
        status = raw_function(self.fmu.dll, fname)(*args)
        self.check(status, fname)
        return status

    def check(self, status: int, fname: str, time: float | None = None) -> None:
        if status >= 4:
            self._fatal = True
        if status > 1:  # Discard, Error, Fatal, Pending
            raise FMUError(self.name, fname, status, time, self._last_log())

    # -- buffers -----------------------------------------------------------------------------
    def connect_inputs(self, names: list[str]) -> list[str]:
        """Declare which inputs the master sets each step; returns the buffer order (float64
        inputs first, then one run per type). Every element of a touched FMI 3 array is
        included (an array is set whole)."""
        wanted: set[str] = set()
        arrays = {self.info.variables[n].array for n in names} - {None}
        wanted.update(n for n in names if self.info.variables[n].array is None)
        order = [v.name for v in self.info.signals("input")
                 if v.name in wanted or v.array in arrays]
        self.input_names = order
        self.u = np.array([_float(self.info.variables[n].start) for n in order], dtype=float)
        self._in = TypedIO(self, order, "set")
        self._in.bind(self.u)
        return order

    def select_outputs(self, names: list[str]) -> None:
        """Read only ``names`` of :attr:`output_names` from now on (the others keep their
        last values in ``y``): the master reads what is connected or recorded."""
        pos = {n: i for i, n in enumerate(self.output_names)}
        self._out = TypedIO(self, list(names), "get", [pos[n] for n in names])
        self._out.bind(self.y)

    def bind_outputs(self, view: np.ndarray) -> None:
        """Make the FMU write its outputs straight into ``view`` (a slice of the master's
        signal vector, C-contiguous float64)."""
        view[:] = self.y
        self._out.bind(view)
        self.y = view

    def bind_inputs(self, view: np.ndarray) -> bool:
        """Read the connected inputs straight from ``view`` (a contiguous slice of the master's
        signal vector). Returns True: an FMU always can."""
        self._in.bind(view)
        self.u = view
        return True

    # -- values outside the hot path ---------------------------------------------------------
    def set_value(self, name: str, value: Any) -> None:
        """Set one variable (parameter, start value, or an input) by name, with its type's
        call; an element of an FMI 3 array sets the whole array."""
        var = self.info.variables[name]
        if var.kind == "Clock":
            raise fmi3.refuse_clock(self.name, name)
        if var.array is None:
            return self._set(var.type, [var.vr], [value])
        elems = [v for v in self.info.variables.values() if v.array == var.array]
        values = (self._get(var.type, [var.vr], len(elems)) if self._instantiated
                  else [v.start for v in elems])
        values[var.index] = value
        self._set(var.type, [var.vr], values)

    def get_value(self, name: str) -> Any:
        """The current value of one variable, read with its type's call."""
        var = self.info.variables[name]
        if var.kind == "Clock":
            raise fmi3.refuse_clock(self.name, name)
        values = self._get(var.type, [var.vr], var.length)
        return values[var.index]

    def _set(self, type_: str, vrs: list[int], values: list[Any]) -> None:
        vr = (ctypes.c_uint32 * len(vrs))(*vrs)
        if type_ == "Binary":
            return fmi3.set_binary(self.raw_call, self.c, vr, [_binary(v) for v in values])
        call = self.calls.TYPES.get(type_)
        if call is None:
            raise ScenarioError(f"component '{self.name}': type {type_} cannot be set")
        buf = (call.ctype * len(values))(*[_c_value(type_, v) for v in values])
        self.call(call.set, *self.calls.io_args(self.c, vr, len(vrs), buf, len(values)))

    def _get(self, type_: str, vrs: list[int], n: int) -> list[Any]:
        vr = (ctypes.c_uint32 * len(vrs))(*vrs)
        if type_ == "Binary":
            return fmi3.get_binary(self.raw_call, self.c, vr, n)
        call = self.calls.TYPES[type_]
        buf = (call.ctype * n)()
        self.call(call.get, *self.calls.io_args(self.c, vr, len(vrs), buf, n))
        out = list(buf)
        if type_ == "String":
            out = [b.decode("utf-8", "replace") if b is not None else "" for b in out]
        elif type_ == "Boolean":
            out = [bool(b) for b in out]
        return out

    # -- the end -----------------------------------------------------------------------------
    def terminate(self) -> None:
        if self._initialized:
            self._initialized = False
            self.call(self.calls.TERMINATE, self.fmu.component)

    def close(self) -> None:
        """Terminate if needed, free the instance, unload the library, remove the unzip dir."""
        try:
            if self.fmu is not None and self._instantiated:
                try:
                    self.terminate()
                except FMUError as exc:
                    log.warning("%s: terminate failed while closing: %s", self.name, exc)
                if self.pythonfmu:
                    # free the instance but keep pythonfmu's library loaded: unloading it runs
                    # a destructor that touches the interpreter (seen as heap corruption at
                    # process exit). After a Fatal status pythonfmu 0.7 has already released
                    # its Python objects (cleanPyObject in handle_py_exception) and would
                    # release them again in its destructor: such an instance is left as is.
                    if self._fatal:
                        log.debug("%s: not freeing a pythonfmu instance after Fatal", self.name)
                    else:
                        self.fmu._functions[self.calls.FREE](self.fmu.component)
                else:
                    self.fmu.freeInstance()
                self._instantiated = False
        finally:
            self.fmu = None
            shutil.rmtree(self._tmpdir, ignore_errors=True)

    def __enter__(self) -> FMUInstance:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FMUComponent(FMUInstance):
    """A co-simulation FMU (:class:`cosim.component.Component`)."""

    interface = "cs"

    def instantiate(self) -> None:
        super().instantiate()
        self._do_step_raw = raw_function(self.fmu.dll, self.calls.DO_STEP)
        self._no_set_prior, self._flag_refs, self.step_flag_values = self.calls.step_flags()

    def raw_do_step(self, t: float, dt: float) -> int:
        """One DoStep from ``t`` by ``dt``; returns the status (for the call tables)."""
        return self._do_step_raw(self.c, ctypes.c_double(t), ctypes.c_double(dt),
                                 self._no_set_prior, *self._flag_refs)

    def initialize(self) -> None:
        """Enter and exit initialization mode, then read the initial outputs."""
        self.calls.enter_init(self.call, self.c)
        if self._in is not None and self.input_names:  # connected inputs, current (4.2.4)
            self._in.transfer(0.0)
        self.calls.exit_init(self.call, self.c)
        self._initialized = True
        self._out.transfer(0.0)

    def stepper(self) -> Callable[[float, float], None]:
        """A closure equal to :meth:`step` with every buffer and function bound as a local:
        the master's tick loop calls it. Make it after the buffers are bound. Without inputs
        or outputs of a type other than float64 it is the plain Real path."""
        if self._in is None:
            self.connect_inputs([])
        base = self._real_stepper()
        push, pull = self._in.typed_push(), self._out.typed_pull()
        if push is None and pull is None:
            return base

        def step(t: float, dt: float) -> None:
            if push is not None:
                push(t)
            try:
                base(t, dt)
            except Terminated as exc:  # outputs at the time reached
                if pull is not None:
                    pull(exc.time)
                raise
            if pull is not None:
                pull(t + dt)

        return step

    def _real_stepper(self) -> Callable[[float, float], None]:
        in_fn = self._in.float_run.fn if self._in.float_run else None
        out_fn = self._out.float_run.fn if self._out.float_run else None
        in_args, out_args = self._in.float_args, self._out.float_args
        do_step, c, flag, refs = self._do_step_raw, self.c, self._no_set_prior, self._flag_refs
        check, after = self.check, self.calls.after_step
        set_name = self._in.float_run.fname if self._in.float_run else ""
        get_name = self._out.float_run.fname if self._out.float_run else ""
        cdouble = ctypes.c_double
        cache: list = [None, None]
        tc = cdouble()  # reused: setting .value is cheaper than a new c_double per step
        flags = self.step_flag_values
        # FMI 3's DoStep reports terminateSimulation and earlyReturn in flags; FMI 2 has none
        # (two False stand-ins: one path for both versions)
        term, early = (flags[1], flags[2]) if flags is not None else (ctypes.c_bool(),) * 2
        comp = self

        def finish(s: int, t: float, dt: float) -> None:
            try:
                after(comp, s, t, dt)
            except Terminated:  # outputs at the time reached, even when stopping
                if out_args is not None:
                    out_fn(*out_args)
                raise

        def step(t: float, dt: float) -> None:
            if in_args is not None:
                s = in_fn(*in_args)
                if s > 1:
                    check(s, set_name, t)
            if dt != cache[0]:
                cache[0], cache[1] = dt, cdouble(dt)
            tc.value = t
            s = do_step(c, tc, cache[1], flag, *refs)
            if s > 1 or term.value or early.value:
                finish(s, t, dt)
            if out_args is not None:
                s = out_fn(*out_args)
                if s > 1:
                    check(s, get_name, t + dt)

        return step

    def step(self, t: float, dt: float) -> None:
        """Set the connected inputs from ``u``, advance from ``t`` by ``dt``, read ``y``.
        (Convenient outside the tick loop; the loop calls a :meth:`stepper` closure.)"""
        self.stepper()(t, dt)


def _float(start: Any) -> float:
    return 0.0 if start is None else float(start)


def _c_value(type_: str, value: Any) -> Any:
    if type_ == "String":
        return str(value).encode("utf-8")
    if type_ == "Boolean":
        return bool(value)
    if type_ in ("Real", "Float64", "Float32"):
        return float(value)
    return int(value)


def _binary(value: Any) -> bytes:
    if isinstance(value, (bytes, bytearray)):
        return bytes(value)
    text = str(value)
    return bytes.fromhex(text[2:] if text.startswith("0x") else text)
