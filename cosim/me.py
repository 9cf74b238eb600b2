"""Model-exchange FMUs as components: integrated by CVode (SUNDIALS, as shipped by fmpy) at
the component's period.

An :class:`MEComponent` is a :class:`cosim.component.Component` like a co-simulation FMU: per
step from ``t`` by ``dt`` its inputs (held over the step: zero-order hold, like every signal
of the master) are set, the continuous states are integrated to ``t + dt``, and the outputs
are read at ``t + dt`` (after any event there). Events follow FMI 2.0 section 3.2.3 and FMI
3.0 section 3.2: the integrator stops at a state event (a zero crossing of an event
indicator, located by CVode's root finding), at a time event (the ``nextEventTime`` the FMU
announced) and when ``completedIntegratorStep`` asks for one; the FMU then goes to Event Mode,
its discrete states are updated until they settle, and the integration restarts from the
event. A change of the inputs is a discontinuity too: the integrator restarts at ``t``.
An FMU that asks to stop (``terminateSimulation``) raises :class:`~cosim.errors.Terminated`
at the time it was reached.

The relative tolerance is the component's ``tolerance``, else the FMU's default experiment,
else 1e-6; the absolute tolerance of each state is the relative tolerance times the state's
nominal value (as fmpy's ``simulate_fmu`` does).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .errors import FMUError, Terminated
from .fmu import FMUInstance

#: relative tolerance when neither the scenario nor the FMU gives one
DEFAULT_TOLERANCE = 1e-6
#: event iterations (new discrete states) before an FMU is called stuck
MAX_EVENT_ITERATIONS = 1000
#: integrator restarts (events) within one period before an FMU is called chattering
MAX_EVENTS_PER_STEP = 10_000


class _HeldInputs:
    """fmpy's CVode solver asks its input object to apply the inputs at t; the inputs are
    held over a step and were set before it."""

    def apply(self, t: float, **_: Any) -> None:
        """Nothing to do: the inputs are constant over the step."""


class MEComponent(FMUInstance):
    """A model-exchange FMU integrated at the component's period."""

    interface = "me"

    @classmethod
    def from_plan(cls, cp: Any) -> MEComponent:
        comp = super().from_plan(cp)
        comp.tolerance = (cp.tolerance or cp.fmu_info.default_tolerance or DEFAULT_TOLERANCE)
        return comp

    tolerance = DEFAULT_TOLERANCE

    def _fmi(self, what: str, fn: Callable[..., Any], *args: Any, t: float | None = None
             ) -> Any:
        """fmpy's Pythonic ME calls raise their own exception: here it becomes an FMUError
        naming this component, the function and the time."""
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args)
        except FMICallException as exc:
            self.check(max(exc.status, 3), exc.function, t)
        except Exception as exc:  # fmpy raises bare Exceptions too
            raise FMUError(self.name, what, 3, t, self._last_log() or str(exc)) from exc

    def initialize(self) -> None:
        """Initialize, settle the events at t = 0 (after ExitInitializationMode an ME FMU is
        in Event Mode), enter Continuous-Time Mode and start the integrator."""
        if self._in is None:
            self.connect_inputs([])
        self.calls.enter_init(self.call, self.c)
        if self.input_names:
            self._in.transfer(0.0)
        self.calls.exit_init(self.call, self.c)
        self._initialized = True
        self._next_event: float | None = None
        if self._event_iteration(0.0, 0.0):
            raise FMUError(self.name, "initialization", 3, 0.0, "the FMU asked to terminate "
                           "during initialization")
        self._fmi("EnterContinuousTimeMode", self.calls.me_enter_continuous, self.fmu, t=0.0)
        self.nx, self.nz = self._fmi("GetNumberOf", self.calls.me_counts, self.fmu, self.info)
        self._solver = self._make_solver(0.0)
        self._u_last = self.u.copy()
        self._out.transfer(0.0)

    def _make_solver(self, t0: float) -> Any:
        from fmpy.sundials import CVodeSolver

        fmu = self.fmu
        return CVodeSolver(nx=self.nx, nz=self.nz, get_x=fmu.getContinuousStates,
                           set_x=fmu.setContinuousStates,
                           get_dx=self.calls.me_derivatives(fmu), get_z=fmu.getEventIndicators,
                           get_nominals=fmu.getNominalsOfContinuousStates,
                           set_time=fmu.setTime, input=_HeldInputs(), startTime=t0,
                           relativeTolerance=self.tolerance, maxNumSteps=100_000)

    def _event_iteration(self, t: float, target: float) -> bool:
        """Event Mode until the discrete states settle (FMI 2.0 section 3.2.2, FMI 3.0
        section 3.2.5). Returns True if the FMU asked to terminate."""
        for _ in range(MAX_EVENT_ITERATIONS):
            again, terminate, defined, t_next = self._fmi(
                "UpdateDiscreteStates", self.calls.me_update_discrete, self.fmu, t=t)
            if terminate:
                return True
            if not again:
                self._next_event = t_next if defined else None
                return False
        raise FMUError(self.name, "UpdateDiscreteStates", 3, t, "the discrete states did not "
                       f"settle in {MAX_EVENT_ITERATIONS} event iterations")

    def stepper(self) -> Callable[[float, float], None]:
        push_float = self._in.float_run.fn if self._in.float_run else None
        in_args = self._in.float_args
        push_typed = self._in.typed_push()
        out = self._out

        def step(t: float, dt: float) -> None:
            if in_args is not None:
                s = push_float(*in_args)
                if s > 1:
                    self.check(s, self._in.float_run.fname, t)
            if push_typed is not None:
                push_typed(t)
            if not np.array_equal(self.u, self._u_last):  # inputs jump: restart at t
                self._u_last[:] = self.u
                self._solver.reset(t)
            try:
                self._integrate(t, t + dt)
            finally:
                out.transfer(t + dt)

        return step

    def _integrate(self, t: float, target: float) -> None:
        eps = 1e-12 * max(1.0, abs(target))
        fmu, calls = self.fmu, self.calls
        for _ in range(MAX_EVENTS_PER_STEP):
            t_stop = target
            if self._next_event is not None and self._next_event < target - eps:
                t_stop = max(self._next_event, t)
            try:
                state_event, _, t = self._solver.step(t, t_stop)
            except RuntimeError as exc:
                raise FMUError(self.name, "CVode", 3, t, str(exc)) from None
            self._fmi("SetTime", fmu.setTime, t, t=t)
            step_event = False
            if self.info.needs_completed_integrator_step:
                step_event, terminate = self._fmi("CompletedIntegratorStep",
                                                  calls.me_completed_step, fmu, t=t)
                if terminate:
                    raise Terminated(self.name, t, target)
            time_event = self._next_event is not None and t >= self._next_event - eps
            if state_event or time_event or step_event:
                self._fmi("EnterEventMode", calls.me_enter_event_mode, fmu, t=t)
                if self._event_iteration(t, target):
                    raise Terminated(self.name, t, target)
                self._fmi("EnterContinuousTimeMode", calls.me_enter_continuous, fmu, t=t)
                self._solver.reset(t)
            if t >= target - eps:
                return
        raise FMUError(self.name, "CVode", 3, t, f"more than {MAX_EVENTS_PER_STEP} events in "
                       f"one step to t = {target:.6g} s (chattering?)")

    def step(self, t: float, dt: float) -> None:
        self.stepper()(t, dt)

    def close(self) -> None:
        self._solver = None  # CVode's memory is freed with the solver object
        super().close()
