"""A component's face: contract ports mapped onto an FMU's variables, and inputs that sum.

A lab's plant rarely has our names. ``map:`` sends each contract port to the FMU's variables::

    plant:
      fmu: lab_wrist.fmu
      contract: wrist
      map: {q: [-ulnar_deg, flexion_deg], tau_human: [-torque_ulnar, torque_fe]}

* A vector port maps element-wise onto a list of scalars (or onto a vector's base name);
  ``-name`` flips a sign, ``{name: x, gain: g}`` scales. The value passes as
  ``gain * (unit factor) * value``: into the FMU for inputs and parameters, out of it for
  outputs. Units are converted from the FMU's declared units to the contract's.
* Several contract inputs mapped onto one FMU input add (``tau_human`` and ``tau_tremor`` onto
  one torque per axis).
* The component then shows the contract's ports under the contract's names and units, so
  connections, records, metrics, figures and events written for our plant keep working. The
  FMU's own variables stay visible under their names too, except inputs and parameters that
  the map drives (they are set through the map only) and names a contract port takes.
* Without ``contract:`` the map only renames: a port takes the unit of its FMU variables.

An input may be driven by several connections when its contract port says ``sums: true``
(plant/contracts/*.yaml), or when all but one of those connections say ``sum: true``; the
sources add. The plan gives each extra source its own input slot (``tau_human[1]#2``) that
maps onto the same variable, so the master's gather stays one source per slot.

:func:`resolve` turns a map into a :class:`PortMap` (the face, and per scalar the FMU variable
and factor); ``exocosim check-plant --map`` and the plan both use it. :class:`MappedPlan` is
the plan's description of a mapped component; cosim/mapped.py runs it.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from . import units
from .errors import ExocosimError, Problem, UnitError
from .fmu_info import Variable
from .plan import ComponentPlan, expand
from .signal_types import SIGNAL_KINDS

if TYPE_CHECKING:
    from .contract import Contract

_ELEM = re.compile(r"^(.*)\[(\d+)\]$")
#: separates a port's element from the number of an extra source summed into it
SLOT = "#"


class MapError(ExocosimError, ValueError):
    """A map names a port the contract does not have (the message lists those it has), or
    a contract that does not exist. ``key`` is the map key at fault, if one is."""

    def __init__(self, message: str, key: str | None = None, field: str = "map"):
        super().__init__(message)
        self.key = key
        self.field = field


@dataclass(frozen=True)
class Port:
    """A contract port (or state parameter) as the map sees it."""

    name: str
    causality: str  # input | output | parameter
    unit: str | None
    size: int | None  # None: a scalar; else the number of elements required
    sums: bool = False
    required: bool = True
    meaning: str = ""


@dataclass(frozen=True)
class PortMap:
    """The outer face of a component and, per outer scalar, its inner variable and factor.

    ``inputs[o] = (i, f)``: inner input ``i`` receives ``f * o`` (summed over every outer
    input mapped onto ``i``); ``outputs[o] = (i, f)``: ``o = f * i``; ``parameters[o] =
    (i, f)``: setting ``o`` sets ``i = f * value`` (``f`` None for a value that is not Real).
    """

    variables: dict[str, Variable]
    inputs: dict[str, tuple[str, float]]
    outputs: dict[str, tuple[str, float]]
    parameters: dict[str, tuple[str, float | None]]
    #: outer inputs that several connections may drive (contract ports with sums: true)
    sums: frozenset[str] = frozenset()

    @property
    def input_names(self) -> list[str]:
        return list(self.inputs)

    @property
    def output_names(self) -> list[str]:
        return list(self.outputs)


@dataclass
class Resolution:
    """What :func:`resolve` found: the map, and what does not fit (by port or map key)."""

    portmap: PortMap
    #: (port or map key, message): a mapping that cannot work
    problems: list[tuple[str, str]] = field(default_factory=list)
    #: (port, message): a contract port the FMU lacks (under its name or mapped)
    missing: list[tuple[Port, str]] = field(default_factory=list)
    #: per port that fits: its FMU variables, and a line saying how it fits
    found: dict[str, list[str]] = field(default_factory=dict)
    fits: list[tuple[Port, str]] = field(default_factory=list)

    def shared(self) -> list[str]:
        """Lines naming the FMU inputs onto which several contract ports map (they add)."""
        onto: dict[str, list[str]] = {}
        for outer, (inner, _) in self.portmap.inputs.items():
            base, target = _ELEM.sub(r"\1", outer), _ELEM.sub(r"\1", inner)
            if base != target and base not in onto.setdefault(target, []):
                onto[target].append(base)
        groups: dict[tuple[str, ...], list[str]] = {}
        for target, ports in onto.items():
            if len(ports) > 1:
                groups.setdefault(tuple(ports), []).append(target)
        return [f"{', '.join(ports)} all drive {', '.join(map(repr, targets))}: they add"
                for ports, targets in groups.items()]


def contract_ports(c: Contract, sizes: dict[str, int] | None = None) -> list[Port]:
    """The ports and state parameters of contract ``c`` (named sizes from ``sizes``)."""
    out = [Port(p.name, p.causality, p.unit or None,
                None if p.size is None else c.size_of(p.size, sizes), p.sums, p.required,
                p.meaning) for p in c.ports]
    out += [Port(s.name, "parameter", s.unit or None,
                 None if s.size is None else c.size_of(s.size, sizes), False, False, s.meaning)
            for s in c.state_parameters]
    return out


def elements(entry: Any) -> tuple[list[tuple[str, float]], bool]:
    """``(name, gain)`` per element of a map entry, and whether the entry is a list (a vector
    written element by element)."""
    def one(e: Any, gain: float = 1.0) -> list[tuple[str, float]]:
        if isinstance(e, str):
            e = e.strip()
            return [(e[1:].strip(), -gain)] if e.startswith("-") else [(e, gain)]
        name = getattr(e, "name", None)
        g = getattr(e, "gain", None)
        if isinstance(e, dict):
            name, g = e.get("name"), e.get("gain", 1.0)
        if isinstance(name, list):
            return [x for n in name for x in one(n, gain * float(g))]
        if isinstance(name, str):
            return one(name, gain * float(g))
        raise MapError(f"a map entry is a name, a list of names or {{name: ..., gain: ...}}, "
                       f"found {e!r}")  # the schema lets nothing else through
    is_list = isinstance(entry, list) or isinstance(getattr(entry, "name", None), list) or (
        isinstance(entry, dict) and isinstance(entry.get("name"), list))
    items = entry if isinstance(entry, list) else [entry]
    return [x for e in items for x in one(e)], is_list


def resolve(variables: dict[str, Variable], entries: dict[str, Any] | None,
            contract: Contract | None = None, sizes: dict[str, int] | None = None,
            signals: tuple[list[str], list[str]] | None = None) -> Resolution:
    """Resolve ``entries`` (a component's ``map:``) against the FMU's ``variables``, whose
    connectable inputs and outputs are ``signals`` (default: those of a signal kind).

    With a contract every port is looked up, under the mapped names or its own; without,
    only the map's keys are ports. Raises :class:`MapError` for a key the contract lacks."""
    entries = dict(entries or {})
    ports = contract_ports(contract, sizes) if contract is not None else [
        Port(k, "", None, None) for k in entries]
    if contract is not None:
        known = [p.name for p in ports]
        unknown = [k for k in entries if k not in known]
        if unknown:
            close = difflib.get_close_matches(unknown[0], known, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise MapError(f"map: '{unknown[0]}' is not a port of contract '{contract.name}'"
                           f"{hint}; its ports: {', '.join(known)}", key=unknown[0])
    res = Resolution(PortMap({}, {}, {}, {}))
    mapped: dict[str, list[tuple[str, str, float]]] = {}   # port -> (outer, inner, factor)
    for port in ports:
        got = _port(port, entries.get(port.name), variables, res)
        if got is not None:
            mapped[port.name] = got
    if signals is None:
        signals = tuple([n for n, v in variables.items() if v.causality == c
                         and v.kind in SIGNAL_KINDS] for c in ("input", "output"))
    res.portmap = _face(ports, mapped, variables, signals)
    return res


def _port(port: Port, entry: Any, variables: dict[str, Variable], res: Resolution
          ) -> list[tuple[str, str, float]] | None:
    """The (outer, inner, factor) triples of one port, or None (a problem or note is kept)."""
    text = port.name if entry is None else _entry_text(entry)
    elems, is_list = elements(entry) if entry is not None else ([(port.name, 1.0)], False)
    inner: list[tuple[str, float]] = []
    for name, gain in elems:
        found = expand(name, variables)
        if found is None:
            why = (f"{port.causality} '{name}'" if entry is None
                   else f"'{name}' (mapped from {port.name})")
            res.missing.append((port, f"{why}{' (' + port.meaning + ')' if port.meaning else ''}"
                                " is missing" + _closest(name, variables)))
            return None
        inner += [(n, gain) for n in found]
    size = port.size
    if size is None and port.causality == "":    # no contract: the entry says the shape
        size = len(inner) if (is_list or len(inner) > 1) else None
    n = 1 if size is None else size
    if len(inner) != n:
        res.problems.append((port.name, f"'{text}' has {len(inner)} elements, the contract "
                             f"needs {n}"))
        return None
    causality = port.causality or variables[inner[0][0]].causality
    for name, _ in inner:
        var = variables[name]
        if causality == "parameter":
            continue
        if var.causality != causality:
            res.problems.append((port.name, f"'{text}' is {var.causality}, the contract "
                                 f"needs {causality}" if port.causality else
                                 f"map '{port.name}': '{name}' is {var.causality}, "
                                 f"'{inner[0][0]}' {causality}: one port has one causality"))
            return None
        if var.kind != "Real":
            res.problems.append((port.name, f"'{name}' is {var.type}; only Real variables "
                                 "are mapped"))
            return None
    unit = port.unit if port.causality else variables[inner[0][0]].unit
    out, notes = [], set()
    for k, (name, gain) in enumerate(inner):
        var = variables[name]
        if not port.causality and var.unit != unit:
            res.problems.append((port.name, f"map '{port.name}': '{name}' is in {var.unit}, "
                                 f"'{inner[0][0]}' in {unit}; give the port a contract"))
            return None
        try:
            f = (units.factor(var.unit, unit, name) if causality == "output"
                 else units.factor(unit, var.unit, name))
        except UnitError as exc:
            res.problems.append((port.name, str(exc)))
            return None
        if var.unit is None and unit is not None:
            notes.add(f" (no unit declared: assumed {unit})")
        elif f != 1.0:
            notes.add(f" (converted from {var.unit}, factor "
                      f"{units.factor(var.unit, unit):g})")
        outer = port.name if size is None else f"{port.name}[{k + 1}]"
        out.append((outer, name, gain * f))
    gains = {g for _, g in inner}
    sign = "" if gains == {1.0} else f" (gain {', '.join(f'{g:g}' for g in sorted(gains))})"
    named = f"'{text}'" if entry is None else f"'{port.name}' = {text}"
    res.fits.append((port, f"{causality} {named}[{n}] {unit or ''}{''.join(sorted(notes))}"
                     f"{sign}"))
    res.found[port.name] = [name for name, _ in inner]
    return out


def _face(ports: list[Port], mapped: dict[str, list[tuple[str, str, float]]],
          variables: dict[str, Variable], signals: tuple[list[str], list[str]]) -> PortMap:
    """The outer variables: the mapped ports, then the FMU's own variables that stay visible."""
    by_port = {p.name: p for p in ports}
    outer_vars: dict[str, Variable] = {}
    inputs: dict[str, tuple[str, float]] = {}
    outputs: dict[str, tuple[str, float]] = {}
    params: dict[str, tuple[str, float | None]] = {}
    sums: set[str] = set()
    driven: set[str] = set()          # inner inputs and parameters set through the map
    started: set[str] = set()         # inner inputs whose start an outer input already holds
    for pname, triples in mapped.items():
        port = by_port[pname]
        for outer, inner, f in triples:
            var = variables[inner]
            start = var.start
            if var.causality == "output" or start is None:
                start = None if start is None else f * float(start)
            elif inner in started:
                start = 0.0                # the others summed into it start at zero
            else:
                start = float(start) / f + 0.0 if f else 0.0   # no -0.0
            causality = "parameter" if port.causality == "parameter" else var.causality
            outer_vars[outer] = dataclasses.replace(
                var, name=outer, vr=-1, causality=causality, start=start,
                unit=port.unit if port.causality else var.unit,
                description=port.meaning or var.description, index=0, length=1, array=None)
            if var.causality == "input":
                inputs[outer] = (inner, f)
                driven.add(inner)
                started.add(inner)
                if port.sums:
                    sums.add(outer)
            elif var.causality == "output":
                outputs[outer] = (inner, f)
            else:
                params[outer] = (inner, f)
                driven.add(inner)
    ins, outs = set(signals[0]), set(signals[1])
    for name, var in variables.items():         # the FMU's own names, where free
        if name in outer_vars or (name in driven and var.causality != "output"):
            continue
        outer_vars[name] = var
        if name in ins:
            inputs[name] = (name, 1.0)
        elif name in outs:
            outputs[name] = (name, 1.0)
        elif var.causality not in ("output", "input"):
            params[name] = (name, 1.0 if var.kind == "Real" else None)
    pm = PortMap(outer_vars, inputs, outputs, params, frozenset(sums))
    return _with_dependencies(pm)


def _with_dependencies(pm: PortMap) -> PortMap:
    """Outer outputs depend on the outer inputs that feed the inner inputs their inner output
    depends on (FMI ModelStructure, read through the map)."""
    feeds: dict[str, list[str]] = {}
    for outer, (inner, _) in pm.inputs.items():
        feeds.setdefault(inner, []).append(outer)
    for outer in pm.outputs:
        deps = pm.variables[outer].depends_on
        if deps is None:
            continue
        mapped = [o for d in deps for o in feeds.get(d, [])]
        pm.variables[outer] = dataclasses.replace(pm.variables[outer], depends_on=mapped)
    return pm


def identity(variables: dict[str, Variable], output_names: list[str],
             input_names: list[str]) -> PortMap:
    """The face of a component without a map: every variable under its own name."""
    params = {n: (n, 1.0 if v.kind == "Real" else None) for n, v in variables.items()
              if v.causality not in ("input", "output")}
    return PortMap(dict(variables), {n: (n, 1.0) for n in input_names},
                   {n: (n, 1.0) for n in output_names}, params)


def with_slots(pm: PortMap, extra: dict[str, int]) -> PortMap:
    """``pm`` with ``extra[o]`` more input slots ``o#2``, ``o#3`` ... for the extra sources
    summed into outer input ``o`` (each maps onto ``o``'s inner input, starts at 0)."""
    variables, inputs = dict(pm.variables), dict(pm.inputs)
    for outer, count in extra.items():
        for k in range(2, count + 2):
            slot = f"{outer}{SLOT}{k}"
            variables[slot] = dataclasses.replace(variables[outer], name=slot, start=0.0)
            inputs[slot] = inputs[outer]
    for out in pm.outputs:                  # what depended on o depends on its slots too
        deps = variables[out].depends_on
        if deps is not None:
            more = [f"{d}{SLOT}{k}" for d in deps if d in extra for k in range(2, extra[d] + 2)]
            variables[out] = dataclasses.replace(variables[out], depends_on=[*deps, *more])
    return dataclasses.replace(pm, variables=variables, inputs=inputs)


@dataclass(frozen=True)
class MappedPlan(ComponentPlan):
    """A component seen through a :class:`PortMap` (kind ``"mapped"``): ``inner`` is the
    component as it is, ``variables``/``input_names``/``output_names`` its outer face."""

    inner: ComponentPlan | None = None
    portmap: PortMap | None = None
    contract: str | None = None


def mapped_plan(inner: ComponentPlan, pm: PortMap, contract: str | None = None) -> MappedPlan:
    """The plan of ``inner`` seen through ``pm``."""
    base = {f.name: getattr(inner, f.name) for f in dataclasses.fields(ComponentPlan)}
    base.update(kind="mapped", variables=pm.variables, output_names=pm.output_names,
                input_names=pm.input_names, start_values={})
    return MappedPlan(**base, inner=inner, portmap=pm, contract=contract)


def add_sources(cp: ComponentPlan, extra: dict[str, int]) -> MappedPlan:
    """``cp`` with slots for the extra sources of its inputs (wrapped if it is not yet)."""
    if isinstance(cp, MappedPlan):
        return mapped_plan(cp.inner, with_slots(cp.portmap, extra), cp.contract)
    pm = identity(cp.variables, cp.output_names, cp.input_names)
    return mapped_plan(cp, with_slots(pm, extra))


class Sources:
    """Who drives each input, while the plan resolves the connections: an input may have
    several sources when its contract port sums them, or when all its connections but one
    say ``sum: true``; each extra source gets a slot of its own (``u[1]#2``)."""

    def __init__(self, comps: dict[str, ComponentPlan], specs: dict[str, Any]):
        self.comps, self.specs = comps, specs
        self.first: dict[tuple[str, str], str] = {}
        self.plain: dict[tuple[str, str], int] = {}
        self.extra: dict[str, dict[str, int]] = {}

    def add(self, src: str, comp: str, var: str, summed: bool) -> str | Problem:
        """The input slot for the connection ``src -> comp.var``, or why it is refused."""
        key = (comp, var)
        self.plain[key] = self.plain.get(key, 0) + (not summed)
        if key not in self.first:
            self.first[key] = src
            return var
        if self.plain[key] > 1 and not port_sums(self.comps[comp], self.specs[comp], var):
            return Problem("", None, "", f"input '{comp}.{var}' is already driven by "
                           f"{self.first[key]}; to add this source to it, give the connection "
                           "'sum: true' (mapping form: {from: ..., to: ..., sum: true})")
        n = self.extra.setdefault(comp, {}).get(var, 0) + 1
        self.extra[comp][var] = n
        return f"{var}{SLOT}{n + 1}"

    def apply(self, comps: dict[str, ComponentPlan]) -> None:
        """Give the components with extra sources their slots (wrapped where they are not)."""
        for comp, extra in self.extra.items():
            comps[comp] = add_sources(comps[comp], extra)


def _entry_text(entry: Any) -> str:
    elems, is_list = elements(entry)
    names = [("-" if g < 0 else "") + n for n, g in elems]
    return f"[{', '.join(names)}]" if is_list else names[0]


def _closest(name: str, variables: dict[str, Variable]) -> str:
    bases = list(dict.fromkeys(_ELEM.sub(r"\1", n) for n in variables))
    close = difflib.get_close_matches(name, bases, n=3, cutoff=0.6)
    return f"; did you mean {', '.join(close)}?" if close else ""


# -- the plan's side ---------------------------------------------------------------------------
def component_contract(spec: Any) -> Contract | None:
    """The contract of a component spec: ``contract:``, or the one its built-in FMU follows."""
    from .contract import contracts

    known = contracts()
    if spec.contract is not None:
        if spec.contract not in known:
            raise MapError(f"no contract '{spec.contract}'; contracts: {', '.join(known)}",
                           key=None, field="contract")
        return known[spec.contract]
    return next((c for c in known.values() if spec.fmu is not None and c.builtin == spec.fmu),
                None)


def port_sums(cp: ComponentPlan, spec: Any, var: str) -> bool:
    """Whether several connections may drive input ``var`` of ``cp`` by its contract."""
    if isinstance(cp, MappedPlan):
        return var in cp.portmap.sums
    try:
        c = component_contract(spec)
    except MapError:
        return False
    base = _ELEM.sub(r"\1", var)
    return c is not None and any(p.name == base and p.sums for p in c.ports)


def build_mapped(b: Any, name: str, spec: Any, path: tuple, index: int, seed: int
                 ) -> MappedPlan | None:
    """The plan of an FMU component with ``map:`` or ``contract:``; problems go to the plan
    builder ``b`` (cosim.plan._Builder), located under ``components.NAME``."""
    if spec.fmu is None:
        b.problem(path + ("map" if spec.map is not None else "contract",),
                  "map: and contract: apply to FMU components; a block declares its own ports")
        return None
    try:
        contract = component_contract(spec)
    except MapError as exc:
        b.problem(path + ("contract",), str(exc))
        return None
    entries = dict(spec.map or {})
    ports = set(entries) | ({p.name for p in contract_ports(contract)} if contract else set())
    held = {k: v for k, v in spec.parameters.items() if _ELEM.sub(r"\1", k) in ports}
    inner_spec = spec.model_copy(update={"map": None, "contract": None, "parameters": {
        k: v for k, v in spec.parameters.items() if k not in held}})
    cp = b._fmu(name, inner_spec, path, index, seed)
    if cp is None:
        return None
    sizes = {k: v for k, v in spec.parameters.items()
             if contract is not None and k in contract.sizes and isinstance(v, int)}
    try:
        res = resolve(cp.variables, entries, contract, sizes, (cp.input_names, cp.output_names))
    except MapError as exc:
        b.problem(path + ("map", exc.key) if exc.key else path + ("map",), str(exc))
        return None
    wrong = res.problems + [(port.name, msg) for port, msg in res.missing
                            if port.name in entries]     # a contract port the FMU lacks is ok
    for key, msg in wrong:
        b.problem(path + ("map", key) if key in entries else path + ("map",), msg)
    if wrong:
        return None
    starts = dict(cp.start_values)
    for pname, value in held.items():
        _start_value(b, cp, res.portmap, pname, value, path + ("parameters", pname), starts)
    return mapped_plan(dataclasses.replace(cp, start_values=starts), res.portmap,
                       contract.name if contract else None)


def _start_value(b: Any, cp: ComponentPlan, pm: PortMap, pname: str, value: Any,
                 path: tuple, starts: dict[str, Any]) -> None:
    """A parameter given by its contract name, set on the FMU's variable through the map."""
    outer = expand(pname, pm.variables)
    if outer is None:
        b.problem(path, f"component '{cp.name}' has no variable '{pname}'"
                  + _closest(pname, pm.variables))
        return
    values = value if isinstance(value, list) else [value]
    if len(values) != len(outer):
        b.problem(path, f"'{pname}' has {len(outer)} element(s), found {len(values)} value(s)")
        return
    for o, v in zip(outer, values):
        inner, f = pm.parameters.get(o) or pm.inputs.get(o) or (None, None)
        if inner is None:
            b.problem(path, f"'{o}' of '{cp.name}' is an output; only parameters, inputs and "
                      "start values can be set")
            continue
        if f is not None:
            x = units.parse_quantity(v, pm.variables[o].unit, ".".join(map(str, path)))
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                b.problem(path, f"'{o}': expected a number in {pm.variables[o].unit}, found "
                          f"{v!r}")
                continue
            v = f * float(x)
        b._fmu_value(cp.name, cp.variables, inner, v, path, starts)
