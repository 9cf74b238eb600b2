"""Python blocks in the master: their description for the plan, and the component that runs one.

:func:`describe_block` turns a block class and its scenario parameters into what the plan
keeps (validated Params, the port records of ``ports(p)``, the variable table), without
constructing the block. :class:`BlockComponent` gives a constructed block the master's
:class:`~cosim.component.Component` face: scalar input and output names (``q[1]..q[n]``), a
contiguous input buffer ``u`` and an output buffer ``y`` bound to the master's signal vector.
Blocks never see this module.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .block import Block, BlockParams, Port, PortSpec
from .classpath import ClassPathError, resolve_class
from .errors import BlockError, ScenarioError
from .fmu_info import Variable

if TYPE_CHECKING:
    from .plan import ComponentPlan


def resolve_block_class(spec: str, base_dir: Path | None = None) -> type[Block]:
    """The block class of a scenario's ``block:`` (syntax: :mod:`cosim.classpath`)."""
    try:
        return resolve_class(spec, base=Block, base_dir=base_dir)
    except ClassPathError as exc:
        raise ScenarioError(str(exc)) from None


@dataclass(frozen=True)
class BlockDescription:
    """What the plan knows of a block without constructing it."""

    block_class: type[Block]
    params: BlockParams
    ports: tuple[PortSpec, ...]
    variables: dict[str, Variable]
    input_names: list[str]
    output_names: list[str]


def describe_block(cls: type[Block], params: BlockParams, period_s: float
                   ) -> BlockDescription:
    """Ports, variables and checks of ``cls`` with validated ``params``; raises what
    ``ports`` and ``check`` raise (OldStyleBlockError for a block without ``ports``)."""
    ports = tuple(cls.declared_ports(params))
    cls.check(params, period_s)
    variables: dict[str, Variable] = {}
    names: dict[str, list[str]] = {"input": [], "output": []}
    for spec in ports:
        deps = [] if spec.causality == "output" and not cls.feedthrough else None
        for n, start in zip(spec.element_names(), spec.starts()):
            variables[n] = Variable(n, -1, "Real", spec.causality, "discrete", None, spec.unit,
                                    float(start), spec.description, depends_on=deps)
            names[spec.causality].append(n)
    tunable = set(type(params).tunable_fields())
    for pname, field in type(params).model_fields.items():
        variables[pname] = Variable(pname, -1, "Parameter", "parameter",
                                    "tunable" if pname in tunable else "fixed", None, None,
                                    getattr(params, pname), field.description or "")
    return BlockDescription(cls, params, ports, variables, names["input"], names["output"])


class BlockComponent:
    """A block inside a run. All inputs are always read (unconnected ones hold their start)."""

    def __init__(self, name: str, block: Block):
        self.name = name
        self.block = block
        self.input_names = [n for p in block.inputs.values() for n in p.element_names()]
        self.output_names = [n for p in block.outputs.values() for n in p.element_names()]
        self._input_index = {n: i for i, n in enumerate(self.input_names)}
        self.u = np.zeros(len(self.input_names))
        self.y = np.zeros(len(self.output_names))
        self._bind(self.u, block.inputs)
        self._bind(self.y, block.outputs)

    @classmethod
    def from_plan(cls, cp: ComponentPlan) -> BlockComponent:
        """Construct the block of ``cp`` (this runs its ``setup``)."""
        bcls = cp.block.block_class
        try:
            block = bcls(cp.block.params, seed=cp.seed, period_s=cp.period_s)
        except Exception as exc:  # noqa: BLE001 - the block's own code; located here
            raise BlockError(f"block '{cp.name}' ({bcls.__name__}): setup failed: "
                             f"{type(exc).__name__}: {exc}") from exc
        return cls(cp.name, block)

    @property
    def backend(self) -> str | None:
        return getattr(self.block, "backend", None)

    @staticmethod
    def _bind(buf: np.ndarray, ports: dict[str, Port]) -> None:
        i = 0
        for port in ports.values():
            port.rebind(buf[i:i + port.size])
            i += port.size

    def connect_inputs(self, names: list[str]) -> list[str]:
        """Every input is in ``u`` (the unconnected ones keep their start there); ``names``
        must be inputs of this block."""
        unknown = [n for n in names if n not in self._input_index]
        if unknown:
            raise ValueError(f"block '{self.name}' has no input {', '.join(unknown)}")
        return list(self.input_names)

    def select_outputs(self, names: list[str]) -> None:
        """A block computes all its outputs in its step; nothing to select."""

    def bind_outputs(self, view: np.ndarray) -> None:
        view[:] = self.y
        self.y = view
        self._bind(view, self.block.outputs)

    def bind_inputs(self, view: np.ndarray) -> bool:
        """Blocks keep their own input buffer (a block may write into its inputs' arrays)."""
        return False

    def set_value(self, name: str, value: Any) -> None:
        if name in self._input_index:
            self.u[self._input_index[name]] = float(value)
            return
        try:
            self.block.set_parameter(name, value)
        except Exception as exc:  # noqa: BLE001 - validation or retune of the block
            raise BlockError(f"block '{self.name}': cannot set parameter '{name}' to "
                             f"{value!r}: {exc}") from exc

    def initialize(self) -> None:
        try:
            self.block.reset()
        except Exception as exc:  # noqa: BLE001 - the block's own code; located here
            raise BlockError(f"block '{self.name}' ({type(self.block).__name__}): reset "
                             f"failed: {exc}") from exc

    def stepper(self) -> Callable[[float, float], None]:
        return self.step

    def step(self, t: float, dt: float) -> None:
        try:
            self.block.step(t)
        except Exception as exc:
            raise BlockError(f"block '{self.name}' ({type(self.block).__name__}) failed at "
                             f"t = {t:.6g} s: {type(exc).__name__}: {exc}") from exc

    def close(self) -> None:
        """Nothing to free: the block is garbage collected with the run."""
