"""A component run through a port map (cosim/mapping.py): contract ports outside, the FMU's
own variables inside, and inputs that sum.

:class:`MappedComponent` implements :class:`cosim.component.Component` around any other
component (``inner``). Per step it computes the inner inputs from the outer ones,
``inner.u = A @ u_all``, with ``A[i, o]`` the factor of outer input ``o`` on inner input ``i``
(several outer inputs on one inner input add), steps the inner component, and writes the
outer outputs ``y = B @ inner_y`` (``B[o, i]``: the factor of inner output ``i`` on outer
output ``o``). ``u_all`` holds the connected outer inputs first (the
master's ``u`` is a view of that prefix) and then the unconnected ones, which keep their
start values or what an event set. Every inner input that the map reaches is set each step.

Cost: two small matrix-vector products per step, and the master's gather into ``u`` (the
wrapper does not read the signal vector in place): about 6 us per mapped component and step
(benchmarks/bench_mapping.py), paid only by components with a map or summed inputs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .mapping import MappedPlan, PortMap


class MappedComponent:
    """``inner`` seen through ``pm``. Use :meth:`from_plan`; close with :meth:`close`."""

    def __init__(self, name: str, inner: Any, pm: PortMap):
        self.name = name
        self.inner = inner
        self.pm = pm
        self.output_names = pm.output_names
        self.input_names: list[str] = []
        self.y = np.zeros(len(self.output_names))
        self.u = np.zeros(0)
        pos = {n: i for i, n in enumerate(inner.output_names)}
        # y = B @ inner_y: one small product does the take and the factors at once (about
        # 1.3 us here, where np.take(..., out=) alone costs 2.5-4 us on arrays this small)
        self._B = np.zeros((len(self.output_names), len(inner.output_names)))
        for i, o in enumerate(self.output_names):
            inner_name, f = pm.outputs[o]
            self._B[i, pos[inner_name]] = f
        self._inner_y = np.zeros(len(inner.output_names))
        inner.bind_outputs(self._inner_y)
        self._u_all = np.zeros(0)
        self._A = np.zeros((0, 0))
        self._all: list[str] = []
        self._index: dict[str, int] = {}

    @classmethod
    def from_plan(cls, cp: MappedPlan) -> MappedComponent:
        from .master import KINDS  # the inner component is any kind the master knows

        inner = KINDS[cp.inner.kind](cp.inner)
        try:
            return cls(cp.name, inner, cp.portmap)
        except BaseException:
            inner.close()
            raise

    @property
    def backend(self) -> str | None:
        return self.inner.backend

    # -- wiring ------------------------------------------------------------------------------
    def connect_inputs(self, names: list[str]) -> list[str]:
        """``u`` holds exactly the connected outer inputs ``names``, in that order."""
        unknown = [n for n in names if n not in self.pm.inputs]
        if unknown:
            raise ValueError(f"component '{self.name}' has no input {', '.join(unknown)}")
        rest = [n for n in self.pm.inputs if n not in names]
        self._all = list(names) + rest
        inner_names = list(dict.fromkeys(self.pm.inputs[n][0] for n in self._all))
        order = self.inner.connect_inputs(inner_names)
        row = {n: i for i, n in enumerate(order)}
        self._A = np.zeros((len(order), len(self._all)))
        for j, outer in enumerate(self._all):
            inner, f = self.pm.inputs[outer]
            self._A[row[inner], j] += f
        starts = [self.pm.variables[n].start for n in self._all]
        self._u_all = np.array([0.0 if s is None else float(s) for s in starts])
        self._keep = ~self._A.any(axis=1)       # inner inputs beyond the map keep theirs
        self._kept = self.inner.u[self._keep].copy()
        self.u = self._u_all[:len(names)]
        self.input_names = list(names)
        self._index = {n: j for j, n in enumerate(self._all)}
        return list(names)

    def bind_outputs(self, view: np.ndarray) -> None:
        view[:] = self.y
        self.y = view

    def bind_inputs(self, view: np.ndarray) -> bool:
        """The map computes the inner inputs from its own buffer: no view."""
        return False

    def select_outputs(self, names: list[str]) -> None:
        """The inner component reads only the outputs behind ``names``."""
        need = {self.pm.outputs[o][0] for o in names}
        self.inner.select_outputs([n for n in self.inner.output_names if n in need])

    # -- values ------------------------------------------------------------------------------
    def _push(self) -> None:
        np.dot(self._A, self._u_all, out=self.inner.u)
        if self._keep.any():
            self.inner.u[self._keep] = self._kept

    def _pull(self) -> None:
        np.dot(self._B, self._inner_y, out=self.y)

    def set_value(self, name: str, value: Any) -> None:
        """An outer input (held from now on) or parameter (set inside through the map)."""
        if name in self._index:
            self._u_all[self._index[name]] = float(value)
            return
        inner, f = self.pm.parameters.get(name, (name, None))
        self.inner.set_value(inner, value if f is None else f * float(value))

    # -- the run -----------------------------------------------------------------------------
    def initialize(self) -> None:
        self._push()
        self.inner.initialize()
        self._pull()

    def stepper(self) -> Callable[[float, float], None]:
        inner_step = self.inner.stepper()
        A, u_all, inner_u = self._A, self._u_all, self.inner.u
        keep, kept = (self._keep, self._kept) if self._keep.any() else (None, None)
        B, iy, y, dot = self._B, self._inner_y, self.y, np.dot

        def step(t: float, dt: float) -> None:
            dot(A, u_all, out=inner_u)
            if keep is not None:
                inner_u[keep] = kept
            inner_step(t, dt)
            dot(B, iy, out=y)

        return step

    def step(self, t: float, dt: float) -> None:
        self.stepper()(t, dt)

    def close(self) -> None:
        self.inner.close()
