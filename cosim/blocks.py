"""The master's adapter around a Python :class:`~cosim.block.Block`.

It gives a block the same face as :class:`~cosim.fmu.FMUComponent`: scalar input and output
names (``q[1]..q[n]``), variables with causality and unit, a contiguous input buffer ``u``
and an output buffer ``y`` that can be rebound to the master's signal vector, and
``initialize`` / ``step`` / ``close``. Blocks never see this module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .block import Block
from .classpath import ClassPathError, resolve_class
from .errors import BlockError, ScenarioError
from .fmu import Variable


def resolve_block_class(spec: str, base_dir: Path | None = None) -> type[Block]:
    """The block class of a scenario's ``block:`` (syntax: :mod:`cosim.classpath`)."""
    try:
        return resolve_class(spec, base=Block, base_dir=base_dir)
    except ClassPathError as exc:
        raise ScenarioError(str(exc)) from None


class BlockComponent:
    """A block inside a run. All inputs are always read (unconnected ones hold their start)."""

    kind = "block"

    def __init__(self, name: str, block: Block):
        self.name = name
        self.block = block
        self.variables: dict[str, Variable] = {}
        self.output_names: list[str] = []
        self.input_names: list[str] = []
        for port in block.inputs.values():
            for i, n in enumerate(port.element_names()):
                self.variables[n] = Variable(n, -1, "Real", "input", "discrete", None,
                                             port.unit, float(port.start[i]), port.description)
                self.input_names.append(n)
        for port in block.outputs.values():
            for i, n in enumerate(port.element_names()):
                self.variables[n] = Variable(n, -1, "Real", "output", "discrete", None,
                                             port.unit, float(port.start[i]), port.description)
                self.output_names.append(n)
        for pname, field in type(block.p).model_fields.items():
            self.variables[pname] = Variable(pname, -1, "Parameter", "parameter", "tunable",
                                             None, None, getattr(block.p, pname),
                                             field.description or "")
        if not block.feedthrough:
            for n in self.output_names:
                self.variables[n].depends_on = []
        self.u = np.zeros(len(self.input_names))
        self.y = np.zeros(len(self.output_names))
        self._bind(self.u, block.inputs)
        self._bind(self.y, block.outputs)

    @staticmethod
    def _bind(buf: np.ndarray, ports: dict) -> None:
        i = 0
        for port in ports.values():
            port.rebind(buf[i:i + port.size])
            i += port.size

    def connect_inputs(self, names: list[str]) -> list[str]:
        return list(self.input_names)

    def bind_outputs(self, view: np.ndarray) -> None:
        view[:] = self.y
        self.y = view
        self._bind(view, self.block.outputs)

    def set_value(self, name: str, value: Any) -> None:
        var = self.variables[name]
        if var.causality == "parameter":
            try:
                self.block.set_parameter(name, value)
            except Exception as exc:
                raise BlockError(f"block '{self.name}': cannot set parameter '{name}' to "
                                 f"{value!r}: {exc}") from exc
        elif var.causality == "input":
            idx = self.input_names.index(name)
            self.u[idx] = float(value)
        else:
            raise ScenarioError(f"block '{self.name}': '{name}' is an output; it cannot be set")

    def initialize(self) -> None:
        try:
            self.block.reset()
        except Exception as exc:
            raise BlockError(f"block '{self.name}' ({type(self.block).__name__}): reset "
                             f"failed: {exc}") from exc

    def stepper(self):  # noqa: ANN201 - same interface as FMUComponent.stepper
        return self.step

    def step(self, t: float, dt: float) -> None:
        try:
            self.block.step(t)
        except Exception as exc:
            raise BlockError(f"block '{self.name}' ({type(self.block).__name__}) failed at "
                             f"t = {t:.6g} s: {type(exc).__name__}: {exc}") from exc

    def close(self) -> None:
        pass
