"""The FMI 3.0 call table: the same names as :mod:`cosim.fmi2`, for FMI 3.0 (sections of the
FMI 3.0.1 standard).

FMI 3 has one get/set pair per type (section 2.2.6.2); using another type's call is an error
in a conforming FMU, so each type has its own entry. Arrays are set and read whole: one value
reference, ``n`` values.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

from .errors import FMUError, ScenarioError, Terminated
from .fmi_common import (  # noqa: F401 - the ME calls spelled alike are part of the table
    TypeCall,
    discrete_update,
    me_completed_step,
    me_enter_continuous,
    me_enter_event_mode,
)

VERSION = "3.0"
FLOAT64 = "Float64"

TYPES = {
    "Float64": TypeCall("fmi3SetFloat64", "fmi3GetFloat64", ctypes.c_double),
    "Float32": TypeCall("fmi3SetFloat32", "fmi3GetFloat32", ctypes.c_float),
    "Int8": TypeCall("fmi3SetInt8", "fmi3GetInt8", ctypes.c_int8),
    "UInt8": TypeCall("fmi3SetUInt8", "fmi3GetUInt8", ctypes.c_uint8),
    "Int16": TypeCall("fmi3SetInt16", "fmi3GetInt16", ctypes.c_int16),
    "UInt16": TypeCall("fmi3SetUInt16", "fmi3GetUInt16", ctypes.c_uint16),
    "Int32": TypeCall("fmi3SetInt32", "fmi3GetInt32", ctypes.c_int32),
    "UInt32": TypeCall("fmi3SetUInt32", "fmi3GetUInt32", ctypes.c_uint32),
    "Int64": TypeCall("fmi3SetInt64", "fmi3GetInt64", ctypes.c_int64),
    "UInt64": TypeCall("fmi3SetUInt64", "fmi3GetUInt64", ctypes.c_uint64),
    # an Enumeration is set and read as Int64 (section 2.4.7.5)
    "Enumeration": TypeCall("fmi3SetInt64", "fmi3GetInt64", ctypes.c_int64),
    "Boolean": TypeCall("fmi3SetBoolean", "fmi3GetBoolean", ctypes.c_bool),
    "String": TypeCall("fmi3SetString", "fmi3GetString", ctypes.c_char_p),
    "Binary": TypeCall("fmi3SetBinary", "fmi3GetBinary", ctypes.c_void_p),
}
DO_STEP = "fmi3DoStep"
TERMINATE = "fmi3Terminate"
FREE = "fmi3FreeInstance"
#: early returns accepted within one communication step before the FMU is called stuck
MAX_EARLY_RETURNS = 10_000


def io_args(c: Any, vr: Any, nvr: int, ptr: Any, n_values: int) -> tuple:
    return (c, vr, ctypes.c_size_t(nvr), ptr, ctypes.c_size_t(n_values))


def fmpy_class(interface: str) -> type:
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    return FMU3Slave if interface == "cs" else FMU3Model


def instantiate(fmu: Any, interface: str, logging_on: bool,
                on_log: Callable[[int, bytes | None, bytes | None], None]) -> Any:
    """fmi3InstantiateCoSimulation (no event mode; early return allowed, so an FMU that stops
    inside a step says exactly where) or fmi3InstantiateModelExchange."""
    def logger(env, status, category, message):  # noqa: ANN001
        on_log(status, category, message)

    if interface == "cs":
        fmu.instantiate(loggingOn=logging_on, eventModeUsed=False, earlyReturnAllowed=True,
                        logMessage=logger)
    else:
        fmu.instantiate(loggingOn=logging_on, logMessage=logger)
    return logger


def setup(call: Callable[..., int], c: Any) -> None:
    """FMI 3 passes the experiment to EnterInitializationMode."""


def enter_configuration(call: Callable[..., int], c: Any) -> None:
    """Structural parameters are set in Configuration Mode (section 4.2.2 / 3.2.2)."""
    call("fmi3EnterConfigurationMode", c)


def exit_configuration(call: Callable[..., int], c: Any) -> None:
    call("fmi3ExitConfigurationMode", c)


def enter_init(call: Callable[..., int], c: Any) -> None:
    call("fmi3EnterInitializationMode", c, 0, 0.0, 0.0, 0, 0.0)


def exit_init(call: Callable[..., int], c: Any) -> None:
    call("fmi3ExitInitializationMode", c)


def step_flags() -> tuple[Any, tuple, Any]:
    """noSetFMUStatePriorToCurrentPoint, the pointers eventHandlingNeeded,
    terminateSimulation, earlyReturn, lastSuccessfulTime, and those flag objects."""
    flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
    return ctypes.c_bool(True), tuple(ctypes.byref(x) for x in flags), flags


def after_step(comp: Any, status: int, t: float, dt: float) -> None:
    """After a DoStep that returned more than Warning, or set terminateSimulation or
    earlyReturn (section 4.2.1): stop at the time the FMU reached, or finish the step."""
    _, term, early, last = comp.step_flag_values
    target = t + dt
    for _ in range(MAX_EARLY_RETURNS):
        if term.value:
            raise Terminated(comp.name, last.value if early.value else target, target)
        if status > 1:
            comp.check(status, DO_STEP, t)
        if not early.value or last.value >= target - 1e-12 * max(1.0, abs(target)):
            return
        # returned early without stopping: go on from where it got (section 4.2.1)
        t = last.value
        status = comp.raw_do_step(t, target - t)
    raise FMUError(comp.name, DO_STEP, 3, t, f"returned early {MAX_EARLY_RETURNS} times in "
                   f"one communication step to t = {target:.6g} s")


def set_binary(call: Callable[..., int], c: Any, vr: Any, values: list[bytes]) -> None:
    n = len(values)
    sizes = (ctypes.c_size_t * n)(*[len(v) for v in values])
    bufs = [ctypes.create_string_buffer(v, len(v)) for v in values]
    ptrs = (ctypes.c_void_p * n)(*[ctypes.cast(b, ctypes.c_void_p) for b in bufs])
    call("fmi3SetBinary", c, vr, ctypes.c_size_t(len(vr)), sizes, ptrs, ctypes.c_size_t(n))


def get_binary(call: Callable[..., int], c: Any, vr: Any, n: int) -> list[bytes]:
    sizes = (ctypes.c_size_t * n)()
    ptrs = (ctypes.c_void_p * n)()
    call("fmi3GetBinary", c, vr, ctypes.c_size_t(len(vr)), sizes, ptrs, ctypes.c_size_t(n))
    return [ctypes.string_at(ptrs[i], sizes[i]) if sizes[i] else b"" for i in range(n)]


def refuse_clock(component: str, name: str) -> ScenarioError:
    return ScenarioError(f"component '{component}': '{name}' is a Clock; clocks need FMI 3 "
                         "event mode, which exocosim does not use (not connected, recorded or "
                         "set)")


# -- model exchange (section 3.2) ------------------------------------------------------------
def me_counts(fmu: Any, info: Any) -> tuple[int, int]:
    return int(fmu.getNumberOfContinuousStates()), int(fmu.getNumberOfEventIndicators())


def me_derivatives(fmu: Any) -> Callable[[Any, int], Any]:
    return fmu.getContinuousStateDerivatives


def me_update_discrete(fmu: Any) -> tuple[bool, bool, bool, float]:
    """One fmi3UpdateDiscreteStates: (again, terminate, next time event defined, its time)."""
    return discrete_update(fmu.updateDiscreteStates())
