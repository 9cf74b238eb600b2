"""The master algorithm: one integer clock, zero-order hold, Gauss-Seidel or Jacobi.

:class:`Master` takes a :class:`~cosim.plan.Plan` (a description), instantiates its components
through :data:`KINDS` (every kind implements :class:`cosim.component.Component`), lays their
outputs out in one signal vector ``S`` (each component's outputs contiguous, FMUs write into
it directly) and runs the tick loop. Per tick ``k`` (time ``t = k * h``):

1. events at tick ``k`` are applied;
2. each component due at ``k`` (``k % period == 0``), in plan order, gathers its inputs from
   ``S`` (Gauss-Seidel) or from ``S`` as it was at the end of tick ``k - 1`` (Jacobi), with the
   connection's unit factor, gain and offset, then steps from ``t`` by ``period * h``;
3. the recorded signals are copied into row ``k + 1`` of a preallocated array (time
   ``(k + 1) * h``). Row 0 holds the values after initialization.

A run stopped by Ctrl-C, or by an FMU or block error, keeps every row up to the last complete
tick and is marked incomplete; :class:`RunResult` carries where and why. An FMU that asks to
stop (:class:`~cosim.errors.Terminated`) ends the run complete, with the reason
``terminated by <component> at t = ...``: if it reached the end of its step, the tick is
finished (the components after it step) and recorded; if it stopped inside the step, the rows
end at the tick before.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .blocks import BlockComponent
from .component import Component
from .errors import ExocosimError, Terminated
from .fmu import FMUComponent
from .mapped import MappedComponent
from .me import MEComponent
from .plan import ComponentPlan, Plan

log = logging.getLogger(__name__)

#: per-component time is measured on every TIME_EVERY-th tick (see Master.run)
TIME_EVERY = 8

#: how each kind of component (ComponentPlan.kind) is instantiated from its description
KINDS: dict[str, Callable[[ComponentPlan], Component]] = {
    "fmu": FMUComponent.from_plan,
    "me": MEComponent.from_plan,
    "block": BlockComponent.from_plan,
    "mapped": MappedComponent.from_plan,   # any kind seen through a map (cosim/mapping.py)
}


@dataclass
class RunResult:
    """Signals and the facts of one run."""

    signals: pd.DataFrame
    complete: bool
    stopped_at: float | None
    error: str | None
    error_kind: str | None
    wall_time_s: float
    simulated_s: float
    component_time_s: dict[str, float]
    units: dict[str, str | None]
    rates_hz: dict[str, float]
    info: dict[str, Any] = field(default_factory=dict)
    #: why a complete run ended before its duration (an FMU asked to stop), else None
    reason: str | None = None

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


class Master:
    """Runs a plan. Use as a context manager (or call :meth:`close`) to free the FMUs."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.components: dict[str, Component] = {}
        self._built = False

    # -- build -------------------------------------------------------------------------------
    def build(self) -> None:
        """Instantiate, set start values, lay out buffers and initialize, in plan order."""
        plan = self.plan
        if self._built:
            raise RuntimeError("Master.build: already built; close() first to build again")
        try:
            for name in plan.order:
                cp = plan.components[name]
                self.components[name] = KINDS[cp.kind](cp)
            self._layout()
            for name in plan.order:
                self.S_prev[:] = self.S  # so Jacobi-bound inputs see what is known so far
                self._gather_one(name, self.S)
                self.components[name].initialize()
        except BaseException:
            self.close()
            raise
        self._built = True

    def _layout(self) -> None:
        plan = self.plan
        slots: dict[tuple[str, str], int] = {}
        n = 0
        for name in plan.order:
            for out in self.components[name].output_names:
                slots[(name, out)] = n
                n += 1
        driven = {(c.dst, c.dst_var): c for c in plan.connections}
        consts: list[float] = []
        #: (component, input) -> the slot of S that holds an unconnected input's value
        const_slots: dict[tuple[str, str], int] = {}
        gathers: dict[str, tuple[np.ndarray, np.ndarray | None, np.ndarray | None]] = {}
        for name in plan.order:
            comp = self.components[name]
            wanted = [c.dst_var for c in plan.connections if c.dst == name]
            order = comp.connect_inputs(wanted)
            src, scale, offset = [], [], []
            for var in order:
                con = driven.get((name, var))
                if con is None:
                    const_slots[(name, var)] = n + len(consts)
                    src.append(n + len(consts))
                    consts.append(float(comp.u[order.index(var)]))
                    scale.append(1.0)
                    offset.append(0.0)
                else:
                    src.append(slots[(con.src, con.src_var)])
                    scale.append(con.scale)
                    offset.append(con.offset)
            trivial = all(s == 1.0 for s in scale) and all(o == 0.0 for o in offset)
            gathers[name] = (np.array(src, dtype=np.intp),
                             None if trivial else np.array(scale),
                             None if trivial else np.array(offset))
        self.slots = slots
        self.const_slots = const_slots
        self.S = np.zeros(n + len(consts))
        self.S[n:] = consts
        self.S_prev = self.S.copy()
        self.n_signals = n
        used = {(c.src, c.src_var) for c in plan.connections} | {
            (c, v) for c, v, _ in plan.record}
        for name in plan.order:
            comp = self.components[name]
            comp.select_outputs([o for o in comp.output_names if (name, o) in used])
            a = slots[(name, comp.output_names[0])] if comp.output_names else 0
            comp.bind_outputs(self.S[a:a + len(comp.output_names)])
        self.gathers = gathers
        self._direct_inputs()

    def _direct_inputs(self) -> None:
        """Components whose inputs are an identity copy of consecutive signals are offered to
        read them in place (FMUs do; blocks keep their own buffer)."""
        jacobi = self.plan.algorithm == "jacobi"
        self.direct: set[str] = set()
        for name, (src, scale, _) in self.gathers.items():
            if scale is not None or len(src) == 0:
                continue
            if np.array_equal(src, np.arange(src[0], src[0] + len(src))):
                buf = self.S_prev if jacobi else self.S
                if self.components[name].bind_inputs(buf[src[0]:src[0] + len(src)]):
                    self.direct.add(name)

    def _gather_one(self, name: str, buf: np.ndarray) -> None:
        src, scale, offset = self.gathers[name]
        if len(src) and name not in self.direct:
            _gather(buf, src, self.components[name].u, scale, offset)

    # -- run ---------------------------------------------------------------------------------
    def run(self, progress: bool | None = None) -> RunResult:
        """Run the whole plan. Never raises for a failure inside the loop: the result says."""
        if not self._built:
            self.build()
        plan = self.plan
        h, n = plan.h, plan.n_ticks
        rec_idx = np.array([self.slots[(c, v)] for c, v, _ in plan.record], dtype=np.intp)
        rec = np.empty((n + 1, len(rec_idx)))
        np.take(self.S, rec_idx, out=rec[0])
        jacobi = plan.algorithm == "jacobi"
        read = self.S_prev if jacobi else self.S
        if jacobi:
            self.S_prev[:] = self.S
        entries = []
        for i, name in enumerate(plan.order):
            comp = self.components[name]
            period = plan.components[name].period_ticks
            src, scale, offset = self.gathers[name]
            gather = len(src) > 0 and name not in self.direct
            entries.append((period, gather, src, comp.u, scale, offset, comp.stepper(),
                            period * h, i))
        # time per component is sampled on every TIME_EVERY-th tick and scaled by the share of
        # steps timed (timing every step costs ~0.3 us per component and tick); lists, since
        # a numpy scalar += costs ~1 us
        busy = [0] * len(entries)
        timed = [0] * len(entries)
        events = plan.events
        n_ev, ev_i = len(events), 0
        bar = _progress(progress, n, plan.scenario.name)
        error = kind = reason = None
        k = 0
        perf = time.perf_counter_ns
        take = np.take
        t_start = time.perf_counter()
        try:
            for k in range(n):
                while ev_i < n_ev and events[ev_i].tick == k:
                    ev = events[ev_i]
                    self.components[ev.component].set_value(ev.variable, ev.value)
                    slot = self.const_slots.get((ev.component, ev.variable))
                    if slot is not None:    # an unconnected input: its value is gathered
                        self.S[slot] = self.S_prev[slot] = float(ev.value)
                    log.info("t = %g s: %s.%s = %r", k * h, ev.component, ev.variable, ev.value)
                    ev_i += 1
                t = k * h
                if k % TIME_EVERY:
                    for period, gather, src, u, scale, offset, step, dt, _ in entries:
                        if k % period:
                            continue
                        if gather:
                            _gather(read, src, u, scale, offset)
                        step(t, dt)
                else:
                    for period, gather, src, u, scale, offset, step, dt, i in entries:
                        if k % period:
                            continue
                        t0 = perf()
                        if gather:
                            _gather(read, src, u, scale, offset)
                        step(t, dt)
                        busy[i] += perf() - t0
                        timed[i] += 1
                if jacobi:
                    read[:] = self.S
                take(self.S, rec_idx, out=rec[k + 1])
                if bar is not None and k % 1000 == 999:
                    bar.update(1000)
            k = n
        except KeyboardInterrupt:
            error, kind = f"interrupted by the user at t = {k * h:.6g} s", "interrupted"
        except Terminated as exc:  # an FMU asked to stop: complete, up to where it got
            reason = str(exc)
            if exc.step_complete and self._complete_tick(k, exc.component, entries, read):
                take(self.S, rec_idx, out=rec[k + 1])
                k += 1
        except ExocosimError as exc:  # FMUError, BlockError, an event's value refused
            error, kind = str(exc), type(exc).__name__
        wall = time.perf_counter() - t_start
        if bar is not None:
            bar.close()
        complete = error is None
        rows = k + 1
        ticks = rows - 1
        steps = [-(-ticks // e[0]) for e in entries]  # ceil: steps each component made
        busy_s = [b * 1e-9 * (s / c if c else 0.0) for b, s, c in zip(busy, steps, timed)]
        res = self._result(rec[:rows], rows, complete, error, kind, wall, busy_s)
        if reason is not None:
            res.reason, res.stopped_at = reason, res.simulated_s
            log.info("%s", reason)
        return res

    def _complete_tick(self, k: int, stopped: str, entries: list, read: np.ndarray) -> bool:
        """Step the components after ``stopped`` that are due at tick ``k``, so that the tick
        in which ``stopped`` reached the end of its step and asked to stop is whole. False if
        one of them cannot finish it."""
        t = k * self.plan.h
        start = self.plan.order.index(stopped) + 1
        for period, gather, src, u, scale, offset, step, dt, _ in entries[start:]:
            if k % period:
                continue
            if gather:
                _gather(read, src, u, scale, offset)
            try:
                step(t, dt)
            except Terminated as exc:
                if not exc.step_complete:
                    return False
            except ExocosimError as exc:
                log.warning("finishing the last tick after %s stopped: %s", stopped, exc)
                return False
        return True

    def _result(self, data: np.ndarray, rows: int, complete: bool, error: str | None,
                kind: str | None, wall: float, busy: list[float]) -> RunResult:
        plan = self.plan
        names = [full for _, _, full in plan.record]
        t = np.arange(rows) * plan.h
        df = pd.DataFrame(data, index=pd.Index(t, name="t"), columns=names)
        typed = {c: d for c, d in plan.record_dtypes.items() if d != "float64"}
        if typed:  # Integer, Enumeration and Boolean signals keep their type
            df = df.astype(typed)
        units = {full: plan.components[c].variables[v].unit for c, v, full in plan.record}
        rates = {full: 1.0 / (plan.components[c].period_ticks * plan.h)
                 for c, _, full in plan.record}
        df.attrs["units"] = units
        df.attrs["rates_hz"] = rates
        comp_time = {name: busy[i] for i, name in enumerate(plan.order)}
        backends = {name: c.backend for name, c in self.components.items()
                    if c.backend is not None}
        return RunResult(df, complete, None if complete else float(t[-1]), error, kind, wall,
                         float(t[-1]), comp_time, units, rates, {"backends": backends})

    # -- cleanup -----------------------------------------------------------------------------
    def close(self) -> None:
        for name in reversed(list(self.components)):
            try:
                self.components[name].close()
            except ExocosimError as exc:
                log.warning("closing %s: %s", name, exc)
        self.components.clear()
        self._built = False

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _gather(buf: np.ndarray, src: np.ndarray, u: np.ndarray, scale: np.ndarray | None,
            offset: np.ndarray | None) -> None:
    """A component's inputs from the signal vector: u = buf[src] * scale + offset."""
    np.take(buf, src, out=u)
    if scale is not None:
        u *= scale
        u += offset


def _progress(enabled: bool | None, total: int, name: str) -> Any:
    import sys

    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="tick", unit_scale=True, leave=False)
