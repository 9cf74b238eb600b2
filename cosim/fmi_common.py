"""What the two FMI call tables (:mod:`cosim.fmi2`, :mod:`cosim.fmi3`) share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TypeCall:
    """The setter and getter of one FMI type and the C type of its values."""

    set: str
    get: str
    ctype: Any


# -- model exchange: the calls both versions spell alike (fmpy's Pythonic wrappers) ----------
def me_enter_event_mode(fmu: Any) -> None:
    fmu.enterEventMode()


def me_enter_continuous(fmu: Any) -> None:
    fmu.enterContinuousTimeMode()


def me_completed_step(fmu: Any) -> tuple[bool, bool]:
    """completedIntegratorStep: (enter event mode, terminate)."""
    enter, terminate = fmu.completedIntegratorStep()
    return bool(enter), bool(terminate)


def discrete_update(result: tuple) -> tuple[bool, bool, bool, float]:
    """fmi2NewDiscreteStates / fmi3UpdateDiscreteStates as fmpy returns them: (again,
    terminate, next time event defined, its time)."""
    again, terminate, _, _, defined, t_next = result
    return bool(again), bool(terminate), bool(defined), float(t_next)
