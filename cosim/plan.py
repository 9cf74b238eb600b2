"""Build once, then run: resolve a scenario into a frozen plan that only describes.

:func:`build_plan` resolves every name, size, unit, rate, tunability and the execution order,
and collects every problem (with file, line and field) before anything is instantiated. It
reads FMU model descriptions and block classes (their validated ``Params`` and ``ports(p)``);
it instantiates no FMU, constructs no block (no ``setup``, no allocation, no compile).
:meth:`cosim.master.Master.build` instantiates; the tick loop only moves numbers along what
the plan fixed. The same plan can be built and run any number of times.

Timing rules (also in the README, "One clock"):

* A component's period is an integer number of base ticks; FMUs default to one tick, blocks
  to their class ``period_s``. Outputs are held between a component's steps (zero-order hold).
* Gauss-Seidel (default): within tick k, components run in :attr:`Plan.order`; each reads the
  newest values, so a connection from an earlier component has a delay of 0 ticks, one from a
  later component (a cycle's back edge) 1 tick. Jacobi: every component reads the values of
  the end of the previous tick; every connection has a delay of 1 tick.
* The order follows the data flow (topological); a cycle is broken at the component declared
  first in the scenario among those still waiting, so the edges into it from the cycle are the
  delayed ones. ``master.order`` fixes the order explicitly.
* A loop of direct feedthrough (FMI ModelStructure dependencies; blocks with
  ``feedthrough = True``) is reported with its variables; the master breaks it as above.
"""

from __future__ import annotations

import difflib
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from . import signal_types, units
from .block import OldStyleBlockError
from .blocks import BlockDescription, describe_block, resolve_block_class
from .errors import ExocosimError, Problem, ScenarioError
from .fmu_info import FMUInfo, Variable
from .graph import ELEMENT as _ELEM
from .graph import loop_summary, strongly_connected
from .scenario import Located, Scenario, pydantic_errors

#: relative tolerance when checking that a period or event time lies on the tick grid
GRID_TOL = 1e-9
#: an event value that was refused (a problem is recorded)
_REFUSED = object()


@dataclass(frozen=True)
class ComponentPlan:
    """One component as described: what :data:`cosim.master.KINDS` instantiates from."""

    name: str
    kind: str  # "fmu" (co-simulation) | "me" (model exchange) | "block": cosim.master.KINDS
    index: int  # declaration order
    period_ticks: int
    period_s: float
    seed: int
    #: every scalar variable (inputs, outputs, parameters with their variability)
    variables: dict[str, Variable]
    output_names: list[str]
    input_names: list[str]
    #: FMUs: the model description, typed start values and parameters to set before
    #: initialization, and the FMU's debug logging
    fmu_info: FMUInfo | None = None
    start_values: dict[str, Any] = field(default_factory=dict)
    logging: bool = False
    #: model exchange: relative tolerance of the integrator
    tolerance: float | None = None
    #: blocks: the class, validated Params and declared ports
    block: BlockDescription | None = None


@dataclass(frozen=True)
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str
    scale: float
    offset: float
    src_unit: str | None
    dst_unit: str | None

    def label(self) -> str:
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass(frozen=True)
class Event:
    tick: int
    component: str
    variable: str
    value: Any
    where: tuple = ()  # scenario path of the event, for messages


@dataclass(frozen=True)
class Plan:
    scenario: Scenario
    h: float
    n_ticks: int
    algorithm: str
    components: dict[str, ComponentPlan]
    order: list[str]
    connections: list[Connection]
    delays: dict[str, int]
    loops: list[list[str]]
    events: list[Event]
    record: list[tuple[str, str, str]]  # (component, variable, full name)
    unconnected: list[str]
    source: Path | None
    #: ticks between recorded rows, for signals not recorded every tick (full name -> ticks)
    record_every: dict[str, int] = field(default_factory=dict)

    @property
    def record_dtypes(self) -> dict[str, str]:
        """Recorded column -> numpy dtype (:data:`cosim.signal_types.DTYPE`): Integer,
        Enumeration and Boolean signals travel as float64 and are recorded with their type."""
        return {full: signal_types.dtype(self.components[c].variables[v])
                for c, v, full in self.record}

    def describe(self) -> str:
        """The execution order and, per connection, its delay in ticks (``exocosim validate
        --plan``)."""
        lines = [f"base step h = {self.h * 1e3:g} ms, {self.n_ticks} ticks, "
                 f"algorithm = {self.algorithm}", "order:"]
        for i, name in enumerate(self.order):
            c = self.components[name]
            lines.append(f"  {i + 1}. {name} ({c.kind}, every {c.period_ticks} tick"
                         f"{'s' if c.period_ticks > 1 else ''})")
        lines.append("connections (delay in ticks):")
        for con in self.connections:
            lines.append(f"  {con.label():<50} {self.delays[con.label()]}")
        if self.loops:
            lines.append("direct-feedthrough loops (broken by a one-tick delay):")
            for loop in self.loops:
                lines.append("  " + loop_summary(loop))
        if self.unconnected:
            lines.append("unconnected inputs (hold their start values): "
                         + ", ".join(self.unconnected))
        return "\n".join(lines)


def derive_seed(seed: int, name: str) -> int:
    """Seed of component ``name`` from the scenario seed: deterministic, independent streams."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(zlib.crc32(name.encode()),))
    return int(ss.generate_state(1, np.uint32)[0] & 0x7FFFFFFF)


def expand(name: str, variables: dict[str, Any]) -> list[str] | None:
    """``q`` -> ``[q]`` if scalar, else its elements ``[q[1], .., q[n]]`` (``A[1,1], A[1,2],
    ..`` row-major for an FMI 3 matrix); None when absent."""
    if name in variables:
        return [name]
    out = []
    i = 1
    while f"{name}[{i}]" in variables:
        out.append(f"{name}[{i}]")
        i += 1
    if not out and f"{name}[1,1]" in variables:
        prefix = name + "["
        out = [n for n in variables if n.startswith(prefix) and _ELEM.match(n)
               and _ELEM.match(n).group(1) == name]
    return out or None


def _base_names(variables: dict[str, Any]) -> list[str]:
    seen: dict[str, None] = {}
    for n in variables:
        m = _ELEM.match(n)
        seen[m.group(1) if m else n] = None
    return list(seen)


def closest(name: str, candidates: list[str]) -> str:
    close = difflib.get_close_matches(name, candidates, n=3, cutoff=0.5)
    if close:
        return f"; did you mean {', '.join(close)}?"
    shown = ", ".join(candidates[:12]) + (" ..." if len(candidates) > 12 else "")
    return f"; it has: {shown or 'nothing'}"


class _Builder:
    def __init__(self, scn: Scenario, loc: Located):
        self.scn = scn
        self.loc = loc
        self.problems: list[Problem] = []
        self.base_dir = loc.source.parent if loc.source else Path.cwd()

    def problem(self, path: tuple, msg: str) -> None:
        self.problems.append(self.loc.problem(path, msg))

    def ticks(self, seconds: float, path: tuple, what: str) -> int | None:
        k = seconds / self.scn.step
        n = round(k)
        if n < 0 or abs(k - n) > GRID_TOL * max(1.0, abs(k)):
            self.problem(path, f"{what} {seconds:g} s is not an integer multiple of the base "
                         f"step h = {self.scn.step:g} s ({k:.6g} steps); use a multiple of h")
            return None
        return n

    # -- components --------------------------------------------------------------------------
    def components(self) -> dict[str, ComponentPlan]:
        out: dict[str, ComponentPlan] = {}
        for i, (name, spec) in enumerate(self.scn.components.items()):
            path = ("components", name)
            seed = spec.seed if spec.seed is not None else derive_seed(self.scn.seed, name)
            try:
                if spec.map is not None or spec.contract is not None:
                    from .mapping import build_mapped  # contract ports onto the FMU's names

                    cp = build_mapped(self, name, spec, path, i, seed)
                else:
                    cp = (self._fmu(name, spec, path, i, seed) if spec.fmu is not None
                          else self._block(name, spec, path, i, seed))
            except ScenarioError as exc:  # from a layer below, not yet located
                for pr in exc.problems:
                    self.problem(path + (("fmu",) if spec.fmu else ("block",)), pr.message)
                continue
            except ExocosimError as exc:
                self.problem(path + (("fmu",) if spec.fmu else ("block",)), str(exc))
                continue
            if cp is not None:
                out[name] = cp
        return out

    def _period(self, spec: Any, default_s: float, path: tuple, name: str) -> int:
        period = spec.period if spec.period is not None else default_s
        n = self.ticks(period, path + ("period",), f"period of '{name}'")
        if n == 0:
            self.problem(path + ("period",), f"period of '{name}' must be at least one base "
                         f"step ({self.scn.step:g} s)")
        return n or 1

    def _fmu(self, name: str, spec: Any, path: tuple, index: int, seed: int
             ) -> ComponentPlan | None:
        fmu_path = self._fmu_path(spec, path)
        if fmu_path is None:
            return None
        info = FMUInfo.read(fmu_path)
        interface = self._interface(info, spec, path)
        if interface is None:
            return None
        info.check_runnable(interface)
        starts: dict[str, Any] = {}
        params = dict(spec.parameters)
        if "seed" in info.variables and "seed" not in params:
            params["seed"] = seed
        period = self._period(spec, self.scn.step, path, name)
        if "step_s" in info.variables and "step_s" not in params:
            # exocosim convention: an FMU that designs itself for its step (the signal FMUs'
            # filters) gets the period it will be stepped with
            params["step_s"] = period * self.scn.step
        # structural parameters first: they size the arrays (FMI 3.0 section 2.4.7.1.3)
        structural = [p for p in params if p in info.variables
                      and info.variables[p].causality == "structuralParameter"]
        for pname in structural:
            self._fmu_value(name, info.variables, pname, params[pname],
                            path + ("parameters", pname), starts)
        info = info.resolve({p: starts[p] for p in structural if p in starts})
        for pname, value in params.items():
            if pname not in structural:
                self._fmu_value(name, info.variables, pname, value,
                                path + ("parameters", pname), starts)
        outputs = [v.name for v in info.signals("output")]
        inputs = [v.name for v in info.signals("input")]
        return ComponentPlan(name, "fmu" if interface == "cs" else "me", index, period,
                             period * self.scn.step, seed, info.variables, outputs, inputs,
                             fmu_info=info, start_values=starts, logging=spec.logging,
                             tolerance=spec.tolerance)

    def _interface(self, info: FMUInfo, spec: Any, path: tuple) -> str | None:
        """"cs" or "me": the interface asked for (``interface:``), or co-simulation when the
        FMU has it."""
        names = {"cs": "co-simulation", "me": "model-exchange"}
        has = ", ".join(names[k] for k in info.identifiers)
        want = {"co-simulation": "cs", "model-exchange": "me"}.get(spec.interface)
        if want is None:
            want = "cs" if "cs" in info.identifiers else "me"
        elif want not in info.identifiers:
            self.problem(path + ("interface",), f"the FMU has no {spec.interface} interface; "
                         f"it has: {has}")
            return None
        if want == "cs" and spec.tolerance is not None:
            self.problem(path + ("tolerance",), "tolerance is the model-exchange integrator's; "
                         "this component runs the FMU's co-simulation interface (set "
                         "interface: model-exchange, or remove tolerance)")
        return want

    def _fmu_path(self, spec: Any, path: tuple) -> Path | None:
        ref = spec.fmu
        if not ref.endswith(".fmu") and "/" not in ref:
            from fmus import registry

            if ref not in registry.names():
                self.problem(path + ("fmu",), f"'{ref}' is neither a built-in FMU nor a .fmu "
                             f"file{closest(ref, registry.names())}")
                return None
            structural = {k: v for k, v in spec.parameters.items()
                          if k in registry.get(ref).structural}
            return registry.builtin_path(ref, spec.fmi_version, **structural)
        p = Path(ref)
        if not p.is_absolute():
            p = self.base_dir / p
        if not p.exists():
            self.problem(path + ("fmu",), f"FMU file not found: {p}")
            return None
        return p

    def _fmu_value(self, comp: str, variables: dict[str, Variable], pname: str, value: Any,
                   path: tuple, starts: dict[str, Any]) -> None:
        names = expand(pname, variables)
        if names is None:
            self.problem(path, f"component '{comp}' has no variable '{pname}'"
                         + closest(pname, _base_names(variables)))
            return
        values = signal_types.flatten(value) if isinstance(value, list) else [value]
        if len(names) != len(values):
            self.problem(path, f"'{pname}' has {len(names)} element(s), found {len(values)} "
                         "value(s)")
            return
        for n, v in zip(names, values):
            var = variables[n]
            settable = var.causality in ("parameter", "input", "structuralParameter") or (
                var.causality not in ("output", "independent", "calculatedParameter")
                and var.initial in ("exact", "approx") and var.variability != "constant")
            if not settable:
                self.problem(path, f"'{n}' of '{comp}' has causality '{var.causality}' "
                             f"(variability '{var.variability}'); only parameters, inputs and "
                             "start values can be set")
                continue
            typed = self._typed(var, v, path)
            if typed is not None:
                starts[n] = typed

    def _typed(self, var: Variable, value: Any, path: tuple) -> Any:
        """``value`` as the Python value of ``var``'s type, inside its declared bounds; None
        (and a problem) if it is not."""
        try:
            out = signal_types.typed_value(var, value, ".".join(map(str, path)))
        except (ValueError, TypeError, ExocosimError) as exc:
            self.problem(path, f"'{var.name}': {exc}")
            return None
        if isinstance(out, (int, float)) and not isinstance(out, bool) and (
                (var.min is not None and out < var.min)
                or (var.max is not None and out > var.max)):
            self.problem(path, f"'{var.name}' = {out!r} is outside the range declared by the "
                         f"FMU: min = {var.min}, max = {var.max}")
            return None
        return out

    def _block(self, name: str, spec: Any, path: tuple, index: int, seed: int
               ) -> ComponentPlan | None:
        cls = resolve_block_class(spec.block, self.base_dir)
        period = self._period(spec, cls.period_s, path, name)
        values = {k: units.parse_quantity(v) for k, v in spec.parameters.items()}
        params = self._block_params(cls, values, path + ("parameters",), ())
        if params is None:
            return None
        try:
            desc = describe_block(cls, params, period * self.scn.step)
        except OldStyleBlockError as exc:
            self.problem(path + ("block",), str(exc))
            return None
        except (ValueError, TypeError, KeyError, ExocosimError) as exc:
            self.problem(path + ("parameters",), f"{cls.__name__}: {exc}")
            return None
        return ComponentPlan(name, "block", index, period, period * self.scn.step, seed,
                             desc.variables, desc.output_names, desc.input_names, block=desc)

    def _block_params(self, cls: type, values: dict[str, Any], path: tuple,
                      event_field: tuple) -> Any:
        """``cls.Params`` validated from ``values``; problems located at ``path`` plus the
        field, or (an event's value, ``event_field = (name,)``) at ``path`` with the field
        named in the message."""
        # file parameters are taken relative to the file that sets them (cosim.block.file_path)
        dirs = {}
        for name in values:
            file, _ = self.loc.where(path + (name,))
            if file and not file.startswith(("<", "--set")):
                dirs[name] = Path(file).parent
        try:
            return cls.Params.model_validate(values, context={"base_dir": self.base_dir,
                                                              "field_dirs": dirs})
        except ValidationError as exc:
            for loc_path, err in pydantic_errors(exc):
                msg = err["msg"]
                if err["type"] == "extra_forbidden":
                    msg = (f"{cls.__name__} has no parameter '{err['loc'][-1]}'"
                           + closest(str(err["loc"][-1]), list(cls.Params.model_fields)))
                if event_field:
                    field_name = ".".join(map(str, loc_path)) or event_field[0]
                    self.problem(path, f"{cls.__name__} parameter '{field_name}': {msg}")
                else:
                    self.problem(path + loc_path, msg)
            return None
        except (ValueError, TypeError) as exc:
            self.problem(path, f"{cls.__name__}: {exc}")
            return None

    # -- wiring ------------------------------------------------------------------------------
    def endpoint(self, text: str, comps: dict[str, ComponentPlan], path: tuple,
                 causality: str) -> tuple[str, list[str]] | None:
        comp, _, var = text.partition(".")
        if not var:
            self.problem(path, f"'{text}' must be written component.variable")
            return None
        if comp not in comps:
            if comp not in self.scn.components:
                self.problem(path, f"no component '{comp}'" + closest(comp,
                                                                      list(self.scn.components)))
            return None
        cp = comps[comp]
        names = expand(var, cp.variables)
        if names is None:
            self.problem(path, f"component '{comp}' has no variable '{var}'"
                         + closest(var, _base_names(cp.variables)))
            return None
        wrong = [n for n in names if cp.variables[n].causality != causality]
        if wrong:
            found = cp.variables[wrong[0]].causality
            rule = "starts at an output" if causality == "output" else "ends at an input"
            self.problem(path, f"'{comp}.{wrong[0]}' has causality '{found}'; a connection "
                         f"{rule}")
            return None
        bad_type = [n for n in names if cp.variables[n].kind not in signal_types.SIGNAL_KINDS]
        if bad_type:
            self.problem(path, f"'{comp}.{bad_type[0]}' is {cp.variables[bad_type[0]].type}; "
                         "only Real, Integer, Enumeration and Boolean signals are connected "
                         "and recorded (String, Binary and Clock variables are not)")
            return None
        return comp, names

    def connections(self, comps: dict[str, ComponentPlan]) -> list[Connection]:
        """The scalar connections. An input driven by several connections sums them
        (:class:`cosim.mapping.Sources`: each extra source gets its own input slot)."""
        from .mapping import Sources

        out: list[Connection] = []
        sources = Sources(comps, self.scn.components)
        for i, spec in enumerate(self.scn.connections):
            path = ("connections", i)
            src = self.endpoint(spec.src, comps, path, "output")
            dst = self.endpoint(spec.dst, comps, path, "input")
            if src is None or dst is None:
                continue
            (sc, snames), (dc, dnames) = src, dst
            if len(snames) != len(dnames):
                self.problem(path, f"size mismatch connecting '{spec.src}' ({len(snames)} "
                             f"element(s)) to '{spec.dst}' ({len(dnames)} element(s))")
                continue
            for sn, dn in zip(snames, dnames):
                su, du = comps[sc].variables[sn].unit, comps[dc].variables[dn].unit
                scale = 1.0
                if spec.units == "convert":
                    try:
                        scale = units.factor(su, du, f"{sc}.{sn} -> {dc}.{dn}")
                    except units.UnitError as exc:
                        self.problem(path, str(exc))
                        break
                why = signal_types.connection_problem(
                    comps[sc].variables[sn], comps[dc].variables[dn],
                    plain=scale * spec.gain == 1.0 and spec.offset == 0.0)
                if why is not None:
                    self.problem(path, f"cannot connect '{sc}.{sn}' -> '{dc}.{dn}': {why}")
                    break
                slot = sources.add(f"{sc}.{sn}", dc, dn, spec.sum)
                if isinstance(slot, Problem):
                    self.problem(path, slot.message)
                    continue
                out.append(Connection(sc, sn, dc, slot, scale * spec.gain, spec.offset, su, du))
        sources.apply(comps)
        return out

    def order(self, comps: dict[str, ComponentPlan], cons: list[Connection]) -> list[str]:
        names = list(comps)
        if self.scn.master.order is not None:
            given = self.scn.master.order
            missing = [n for n in names if n not in given]
            extra = [n for n in given if n not in comps]
            if missing or extra or len(set(given)) != len(given):
                self.problem(("master", "order"), "master.order must list every component "
                             f"once; missing: {missing or 'none'}, unknown: {extra or 'none'}")
                return names
            return list(given)
        preds: dict[str, set[str]] = {n: set() for n in names}
        for c in cons:
            if c.src != c.dst:
                preds[c.dst].add(c.src)
        placed: list[str] = []
        waiting = list(names)  # declaration order
        while waiting:
            ready = [n for n in waiting if preds[n] <= set(placed)]
            pick = ready[0] if ready else waiting[0]  # cycle: break at the first declared
            placed.append(pick)
            waiting.remove(pick)
        return placed

    def loops(self, comps: dict[str, ComponentPlan], cons: list[Connection]) -> list[list[str]]:
        """Direct-feedthrough loops: strongly connected sets of more than one variable in the
        graph of connections and output-on-input dependencies."""
        edges: dict[str, list[str]] = {}
        for c in cons:
            edges.setdefault(f"{c.src}.{c.src_var}", []).append(f"{c.dst}.{c.dst_var}")
        for name, cp in comps.items():
            for out in cp.output_names:
                deps = cp.variables[out].depends_on
                ins = cp.input_names if deps is None else [d for d in deps
                                                           if d in cp.input_names]
                for i in ins:
                    edges.setdefault(f"{name}.{i}", []).append(f"{name}.{out}")
        return sorted(sorted(g) for g in strongly_connected(edges) if len(g) > 1)

    def events(self, comps: dict[str, ComponentPlan], n_ticks: int) -> list[Event]:
        """Events in tick order. Each sets an input or a tunable parameter (FMI variability
        ``tunable``; a block field declared with ``cosim.block.tunable``); a block's value is
        validated by its Params with the earlier events applied."""
        timed = []
        for i, ev in enumerate(self.scn.events):
            path = ("events", i)
            tick = self.ticks(ev.at, path + ("at",), "event time")
            if tick is None:
                continue
            if tick > n_ticks:
                self.problem(path + ("at",), f"event at {ev.at:g} s is after the end of the run "
                             f"({self.scn.duration:g} s)")
                continue
            timed.append((tick, i, ev))
        out = []
        block_values: dict[str, dict[str, Any]] = {}   # per block: its parameters so far
        for tick, i, ev in sorted(timed, key=lambda e: (e[0], e[1])):
            for target, value in ev.set.items():
                p = ("events", i, "set", target)
                comp, _, var = str(target).partition(".")
                if comp not in comps:
                    if comp not in self.scn.components:
                        self.problem(p, f"no component '{comp}'"
                                     + closest(comp, list(self.scn.components)))
                    continue
                cp = comps[comp]
                names = expand(var, cp.variables)
                if names is None:
                    self.problem(p, f"component '{comp}' has no variable '{var}'"
                                 + closest(var, _base_names(cp.variables)))
                    continue
                values = value if isinstance(value, list) and len(names) > 1 else [value]
                if len(values) != len(names):
                    self.problem(p, f"'{comp}.{var}' has {len(names)} elements, found "
                                 f"{len(values)} values")
                    continue
                for n, v in zip(names, values):
                    typed = self._event_value(cp, n, v, p, block_values)
                    if typed is not _REFUSED:
                        out.append(Event(tick, comp, n, typed, p))
        return out

    def _event_value(self, cp: ComponentPlan, name: str, value: Any, path: tuple,
                     block_values: dict[str, dict[str, Any]]) -> Any:
        var = cp.variables[name]
        if var.causality == "input":
            typed = self._typed(var, value, path)
            return _REFUSED if typed is None else typed
        if var.causality != "parameter" or var.variability != "tunable":
            tunable = [n for n, v in cp.variables.items()
                       if v.causality == "parameter" and v.variability == "tunable"]
            what = ("a fixed parameter" if var.causality == "parameter"
                    else f"{var.causality} ({var.variability})")
            self.problem(path, f"'{cp.name}.{name}' is {what} and cannot change during a run; "
                         "events set inputs and tunable parameters; tunable in "
                         f"'{cp.name}': {', '.join(tunable) or 'none'}")
            return _REFUSED
        if cp.block is None:
            typed = self._typed(var, value, path)
            return _REFUSED if typed is None else typed
        params = cp.block.params
        current = block_values.setdefault(
            cp.name, {k: getattr(params, k) for k in params.model_fields_set})
        value = units.parse_quantity(value)
        cls = cp.block.block_class
        if self._block_params(cls, {**current, name: value}, path, (name,)) is None:
            return _REFUSED
        current[name] = value
        return value

    def record(self, comps: dict[str, ComponentPlan]
               ) -> tuple[list[tuple[str, str, str]], dict[str, int]]:
        """The record list, plus every signal a metric or figure uses (recorded once), and the
        ticks between rows of each (``record: {every: ...}``, per signal ``{signal, every}``)."""
        spec = self.scn.record
        base = ("record",) if isinstance(self.loc.data.get("record"), list) else (
            "record", "signals")
        default = 1
        if spec.every is not None:
            default = self._every(spec.every, ("record", "every"))
        items: list[tuple[tuple, str, int]] = [
            (base + (i,), r.signal, default if r.every is None
             else self._every(r.every, base + (i, "every")))
            for i, r in enumerate(spec.signals)]
        if not spec.signals:
            items = [(("record",), f"{c}.{o}", default) for c in comps
                     for o in comps[c].output_names]
        for i, m in enumerate(self.scn.metrics):
            items += [(("metrics", i, k), v, 1) for k, v in (("a", m.a), ("b", m.b)) if v]
        for i, f in enumerate(self.scn.report.figures):
            items += [(("report", "figures", i, "signals", j), s, 1)
                      for j, s in enumerate(f.signals)]
        out: dict[str, tuple[str, str, str]] = {}
        every: dict[str, int] = {}
        for path, item, m in items:
            ep = self.endpoint(item, comps, path, "output")
            if ep is not None:
                comp, names = ep
                for n in names:
                    key = f"{comp}.{n}"
                    if key not in out:
                        out[key] = (comp, n, key)
                        every[key] = m
        return list(out.values()), {k: m for k, m in every.items() if m != 1}

    def _every(self, seconds: float, path: tuple) -> int:
        n = self.ticks(seconds, path, "record every")
        if n == 0:
            self.problem(path, f"record every must be at least one base step ({self.scn.step:g}"
                         " s)")
        return n or 1

    def events_vs_connections(self, events: list[Event], cons: list[Connection]) -> None:
        driven = {(c.dst, c.dst_var) for c in cons}
        for ev in events:
            if (ev.component, ev.variable) in driven:
                self.problem(ev.where, f"'{ev.component}.{ev.variable}' is driven by a "
                             "connection, which would overwrite the event's value at the next "
                             "step; set an unconnected input or a parameter")


def build_plan(scn: Scenario, loc: Located) -> Plan:
    """Resolve ``scn`` into a :class:`Plan`, or raise one ScenarioError listing every problem."""
    b = _Builder(scn, loc)
    n_ticks = b.ticks(scn.duration, ("duration",), "duration") or 0
    comps = b.components()
    cons = b.connections(comps)
    order = b.order(comps, cons)
    events = b.events(comps, n_ticks)
    b.events_vs_connections(events, cons)
    record, record_every = b.record(comps)
    if b.problems:
        raise ScenarioError(b.problems)
    pos = {n: i for i, n in enumerate(order)}
    jacobi = scn.master.algorithm == "jacobi"
    delays = {c.label(): 1 if jacobi or pos[c.src] >= pos[c.dst] else 0 for c in cons}
    driven = {(c.dst, c.dst_var) for c in cons}
    unconnected = [f"{n}.{i}" for n, cp in comps.items() for i in cp.input_names
                   if (n, i) not in driven]
    return Plan(scn, scn.step, n_ticks, scn.master.algorithm, comps, order, cons, delays,
                b.loops(comps, cons), events, record, unconnected, loc.source, record_every)

