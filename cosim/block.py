"""The interface that Python blocks (controllers/, planners/) implement.

A block is declared first and computed later (Drake's LeafSystem split, without the C++
spelling). Blocks do not import the master: this module is the whole contract.

Declare (class level; ``exocosim validate`` reads only this)
-------------------------------------------------------------
* ``Params``: a pydantic model (subclass of :class:`BlockParams`, ``extra="forbid"``). A field
  that a scenario event may change during a run is marked tunable with :func:`tunable`
  (``k: float = tunable(1.0)``, i.e. ``Field(1.0, json_schema_extra={"tunable": True})``);
  every other field is fixed once the run starts, and ``exocosim validate`` refuses an event
  that sets it (``file:line [events[i].set.x]``). Checks of values that need no state belong
  in the Params' validators: they then run at validate, for the scenario's parameters and for
  every event's value.
* ``ports(cls, p)``: a classmethod that returns the block's ports for the validated parameters
  ``p`` as :class:`Input` and :class:`Output` records (name, size, unit, start,
  description). It must be cheap and free of side effects: no state, no large allocation, no
  compile (validate calls it and nothing else of the block).
* ``check(cls, p, period_s)``: optional classmethod; raise ``ValueError`` for parameters that
  do not fit the period (a Nyquist limit). Validate calls it too.
* ``period_s`` (class default 4 ms) and ``feedthrough``.

Compute (instance level; only a run does this)
----------------------------------------------
* ``setup()``: build the state (models, arrays, compiled kernels). The ports exist already;
  keep their handles here: ``self.u = self.inputs["u"]``.
* ``reset()``: initialise the state; runs before the first step. Draw random numbers only from
  ``self.rng``, which ``reset`` seeds from ``self.seed`` (the master derives it from the
  scenario seed).
* ``step(t)``: read ``port.v`` of inputs, write ``port.v`` of outputs (float64 arrays of the
  port's size). ``t = k * h`` from an integer tick, never accumulated. Never look a port up by
  string here, and do not keep ``port.v`` across calls: the master rebinds the arrays to its
  own buffers once, after setup. Outputs are held between steps (zero-order hold).
* ``retune()``: recompute what depends on tunable parameters after an event changed one
  (default: nothing). It may not resize anything: only tunable fields change.

A minimal block::

    class Gain(Block):
        class Params(BlockParams):
            n: int = 2
            k: float = tunable(1.0)

        @classmethod
        def ports(cls, p):
            return [Input("u", p.n, "rad"), Output("y", p.n, "rad")]

        def setup(self):
            self.u, self.y = self.inputs["u"], self.outputs["y"]

        def step(self, t):
            self.y.v[:] = self.p.k * self.u.v

Migrating a block that declares its ports in ``setup()``
--------------------------------------------------------
1. Move every ``self.x = self.declare_input("x", n, "rad", ...)`` (and ``declare_output``)
   out of ``setup()`` into ``ports(cls, p)`` as ``Input("x", n, "rad", ...)``
   (``Output(...)``), same arguments; sizes may depend on ``p`` only, never on state.
2. In ``setup()``, take the handles instead: ``self.x = self.inputs["x"]``
   (``self.outputs["y"]``).
3. Mark the Params fields that events may change with ``tunable(default)`` (same keyword
   arguments as ``Field``). Delete ``parameter_changed`` and any ``_STRUCTURAL`` tuple: the
   refusal now happens at validate. Move what the hook recomputed into ``retune()``.
4. Move value checks that need no state from ``setup()`` into Params validators (and
   period checks into ``check``), so that validate finds them.

A block in the old style fails loudly: a class without ``ports`` is refused at validate and
at construction, and ``declare_input`` / ``declare_output`` raise; both messages point here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

MIGRATION = ("declare the ports in a classmethod ports(cls, p) that returns Input(...) and "
             "Output(...) records (same arguments as declare_input/declare_output), and take "
             "the handles in setup() with self.x = self.inputs['x']; see 'Migrating a block' "
             "in cosim/block.py or 'Writing a block' in the README")


class OldStyleBlockError(TypeError):
    """A block written against the old interface (ports declared in ``setup()``)."""


def file_path(value: str, info: Any, what: str = "file", must_exist: bool = True) -> str:
    """For a Params field validator: a file named by a scenario, relative to the folder of the
    scenario file that sets it (an included file's own folder; the plan passes the folders as
    validation context), or of the top scenario (``--set``), or the current folder without a
    context; returned absolute. A missing file is a ``ValueError`` naming it."""
    from pathlib import Path

    path = Path(value).expanduser()
    context = getattr(info, "context", None) or {}
    base = context.get("field_dirs", {}).get(getattr(info, "field_name", None),
                                             context.get("base_dir"))
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    if must_exist and not path.is_file():
        raise ValueError(f"{what} file '{value}' not found (looked for {path})")
    return str(path.resolve()) if path.exists() else str(path)


def tunable(default: Any = ..., **field_kwargs: Any) -> Any:
    """A pydantic ``Field`` that scenario events may change during a run."""
    extra = dict(field_kwargs.pop("json_schema_extra", None) or {})
    extra["tunable"] = True
    return Field(default, json_schema_extra=extra, **field_kwargs)


class BlockParams(BaseModel):
    """Base of every block's parameter model: unknown names are errors, assignments validated.

    Fields are fixed during a run unless declared with :func:`tunable`.
    """

    model_config = ConfigDict(extra="forbid", validate_assignment=True,
                              arbitrary_types_allowed=True)

    @classmethod
    def tunable_fields(cls) -> tuple[str, ...]:
        """Names of the fields an event may change during a run."""
        return tuple(n for n, f in cls.model_fields.items()
                     if isinstance(f.json_schema_extra, dict)
                     and f.json_schema_extra.get("tunable"))


@dataclass(frozen=True)
class PortSpec:
    """A declared port: name, size (>= 1), unit (None: not declared), start, description."""

    name: str
    size: int = 1
    unit: str | None = None
    start: Any = 0.0
    description: str = ""
    causality = "input"

    def element_names(self) -> list[str]:
        """Scalar names as FMI 2 writes arrays: ``q`` for size 1, ``q[1]..q[n]`` otherwise."""
        if self.size == 1:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(1, self.size + 1)]

    def starts(self) -> np.ndarray:
        """The start value of each element (float64, size n)."""
        return np.broadcast_to(np.asarray(self.start, dtype=float), (self.size,)).copy()


class Input(PortSpec):
    """An input port of a block (see :class:`PortSpec`)."""


class Output(PortSpec):
    """An output port of a block (see :class:`PortSpec`)."""

    causality = "output"


class Port:
    """A port of a block instance. ``v`` holds the current value (float64, size n)."""

    __slots__ = ("spec", "name", "size", "unit", "start", "v")

    def __init__(self, spec: PortSpec):
        self.spec = spec
        self.name, self.size, self.unit = spec.name, int(spec.size), spec.unit
        self.start = spec.starts()
        self.v = self.start.copy()

    def element_names(self) -> list[str]:
        return self.spec.element_names()

    def rebind(self, view: np.ndarray) -> None:
        """Point ``v`` at ``view`` (a slice of the master's buffer), keeping the current value."""
        if view.shape != (self.size,):
            raise ValueError(f"port '{self.name}': view of shape {view.shape}, "
                             f"expected ({self.size},)")
        view[:] = self.v
        self.v = view

    def __repr__(self) -> str:
        return f"Port({self.name!r}, size={self.size}, unit={self.unit!r})"


class Block:
    """Base class of Python blocks (see the module docstring for the contract).

    Parameters
    ----------
    params:
        A ``Params`` instance (copied) or values for its fields (validated by pydantic; an
        unknown name or a wrong type raises ``pydantic.ValidationError``).
    seed:
        Seed of this block's random generator, ``self.rng`` (set in :meth:`reset`).
    period_s:
        Step period in seconds. Defaults to the class attribute ``period_s`` (4 ms = 250 Hz,
        the rate of the controllers and planners of both papers).
    """

    Params: type[BlockParams] = BlockParams
    period_s: float = 0.004
    #: True when an output depends on an input within the same step (a discrete block usually
    #: does). Used only to report algebraic loops; it changes no value.
    feedthrough: bool = True

    def __init__(self, params: BlockParams | Mapping[str, Any] | None = None, *,
                 seed: int | None = None, period_s: float | None = None):
        cls = type(self)
        self.p = (params.model_copy() if isinstance(params, cls.Params)
                  else cls.Params(**dict(params or {})))
        self.seed = seed
        self.period_s = float(period_s if period_s is not None else cls.period_s)
        cls.check(self.p, self.period_s)
        self.inputs: dict[str, Port] = {}
        self.outputs: dict[str, Port] = {}
        for spec in cls.declared_ports(self.p):
            (self.outputs if spec.causality == "output" else self.inputs)[spec.name] = Port(spec)
        self.rng = np.random.default_rng(seed)
        self.setup()

    # -- declaration (class level) -----------------------------------------------------------
    @classmethod
    def ports(cls, p: BlockParams) -> Sequence[PortSpec]:
        """The block's ports for parameters ``p``: :class:`Input` and :class:`Output` records."""
        raise OldStyleBlockError(f"{cls.__qualname__} has no ports(): {MIGRATION}")

    @classmethod
    def check(cls, p: BlockParams, period_s: float) -> None:
        """Raise ``ValueError`` if ``p`` does not fit the period (default: anything fits)."""

    @classmethod
    def declared_ports(cls, p: BlockParams) -> list[PortSpec]:
        """:meth:`ports`, checked: records of the right type, unique names, sizes >= 1."""
        specs = list(cls.ports(p))
        seen: set[str] = set()
        for s in specs:
            if not isinstance(s, PortSpec) or type(s) is PortSpec:
                raise TypeError(f"{cls.__qualname__}.ports() must return Input(...) and "
                                f"Output(...) records, found {s!r}")
            if s.name in seen:
                raise ValueError(f"{cls.__qualname__}: port '{s.name}' declared twice")
            if not isinstance(s.size, (int, np.integer)) or s.size < 1:
                raise ValueError(f"{cls.__qualname__}: port '{s.name}': size must be an "
                                 f"integer >= 1, found {s.size!r}")
            seen.add(s.name)
        return specs

    def declare_input(self, *args: Any, **kwargs: Any) -> Port:
        raise OldStyleBlockError(f"{type(self).__qualname__} calls declare_input: {MIGRATION}")

    def declare_output(self, *args: Any, **kwargs: Any) -> Port:
        raise OldStyleBlockError(f"{type(self).__qualname__} calls declare_output: {MIGRATION}")

    # -- computation -------------------------------------------------------------------------
    def setup(self) -> None:
        """Build the state and take the port handles (default: nothing)."""

    def reset(self) -> None:
        """Initialise state; called before the first step. Reseeds ``self.rng``."""
        self.rng = np.random.default_rng(self.seed)

    def step(self, t: float) -> None:
        """Read ``port.v`` of inputs, write ``port.v`` of outputs. ``t`` in seconds."""
        raise NotImplementedError(f"{type(self).__name__}.step is not implemented")

    def retune(self) -> None:
        """Recompute what depends on tunable parameters after an event (default: nothing)."""

    def set_parameter(self, name: str, value: Any) -> None:
        """Change a tunable parameter during a run (scenario events call this), then
        :meth:`retune`. The whole Params model is validated with the new value first; a value
        it refuses (``pydantic.ValidationError``) or a fixed parameter (``ValueError``) changes
        nothing."""
        params = type(self.p)
        if name not in params.model_fields:
            raise KeyError(f"{type(self).__name__} has no parameter '{name}'")
        if name not in params.tunable_fields():
            raise ValueError(f"{type(self).__name__}: parameter '{name}' is fixed during a run; "
                             f"tunable: {', '.join(params.tunable_fields()) or 'none'}")
        given = {k: getattr(self.p, k) for k in self.p.model_fields_set}
        self.p = params.model_validate({**given, name: value})
        self.retune()


def matrix(value: float | list | np.ndarray, n: int, name: str = "matrix") -> np.ndarray:
    """An n-by-n matrix from a scalar (times identity), a diagonal list, or a full nested list.

    Parameters such as ``K1 = 4 I`` of the papers are written ``K1: 4`` in YAML.
    """
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return float(a) * np.eye(n)
    if a.ndim == 1 and a.shape == (n,):
        return np.diag(a)
    if a.shape == (n, n):
        return a.copy()
    raise ValueError(f"{name}: expected a scalar, {n} diagonal values or a {n}x{n} matrix, "
                     f"found shape {a.shape}")
