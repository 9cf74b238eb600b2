"""The master's adapter around a Python :class:`~cosim.block.Block`.

It gives a block the same face as :class:`~cosim.fmu.FMUComponent`: scalar input and output
names (``q[1]..q[n]``), variables with causality and unit, a contiguous input buffer ``u``
and an output buffer ``y`` that can be rebound to the master's signal vector, and
``initialize`` / ``step`` / ``close``. Blocks never see this module.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .block import Block
from .errors import BlockError, ScenarioError
from .fmu import Variable

#: packages whose classes a scenario may name with a plain dotted path
PROJECT_PACKAGES = ("controllers", "planners", "plant", "cosim", "fmus")


def resolve_block_class(spec: str, base_dir: Path | None = None) -> type[Block]:
    """``controllers.adaptive.AdaptiveController`` (this project) or ``module:Class`` /
    ``path/to/file.py:Class`` (a module the user names explicitly). Nothing else is imported.
    """
    if ":" in spec:
        module_name, _, cls_name = spec.rpartition(":")
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            if not path.exists():
                raise ScenarioError(f"block module file '{path}' not found")
            mod_key = f"exocosim_user_{abs(hash(str(path.resolve())))}"
            s = importlib.util.spec_from_file_location(mod_key, path)
            module = importlib.util.module_from_spec(s)
            sys.modules[mod_key] = module
            s.loader.exec_module(module)
        else:
            module = _import(module_name, spec)
    else:
        module_name, _, cls_name = spec.rpartition(".")
        if not module_name or module_name.split(".")[0] not in PROJECT_PACKAGES:
            raise ScenarioError(
                f"block '{spec}': a dotted path must point into this project's packages "
                f"({', '.join(PROJECT_PACKAGES)}); for your own module write 'module:Class' "
                "or 'file.py:Class'")
        module = _import(module_name, spec)
    cls = getattr(module, cls_name, None)
    if cls is None:
        import difflib

        names = [n for n, v in vars(module).items() if isinstance(v, type)
                 and issubclass(v, Block) and v is not Block]
        close = difflib.get_close_matches(cls_name, names, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else \
            f"; blocks there: {', '.join(names) or 'none'}"
        raise ScenarioError(f"module '{module.__name__}' has no class '{cls_name}'{hint}")
    if not (isinstance(cls, type) and issubclass(cls, Block)):
        raise ScenarioError(f"'{spec}' is not a subclass of cosim.block.Block")
    return cls


def _import(module_name: str, spec: str):  # noqa: ANN202 - returns a module
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise ScenarioError(f"block '{spec}': cannot import module '{module_name}' "
                            f"({exc})") from None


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
