"""The contract between the master and every kind of component.

:class:`Component` is what :class:`cosim.master.Master` calls, and all it calls: co-simulation
FMUs (:class:`cosim.fmu.FMUComponent`), model-exchange FMUs integrated at the component's
period (:class:`cosim.me.MEComponent`), Python blocks (:class:`cosim.blocks.BlockComponent`),
any of these seen through a port map (:class:`cosim.mapped.MappedComponent`: contract ports
onto an FMU's names, summed inputs), and the kinds to come (a component isolated in a child
process). A new kind implements this protocol and a ``from_plan(cp)`` constructor, and adds
that constructor to :data:`cosim.master.KINDS` under its ``ComponentPlan.kind``.

Life of a component in a run, in this order:

1. ``from_plan(cp)``: instantiate from the plan's description (an FMU is instantiated and gets
   its start values; a block is constructed, which runs its ``setup``). Failures raise an
   :class:`~cosim.errors.ExocosimError` naming the component.
2. ``connect_inputs(names)``: the master says which inputs connections drive; the component
   returns the order of its input buffer ``u``, which may hold more than asked (every element
   of an FMI 3 array; every input of a block, the unconnected ones holding their start
   values). Called once.
3. ``select_outputs(names)``: the outputs that are connected or recorded, the only ones the
   master reads (an FMU reads only these; a block computes all anyway). Then
   ``bind_outputs(view)``: from now on the component writes its outputs into ``view`` (its
   slice of the master's signal vector, contiguous float64, in ``output_names`` order).
4. ``bind_inputs(view)``: offered when the inputs are an identity copy of consecutive signals;
   returns True if the component reads ``view`` in place from now on (no gather), False to keep
   its own ``u`` (the master then copies into ``u`` before each step).
5. ``initialize()``: leave initialization (the inputs in ``u`` are current), outputs valid.
6. ``stepper()`` once, then ``step(t, dt)`` per due tick: advance from ``t`` by ``dt`` (both in
   seconds, ``t = k * h``), inputs from ``u`` (or the bound view), outputs into ``y``. A failure
   raises an ExocosimError (FMUError, BlockError) with the component and the time; the master
   keeps every complete tick. A component that asks to stop raises
   :class:`~cosim.errors.Terminated` with the time it reached (its outputs are those there):
   the run ends complete.
7. ``set_value(name, value)`` between ticks: an event sets an input or a tunable parameter
   (the plan has checked the name, the variability and the value).
8. ``close()``: free everything; safe to call twice and after a failure.

``backend`` names the implementation that ran (``"numba"``, ``"numpy"`` for blocks with compiled
steps, None otherwise); the run record keeps it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Component(Protocol):
    name: str
    #: scalar output names (``q[1]``, ``q[2]``), the order of ``y``
    output_names: list[str]
    #: the order of ``u`` after :meth:`connect_inputs`
    input_names: list[str]
    u: np.ndarray
    y: np.ndarray

    @property
    def backend(self) -> str | None: ...

    def connect_inputs(self, names: list[str]) -> list[str]: ...

    def select_outputs(self, names: list[str]) -> None: ...

    def bind_outputs(self, view: np.ndarray) -> None: ...

    def bind_inputs(self, view: np.ndarray) -> bool: ...

    def initialize(self) -> None: ...

    def stepper(self) -> Callable[[float, float], None]: ...

    def set_value(self, name: str, value: Any) -> None: ...

    def close(self) -> None: ...
