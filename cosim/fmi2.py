"""The FMI 2.0 call table: every FMI 2.0 function the adapter uses, and only those.

:mod:`cosim.fmi3` has the same names for FMI 3.0; :class:`cosim.fmu.FMUInstance` picks one
module by the FMU's version and never branches on the version itself (FMPy's ``fmi2.py`` /
``fmi3.py`` split). Section numbers are those of the FMI 2.0.4 standard.
"""

from __future__ import annotations

import ctypes
import logging
from collections.abc import Callable
from typing import Any

from .errors import Terminated
from .fmi_common import (  # noqa: F401 - the ME calls spelled alike are part of the table
    TypeCall,
    discrete_update,
    me_completed_step,
    me_enter_continuous,
    me_enter_event_mode,
)

log = logging.getLogger(__name__)

VERSION = "2.0"
#: the type read straight into the master's float64 signal vector
FLOAT64 = "Real"

#: one get/set pair per type (section 2.1.7); Enumerations are Integers, Booleans are ints
TYPES = {
    "Real": TypeCall("fmi2SetReal", "fmi2GetReal", ctypes.c_double),
    "Integer": TypeCall("fmi2SetInteger", "fmi2GetInteger", ctypes.c_int32),
    "Enumeration": TypeCall("fmi2SetInteger", "fmi2GetInteger", ctypes.c_int32),
    "Boolean": TypeCall("fmi2SetBoolean", "fmi2GetBoolean", ctypes.c_int32),
    "String": TypeCall("fmi2SetString", "fmi2GetString", ctypes.c_char_p),
}
DO_STEP = "fmi2DoStep"
TERMINATE = "fmi2Terminate"
FREE = "fmi2FreeInstance"
#: fmi2StatusKind (section 4.2.3)
_TERMINATED = 3
_LAST_SUCCESSFUL_TIME = 2


def io_args(c: Any, vr: Any, nvr: int, ptr: Any, n_values: int) -> tuple:
    """Arguments of a get/set call: FMI 2 has one value per value reference."""
    return (c, vr, ctypes.c_size_t(nvr), ptr)


def fmpy_class(interface: str) -> type:
    from fmpy.fmi2 import FMU2Model, FMU2Slave

    return FMU2Slave if interface == "cs" else FMU2Model


def instantiate(fmu: Any, interface: str, logging_on: bool,
                on_log: Callable[[int, bytes | None, bytes | None], None]) -> Any:
    """fmi2Instantiate with a logger; returns what must be kept alive."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    def logger(env, instance, status, category, message):  # noqa: ANN001
        on_log(status, category, message)

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(cb))  # formats the variadic message in C
    except Exception as exc:  # noqa: BLE001 - the proxy is optional; messages stay raw
        log.debug("fmpy logger proxy unavailable: %s", exc)
    fmu.instantiate(loggingOn=logging_on, callbacks=cb)
    return cb


def setup(call: Callable[..., int], c: Any) -> None:
    """After instantiation (section 4.2.4): no tolerance, start time 0, no stop time."""
    call("fmi2SetupExperiment", c, 0, 0.0, 0.0, 0, 0.0)


def enter_configuration(call: Callable[..., int], c: Any) -> None:
    """FMI 2 has no configuration mode (no structural parameters)."""


exit_configuration = enter_configuration


def enter_init(call: Callable[..., int], c: Any) -> None:
    call("fmi2EnterInitializationMode", c)


def exit_init(call: Callable[..., int], c: Any) -> None:
    call("fmi2ExitInitializationMode", c)


def step_flags() -> tuple[Any, tuple, Any]:
    """(noSetFMUStatePriorToCurrentPoint, the trailing output pointers of DoStep, the flag
    objects the stepper reads): FMI 2's DoStep has no output arguments."""
    return ctypes.c_int(1), (), None


def after_step(comp: Any, status: int, t: float, dt: float) -> None:
    """DoStep returned more than Warning: Discard with fmi2Terminated true is the FMU asking
    to stop (section 4.2.3); anything else is an error. pythonfmu 0.7 answers fmi2Terminated
    = true after every Discard (a ``do_step`` returning False, which is how its slaves report
    a failed step), so its Discard stays the error it means."""
    if status == 2 and not comp.pythonfmu:
        terminated, last = _termination(comp)
        if terminated:
            raise Terminated(comp.name, last if last is not None else t, t + dt)
    comp.check(status, DO_STEP, t)


def _termination(comp: Any) -> tuple[bool, float | None]:
    fns = comp.fmu._functions
    flag = ctypes.c_int(0)
    if fns["fmi2GetBooleanStatus"](comp.fmu.component, _TERMINATED, ctypes.byref(flag)) > 1:
        return False, None
    last = ctypes.c_double()
    s = fns["fmi2GetRealStatus"](comp.fmu.component, _LAST_SUCCESSFUL_TIME, ctypes.byref(last))
    return bool(flag.value), (last.value if s <= 1 else None)


# -- model exchange (section 3.2) ------------------------------------------------------------
def me_counts(fmu: Any, info: Any) -> tuple[int, int]:
    return info.n_states, info.n_event_indicators


def me_derivatives(fmu: Any) -> Callable[[Any, int], Any]:
    return fmu.getDerivatives


def me_update_discrete(fmu: Any) -> tuple[bool, bool, bool, float]:
    """One fmi2NewDiscreteStates: (again, terminate, next time event defined, its time)."""
    return discrete_update(fmu.newDiscreteStates())
