"""The master algorithm: one integer clock, zero-order hold, Gauss-Seidel or Jacobi.

:class:`Master` takes a :class:`~cosim.plan.Plan` (a description), instantiates its components
through :data:`KINDS` (every kind implements :class:`cosim.component.Component`), lays their
outputs out in one signal vector ``S`` (each component's outputs contiguous, FMUs write into
it directly) and runs the tick loop. Per tick ``k`` (time ``t = k * h``):

1. events at tick ``k`` are applied;
2. each component due at ``k`` (``k % period == 0``), in plan order, gathers its inputs from
   ``S`` (Gauss-Seidel) or from ``S`` as it was at the end of tick ``k - 1`` (Jacobi), with the
   connection's unit factor, gain and offset, then steps from ``t`` by ``period * h``;
3. the recorded signals due after the tick are copied into the recorder's chunk (row
   ``k + 1``, time ``(k + 1) * h``; row 0 holds the values after initialization); full chunks
   go to the recorder's sink (memory, or the run folder's log: :mod:`cosim.recorder`);
4. the signal vector is checked for NaN and inf (one dot product): a non-finite output stops
   the run naming the component, the variable and the time, unless that component has
   ``allow_nonfinite: true`` (its outputs are laid out after the checked ones);
5. a stop request (Ctrl-C, SIGTERM, a timeout: :mod:`cosim.interrupts`) is honoured at the
   start of the next tick, so an interrupt never lands inside a component.

A run stopped early keeps every row up to the last complete tick and is marked incomplete;
:class:`RunResult` carries where and why. An FMU that asks to stop
(:class:`~cosim.errors.Terminated`) ends the run complete, with the reason
``terminated by <component> at t = ...``: if it reached the end of its step, the tick is
finished (the components after it step) and recorded; if it stopped inside the step, the rows
end at the tick before.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .blocks import BlockComponent
from .component import Component
from .errors import ComponentError, ExocosimError, Terminated
from .fmu import FMUComponent
from .interrupts import Stop
from .mapped import MappedComponent
from .me import MEComponent
from .plan import ComponentPlan, Plan
from .recorder import Layout, MemorySink, Recorder, Sink, frame

log = logging.getLogger(__name__)

#: per-component time is measured on every TIME_EVERY-th tick (see Master.run)
TIME_EVERY = 8

def _isolated(cp: ComponentPlan) -> Component:
    from .isolate import IsolatedComponent

    return IsolatedComponent.from_plan(cp)


#: how each kind of component (ComponentPlan.kind) is instantiated from its description;
#: "isolated" runs any other kind in a child process (a component with ``isolate: true``)
KINDS: dict[str, Callable[[ComponentPlan], Component]] = {
    "fmu": FMUComponent.from_plan,
    "me": MEComponent.from_plan,
    "block": BlockComponent.from_plan,
    "mapped": MappedComponent.from_plan,   # any kind seen through a map (cosim/mapping.py)
    "isolated": _isolated,
}


class NonFiniteError(ExocosimError, ArithmeticError):
    """A component produced NaN or inf (the run stops unless the component allows it)."""


@dataclass
class RunResult:
    """Signals and the facts of one run. ``signals`` is read from the run folder on first use
    when the run streamed to one."""

    _signals: pd.DataFrame | None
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
    folder: Path | None = None
    #: why a complete run ended before its duration (an FMU asked to stop), else None
    reason: str | None = None

    @property
    def signals(self) -> pd.DataFrame:
        if self._signals is None:
            if self.folder is None:
                raise ValueError("this run recorded no signals in memory and has no folder")
            from .results import load

            self._signals = load(self.folder)
        return self._signals

    def attach(self, folder: Path) -> None:
        """The signals are in ``folder`` now (read on first use)."""
        self.folder = folder

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    @classmethod
    def stopped(cls, plan: Plan, ticks: int, error: str, kind: str | None,
                wall_s: float) -> RunResult:
        """The facts of a run ended from outside its tick loop (a hang)."""
        layout = Layout.of(plan)
        return cls(None, False, ticks * plan.h, error, kind, wall_s, ticks * plan.h,
                   {}, layout.units, layout.rates_hz)


class Master:
    """Runs a plan. Use as a context manager (or call :meth:`close`) to free the FMUs."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.components: dict[str, Component] = {}
        self._built = False

    # -- build -------------------------------------------------------------------------------
    def build(self, stop: Stop | None = None) -> None:
        """Instantiate, set start values, lay out buffers and initialize, in plan order.
        ``stop.where`` says which component is being instantiated (for the watchdog)."""
        plan = self.plan
        if self._built:
            raise RuntimeError("Master.build: already built; close() first to build again")
        stop = stop or Stop()
        stop.names, stop.h, stop.phase = list(plan.order), plan.h, "build"
        specs = plan.scenario.components
        try:
            for i, name in enumerate(plan.order):
                stop.where[0] = i
                cp = plan.components[name]
                isolated = getattr(specs[name], "isolate", False)
                self.components[name] = _instantiate(cp, "isolated" if isolated else cp.kind)
                if isolated:
                    stop.self_guarded.add(i)
            self._layout()
            for i, name in enumerate(plan.order):
                stop.where[0] = i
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
        allowed = {name for name, spec in plan.scenario.components.items()
                   if getattr(spec, "allow_nonfinite", False)}
        # checked outputs first: the NaN check reads S[:n_checked]
        for name in [c for c in plan.order if c not in allowed] + [
                c for c in plan.order if c in allowed]:
            for out in self.components[name].output_names:
                slots[(name, out)] = n
                n += 1
        self.n_checked = sum(len(self.components[c].output_names) for c in plan.order
                             if c not in allowed)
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
    def run(self, progress: bool | None = None, recorder: Sink | None = None,
            stop: Stop | None = None) -> RunResult:
        """Run the whole plan. Never raises for a failure inside the loop: the result says.

        ``recorder``: where full chunks of recorded rows go (default: memory, the result's
        ``signals``); ``stop``: the stop request that signal handlers and the watchdog set
        (:func:`cosim.interrupts.guard`)."""
        stop = stop or Stop()
        if not self._built:
            self.build(stop)
        plan = self.plan
        h, n = plan.h, plan.n_ticks
        stop.names, stop.h, stop.phase = list(plan.order), h, "run"
        memory = recorder is None
        sink = MemorySink() if memory else recorder
        rec = self.recorder = Recorder(Layout.of(plan), self.slots, plan.record, sink)
        rec.first(self.S)
        fast = rec.single()
        rec_idx, buf, chunk = fast if fast is not None else (None, None, 0)
        j = 1
        S = self.S
        s_take = S.take
        checked = S[:self.n_checked]
        dot, isfinite = checked.dot, math.isfinite
        jacobi = plan.algorithm == "jacobi"
        read = self.S_prev if jacobi else S
        if jacobi:
            self.S_prev[:] = S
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
        # a numpy scalar += costs ~1 us. The first step (tick 0: one-off costs such as
        # compiling or a solver's first Jacobian) is kept apart and counted once, not scaled
        busy = [0] * len(entries)
        first = [0] * len(entries)
        timed = [0] * len(entries)
        events = plan.events
        n_ev, ev_i = len(events), 0
        bar = _progress(progress, n, plan.scenario.name)
        error = kind = reason = None
        flag, where = stop.flag, stop.where
        k = done = 0
        perf = time.perf_counter_ns
        t_start = time.perf_counter()
        try:
            for k in range(n):
                if flag[0]:
                    stop.acknowledged = True
                    error, kind, done = stop.message(k * h), stop.kind, k
                    break
                where[1] = k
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
                    for period, gather, src, u, scale, offset, step, dt, i in entries:
                        if k % period:
                            continue
                        where[0] = i
                        if gather:
                            _gather(read, src, u, scale, offset)
                        step(t, dt)
                else:
                    for period, gather, src, u, scale, offset, step, dt, i in entries:
                        if k % period:
                            continue
                        where[0] = i
                        t0 = perf()
                        if gather:
                            _gather(read, src, u, scale, offset)
                        step(t, dt)
                        if timed[i]:
                            busy[i] += perf() - t0
                        else:
                            first[i] = perf() - t0
                        timed[i] += 1
                if jacobi:
                    read[:] = S
                if chunk:
                    s_take(rec_idx, out=buf[j])
                    j += 1
                    if j == chunk:
                        buf = rec.flush(0, j)
                        chunk = rec.limit[0]
                        j = 0
                else:
                    rec.tick(S, k + 1)
                if not isfinite(dot(checked)):
                    bad = self._nonfinite(k)
                    if bad is not None:
                        error, kind, done = bad, "NonFiniteError", k + 1
                        break
                if bar is not None and k % 1000 == 999:
                    bar.update(1000)
            else:
                done = n
        except KeyboardInterrupt:
            error, kind, done = f"interrupted by the user at t = {k * h:.6g} s", "interrupted", k
        except Terminated as exc:  # an FMU asked to stop: complete, up to where it got
            reason, done = str(exc), k
            if exc.step_complete and self._complete_tick(k, exc.component, entries, read):
                if chunk:  # the tick is whole: record its row as the loop would
                    s_take(rec_idx, out=buf[j])
                    if j + 1 == chunk:
                        rec.flush(0, j + 1)
                else:
                    rec.tick(S, k + 1)
                done = k + 1
        except ExocosimError as exc:  # FMUError, BlockError, an event's value refused, a write
            bad = self._nonfinite(k)
            error, kind, done = str(exc), getattr(exc, "kind", None) or type(exc).__name__, k
            if bad is not None:  # the real cause came first: say it first
                error, kind = f"{bad}; then {error}", "NonFiniteError"
        wall = time.perf_counter() - t_start
        if bar is not None:
            bar.close()
        try:
            rec.finish(done)
        except ExocosimError as exc:  # the last chunk could not be written
            if error is None:
                error, kind = str(exc), type(exc).__name__
        steps = [-(-done // e[0]) for e in entries]  # ceil: steps each component made
        busy_s = [(f + b * ((s - 1) / (c - 1) if c > 1 else 0.0)) * 1e-9
                  for f, b, s, c in zip(first, busy, steps, timed)]
        signals = frame(rec.layout, sink.arrays()) if memory else None
        res = self._result(signals, done, error, kind, wall, busy_s)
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

    def _nonfinite(self, k: int) -> str | None:
        """The first non-finite checked output in execution order after tick ``k``, named."""
        bad = np.flatnonzero(~np.isfinite(self.S[:self.n_checked]))
        if len(bad) == 0:
            return None
        names = {slot: key for key, slot in self.slots.items()}
        pos = {name: i for i, name in enumerate(self.plan.order)}
        comp, var = min((names[int(b)] for b in bad), key=lambda cv: pos[cv[0]])
        value = self.S[self.slots[(comp, var)]]
        period = self.plan.components[comp].period_ticks
        t_step = (k - k % period) * self.plan.h
        more = f" ({len(bad) - 1} more non-finite signal{'s' if len(bad) > 2 else ''})" if (
            len(bad) > 1) else ""
        return (f"non-finite output {comp}.{var} = {value} after the step of component "
                f"'{comp}' from t = {t_step:.6g} s{more}; the run stops so that it reaches no "
                f"other component (allow it with 'allow_nonfinite: true' on '{comp}')")

    def _result(self, signals: pd.DataFrame | None, ticks: int, error: str | None,
                kind: str | None, wall: float, busy: list[float]) -> RunResult:
        plan = self.plan
        layout = self.recorder.layout
        complete = error is None
        end = ticks * plan.h
        comp_time = {name: busy[i] for i, name in enumerate(plan.order)}
        backends = {name: c.backend for name, c in self.components.items()
                    if c.backend is not None}
        return RunResult(signals, complete, None if complete else end, error, kind, wall,
                         end, comp_time, layout.units, layout.rates_hz,
                         {"backends": backends})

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


def _instantiate(cp: ComponentPlan, kind: str) -> Component:
    """``KINDS[kind](cp)``, with a failure that is not ours named by component."""
    try:
        return KINDS[kind](cp)
    except ExocosimError:
        raise
    except Exception as exc:  # noqa: BLE001 - a binary that does not load, a bad archive
        if cp.fmu_info is not None:
            raise ComponentError(f"component '{cp.name}' (FMU {cp.fmu_info.path}) could not be "
                                 f"instantiated: {_binary_hint(cp.fmu_info.path, exc)}"
                                 ) from exc
        what = f"block {cp.block.block_class.__qualname__}" if cp.block is not None else kind
        raise ComponentError(f"component '{cp.name}' ({what}) could not be instantiated: "
                             f"{type(exc).__name__}: {exc}") from exc


def _binary_hint(fmu: Path, exc: Exception) -> str:
    """What is wrong with an FMU's binary, without the temporary folder it was unpacked to."""
    import re
    import zipfile

    import fmpy

    text = re.sub(r"\S*/(binaries/)", r"\1", str(exc))
    try:
        with zipfile.ZipFile(fmu) as z:
            platforms = sorted({n.split("/")[1] for n in z.namelist()
                                if n.startswith("binaries/") and n.count("/") >= 2
                                and not n.endswith("/")})
    except (OSError, zipfile.BadZipFile):
        platforms = []
    if fmpy.platform not in platforms:
        return (f"it has no binary for this platform ({fmpy.platform}); it has binaries for: "
                f"{', '.join(platforms) or 'none'} ({text})")
    if "shared library" in text:
        return f"its binary does not load: {text}"
    return f"{type(exc).__name__}: {text}"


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
