"""Plant contracts, and the check that runs a plant FMU through one.

A contract lists the ports a plant must have (name, causality, size, unit, meaning), the sign
convention, the coordinates with their range of motion, and the step-response probe. The
contracts are data: one YAML file each in plant/contracts/ (``wrist``, ``arm``), read here
into :class:`Contract` (a strict schema; a bad file is reported with its path and field), and
the tables of docs/plant-contract.md are generated from them (:mod:`cosim.contract_docs`).

A plant that follows a contract replaces ours with no other change; one that does not can
still be used through the component's ``map:`` (cosim/mapping.py: contract ports onto its
variables, vectors onto scalars, a gain or sign, units converted from its declared units).
:func:`check_plant` says plainly what fits and what does not (through the same map), then
runs a short step response: a small positive torque on the probe input of each coordinate in
turn must give finite outputs, a positive displacement of that coordinate relative to the
response with no input (the sign convention), and a velocity output consistent with the
position's finite difference.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from .errors import ScenarioError
from .fmu import FMUComponent, FMUInfo
from .plan import expand

if TYPE_CHECKING:
    from .mapping import PortMap

#: where the contracts live: one <name>.yaml each
CONTRACT_DIR = Path(__file__).resolve().parent.parent / "plant" / "contracts"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PortSpec(_Strict):
    name: str
    causality: Literal["input", "output"]
    #: elements name[1..size]; None: a scalar; a str: a name in Contract.sizes
    size: int | str | None
    unit: str
    meaning: str
    required: bool = True
    #: an input that several sources may drive at once; they add (torques superpose in the
    #: equation of motion), so no block is needed for a sum (cosim/mapping.py)
    sums: bool = False


class StateParameter(_Strict):
    name: str
    size: int | str | None
    unit: str
    meaning: str


class Coordinate(_Strict):
    variable: str
    name: str
    meaning: str
    positive: str
    zero: str
    rom_min_deg: float
    rom_max_deg: float
    rom_source: str

    @model_validator(mode="after")
    def _range(self) -> Coordinate:
        if not self.rom_min_deg < self.rom_max_deg:
            raise ValueError(f"{self.variable}: rom_min_deg ({self.rom_min_deg}) must be < "
                             f"rom_max_deg ({self.rom_max_deg})")
        return self


class Probe(_Strict):
    #: input the step response pushes, the position it must move, and its velocity
    input: str
    position: str
    velocity: str
    torque_nm: float = 0.05
    seconds: float = 0.2
    step_s: float = 0.001
    #: FMU parameters set before initialization for the probe runs, by contract name
    #: (``q0[3]: 0.8``): a start inside the range of motion, away from the stops
    start: dict[str, float] = {}


class Contract(_Strict):
    name: str
    title: str
    #: the built-in FMU that follows it
    builtin: str
    source: str
    equation: str
    equation_notes: str
    sign: str
    #: named sizes (``n: 3``) that ports may use
    sizes: dict[str, int] = {}
    coordinates: tuple[Coordinate, ...]
    ports: tuple[PortSpec, ...]
    state_parameters: tuple[StateParameter, ...] = ()
    probe: Probe

    @model_validator(mode="after")
    def _consistent(self) -> Contract:
        names = [p.name for p in self.ports]
        for p in (*self.ports, *self.state_parameters):
            if isinstance(p.size, str) and p.size not in self.sizes:
                raise ValueError(f"port '{p.name}': size '{p.size}' is not in sizes "
                                 f"({', '.join(self.sizes) or 'none'})")
        for what in ("input", "position", "velocity"):
            if getattr(self.probe, what) not in names:
                raise ValueError(f"probe.{what}: '{getattr(self.probe, what)}' is not a port "
                                 f"({', '.join(names)})")
        n_q = self.size_of(self.port(self.probe.position).size)
        if len(self.coordinates) != n_q:
            raise ValueError(f"{len(self.coordinates)} coordinates for a position port of "
                             f"{n_q} elements")
        return self

    def port(self, name: str) -> PortSpec:
        return next(p for p in self.ports if p.name == name)

    def size_of(self, size: int | str | None, sizes: dict[str, int] | None = None) -> int:
        """Number of elements of a port of ``size`` (a scalar counts 1)."""
        if size is None:
            return 1
        if isinstance(size, str):
            return {**self.sizes, **(sizes or {})}[size]
        return size


def load_contract(path: str | Path) -> Contract:
    """Read one contract file; errors name the file and the field."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
        return Contract.model_validate(data)
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{path}: cannot read the contract: {exc}") from exc
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(x) for x in e['loc']) or '(top)'}: {e['msg']}"
                             for e in exc.errors())
        raise ScenarioError(f"{path}: {problems}") from None


@functools.cache
def contracts(folder: Path = CONTRACT_DIR) -> dict[str, Contract]:
    """Every contract in ``folder``, by name (the file stem must equal the name)."""
    out = {}
    for path in sorted(Path(folder).glob("*.yaml")):
        c = load_contract(path)
        if c.name != path.stem:
            raise ScenarioError(f"{path}: name '{c.name}' differs from the file name")
        out[c.name] = c
    return out


def get_contract(name: str) -> Contract:
    """The contract ``name``; an unknown name lists the known ones."""
    known = contracts()
    if name not in known:
        raise KeyError(f"no contract '{name}'; contracts: {', '.join(known)}")
    return known[name]


@dataclass
class CheckReport:
    fmu: Path
    contract: str
    ok: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.problems

    def render(self) -> str:
        lines = [f"{self.fmu}: contract '{self.contract}': "
                 f"{'fits' if self.passed else 'does NOT fit'}"]
        lines += [f"  ok       {x}" for x in self.ok]
        lines += [f"  PROBLEM  {x}" for x in self.problems]
        lines += [f"  note     {x}" for x in self.notes]
        return "\n".join(lines)


def check_plant(path: str | Path, contract: str = "wrist",
                mapping: dict[str, object] | None = None, step_s: float | None = None,
                seconds: float | None = None, sizes: dict[str, int] | None = None
                ) -> CheckReport:
    """Check the FMU at ``path`` against ``contract``. ``mapping`` is a component's ``map:``
    (cosim/mapping.py): contract port -> the FMU's name, ``-name``, or a list of scalars for a
    vector port (``{"q": ["-ulnar_deg", "flexion_deg"]}``); a key that is not a port of the
    contract raises :class:`~cosim.mapping.MapError`. ``sizes`` overrides the contract's named
    sizes (``{"n": 5}`` for an arm with five active joints); ``step_s`` and ``seconds`` the
    probe's."""
    from .mapping import resolve

    spec = get_contract(contract)
    step_s = spec.probe.step_s if step_s is None else step_s
    seconds = spec.probe.seconds if seconds is None else seconds
    info = FMUInfo.read(path)
    rep = CheckReport(Path(path), contract)
    res = resolve(info.variables, mapping, spec, sizes)
    for port, message in res.missing:
        if port.causality == "parameter":
            rep.notes.append(f"no parameter '{port.name}' ({port.meaning}, {port.unit}): the "
                             "initial state cannot be set by name")
        else:
            (rep.problems if port.required else rep.notes).append(message)
    rep.problems += [message for _, message in res.problems]
    rep.ok += [line for port, line in res.fits if port.causality != "parameter"]
    rep.notes += res.shared()
    probe = spec.probe
    if all(k in res.found for k in (probe.input, probe.position, probe.velocity)):
        _step_response(info, spec, res.portmap, rep, step_s, seconds)
    return rep


def _simulate(info: FMUInfo, pm: PortMap, inp: str | None, probe: float, spec: Contract,
              h: float, n_steps: int, start: dict[str, float]
              ) -> tuple[np.ndarray, np.ndarray] | str:
    """Positions and velocities (contract names and units) over ``n_steps`` with the contract
    input ``inp`` held at ``probe`` (or no input), from the contract parameters ``start``."""
    from .mapped import MappedComponent

    with FMUComponent("plant", info) as fmu:
        fmu.instantiate()
        plant = MappedComponent("plant", fmu, pm)
        for name, value in start.items():
            plant.set_value(name, value)
        plant.connect_inputs([inp] if inp else [])
        plant.initialize()
        pos = [plant.output_names.index(n) for n in expand(spec.probe.position, pm.variables)]
        vel = [plant.output_names.index(n) for n in expand(spec.probe.velocity, pm.variables)]
        qs, vs = [plant.y[pos].copy()], [plant.y[vel].copy()]
        if inp:
            plant.u[:] = probe
        step = plant.stepper()
        for k in range(n_steps):
            step(k * h, h)
            if not np.all(np.isfinite(plant.y)):
                return f"outputs not finite after {k + 1} steps with {inp} = {probe} N.m"
            qs.append(plant.y[pos].copy())
            vs.append(plant.y[vel].copy())
    return np.array(qs), np.array(vs)


def _step_response(info: FMUInfo, spec: Contract, pm: PortMap, rep: CheckReport, h: float,
                   seconds: float) -> None:
    """Probe each coordinate with a small torque; compare with the zero-input response so that
    gravity and passive stiffness (the plant need not start at rest) do not mask the sign."""
    n_steps = round(seconds / h)
    probe, torque = spec.probe, spec.probe.torque_nm
    missing = [n for n in probe.start if n not in pm.parameters]
    if missing:
        rep.notes.append(f"the probe's start {', '.join(missing)} is not in the FMU (map the "
                         "contract's state parameters): those elements start at its defaults")
    start = {n: v for n, v in probe.start.items() if n not in missing}
    free = _simulate(info, pm, None, 0.0, spec, h, n_steps, start)
    if isinstance(free, str):
        rep.problems.append(free)
        return
    q_free, _ = free
    for j, inp in enumerate(expand(probe.input, pm.variables)):
        out = _simulate(info, pm, inp, torque, spec, h, n_steps, start)
        if isinstance(out, str):
            rep.problems.append(out)
            return
        q, v = out
        moved = (q[-1, j] - q_free[-1, j])
        pos = expand(probe.position, pm.variables)[j]
        vel = expand(probe.velocity, pm.variables)[j]
        if moved > 0:
            rep.ok.append(f"+{torque:g} N.m on {inp} moves {pos} by {moved:+.3g} rad more "
                          f"than with no input in {seconds:g} s (positive, as the contract "
                          "says)")
        else:
            rep.problems.append(f"+{torque:g} N.m on {inp} moves {pos} by {moved:+.3g} rad "
                                "relative to no input: the sign is flipped (map it with "
                                "gain: -1) or the input does nothing")
        fd = np.gradient(q[:, j], h)
        scale = max(np.max(np.abs(v[:, j])), 1e-12)
        err = np.max(np.abs(fd[2:-2] - v[2:-2, j])) / scale
        if err < 0.05:
            rep.ok.append(f"{vel} matches d/dt {pos} (max rel. error {err:.2g})")
        else:
            rep.problems.append(f"{vel} differs from d/dt {pos} by {err:.2g} (relative)")
