"""What the master knows of an FMU before instantiating it: the model description, read once.

:meth:`FMUInfo.read` turns a ``.fmu`` into plain records (:class:`Variable`, one per scalar
or array element) and refuses, with the file named, what cannot run here: FMI 1.0, an FMU
with neither a co-simulation nor a model-exchange interface (Scheduled Execution only), and
(:meth:`FMUInfo.check_runnable`) an FMU without a binary for this platform.

Types keep their FMI names (``Float32``, ``Int8``, ``Real``, ``Enumeration`` ...); the
connection rules and the dtypes read :data:`cosim.signal_types.KIND`. FMI 3 arrays
(FMI 3.0 section 2.4.7.1.3) are expanded into elements ``name[i]`` (``name[i,j]`` for two
dimensions and more, row-major as FMI 3 serialises them); a dimension given by a structural
parameter takes that parameter's value: its start value in :meth:`read`, the scenario's value
in :meth:`resolve`, which the plan calls once the parameters are known.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import logging
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FMUFileError
from .signal_types import KIND, SIGNAL_KINDS, parse_start

log = logging.getLogger(__name__)


@dataclass
class Variable:
    """One scalar (or one element of an FMI 3 array) of an FMU or a block, as the master sees
    it."""

    name: str
    vr: int
    #: the FMI type name (Float64, Int16, Real, Enumeration ...); blocks: Real or Parameter
    type: str
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    start: Any
    description: str = ""
    #: position inside an FMI 3 array (0 for scalars) and the array's total length
    index: int = 0
    length: int = 1
    array: str | None = None
    #: names of inputs this output depends on directly (None: unknown = all inputs)
    depends_on: list[str] | None = None
    #: declared bounds (the variable's or its declared type's), None when not declared
    min: float | None = None
    max: float | None = None
    #: Enumeration items: name -> value
    items: dict[str, int] | None = None

    @property
    def kind(self) -> str:
        """Real, Integer, Enumeration, Boolean, String, Binary, Clock (or Parameter: a block's
        field)."""
        return KIND.get(self.type, self.type)


@dataclass(frozen=True)
class _ArraySpec:
    """An FMI 3 array as declared: its dimensions are fixed numbers or structural parameters
    (value references)."""

    base_name: str
    base: dict[str, Any]
    dims: tuple[tuple[int | None, int | None], ...]  # (fixed size, or vr of the parameter)
    start: str | None
    order: int  # position among the model variables


@dataclass
class FMUInfo:
    """What the master needs of a model description, read once."""

    path: Path
    fmi_version: str
    model_name: str
    #: model identifiers per interface: "cs" and/or "me"
    identifiers: dict[str, str]
    guid: str
    description: str
    generation_tool: str
    variables: dict[str, Variable] = field(default_factory=dict)
    can_handle_variable_step: bool = True
    default_step: float | None = None
    default_tolerance: float | None = None
    #: ME: number of continuous states and event indicators as declared (FMI 2; FMI 3 asks
    #: the instance), and whether completedIntegratorStep must be called
    n_states: int = 0
    n_event_indicators: int = 0
    needs_completed_integrator_step: bool = True
    #: folders under binaries/ in the archive, and whether it ships sources/
    platforms: tuple[str, ...] = ()
    has_sources: bool = False
    #: SHA-256 of the .fmu file as it was read (for the run record)
    sha256: str = ""
    #: FMI 3 arrays: name -> (shape, each dimension as declared: a number or the name of its
    #: structural parameter)
    array_shapes: dict[str, tuple[tuple[int, ...], tuple[str, ...]]] = field(
        default_factory=dict)
    _arrays: list[_ArraySpec] = field(default_factory=list, repr=False)
    _scalars: list[tuple[int, Variable]] = field(default_factory=list, repr=False)
    _outputs: list[tuple[int, list[str] | None]] = field(default_factory=list, repr=False)

    # -- reading -----------------------------------------------------------------------------
    @classmethod
    def read(cls, path: str | Path) -> FMUInfo:
        from fmpy import read_model_description

        path = Path(path)
        if not path.is_file():
            raise FMUFileError(f"{path}: no such FMU file")
        try:
            md = read_model_description(str(path), validate=False)
            with zipfile.ZipFile(path) as zf:
                names = zf.namelist()
        except (zipfile.BadZipFile, KeyError, OSError) as exc:
            raise FMUFileError(f"{path}: not an FMU (an FMU is a zip archive with a "
                               f"modelDescription.xml): {exc}") from None
        except Exception as exc:  # noqa: BLE001 - lxml and fmpy raise many kinds
            raise FMUFileError(f"{path}: cannot read its modelDescription.xml: "
                               f"{type(exc).__name__}: {exc}") from None
        version = str(md.fmiVersion or "")
        if not (version.startswith("2") or version.startswith("3")):
            raise FMUFileError(f"{path}: an FMI {version or '?'} FMU; exocosim runs FMI 2.0 "
                               "and 3.0 FMUs (export the model again as FMI 2.0 or 3.0; most "
                               "tools that wrote FMI 1.0 can)")
        fmi3 = version.startswith("3")
        ids = {k: v.modelIdentifier for k, v in (("cs", md.coSimulation),
                                                  ("me", md.modelExchange)) if v is not None}
        if not ids:
            what = ("Scheduled Execution only" if getattr(md, "scheduledExecution", None)
                    is not None else "no interface")
            raise FMUFileError(f"{path}: the FMU has {what}; exocosim runs co-simulation and "
                               "model-exchange FMUs (FMI 3.0 Scheduled Execution needs a "
                               "scheduler of clocked partitions, which exocosim does not "
                               "have)")
        de = md.defaultExperiment
        info = cls(
            path=path, fmi_version="3.0" if fmi3 else "2.0", model_name=md.modelName or "",
            identifiers=ids, guid=md.instantiationToken if fmi3 else md.guid,
            description=md.description or "", generation_tool=md.generationTool or "",
            can_handle_variable_step=bool(md.coSimulation is None or
                                          md.coSimulation.canHandleVariableCommunicationStepSize),
            default_step=float(de.stepSize) if de and de.stepSize else None,
            default_tolerance=float(de.tolerance) if de and de.tolerance else None,
            n_states=int(md.numberOfContinuousStates or 0),
            n_event_indicators=int(md.numberOfEventIndicators or 0),
            needs_completed_integrator_step=bool(
                md.modelExchange is None or md.modelExchange.needsCompletedIntegratorStep),
            platforms=tuple(sorted({n.split("/")[1] for n in names
                                    if n.startswith("binaries/") and n.count("/") >= 2
                                    and n.split("/")[1]})),
            has_sources=any(n.startswith("sources/") and n.endswith((".c", ".cpp"))
                            for n in names),
            sha256=hashlib.sha256(path.read_bytes()).hexdigest(),
        )
        for order, mv in enumerate(md.modelVariables):
            info._declare(mv, fmi3, order)
        # direct feedthrough, FMI 2.0 section 2.2.8 / FMI 3.0 section 2.4.8
        info._outputs = [(u.variable.valueReference,
                          None if u.dependencies is None else [d.name for d in u.dependencies])
                         for u in md.outputs]
        return info.resolve({})

    def _declare(self, mv: Any, fmi3: bool, order: int) -> None:
        dt = mv.declaredType
        unit = mv.unit or (dt.unit if dt is not None else None)
        items = ({it.name: int(it.value) for it in dt.items}
                 if mv.type == "Enumeration" and dt is not None and dt.items else None)
        base = dict(vr=mv.valueReference, type=mv.type, causality=mv.causality,
                    variability=mv.variability, initial=mv.initial, unit=unit,
                    description=mv.description or "",
                    min=_bound(mv.min, dt.min if dt is not None else None),
                    max=_bound(mv.max, dt.max if dt is not None else None), items=items)
        if mv.type == "Enumeration" and items and base["min"] is None:
            base["min"], base["max"] = min(items.values()), max(items.values())
        dims = getattr(mv, "dimensions", None) or []
        if fmi3 and dims:
            spec = tuple((int(d.start), None) if d.start is not None
                         else (None, int(d.valueReference)) for d in dims)
            self._arrays.append(_ArraySpec(mv.name, base, spec, mv.start, order))
            return
        self._scalars.append((order, Variable(name=mv.name,
                                              start=parse_start(mv.start, mv.type), **base)))

    def resolve(self, structural: dict[str, Any]) -> FMUInfo:
        """A copy whose arrays have the sizes that the structural parameters ``structural``
        (name -> value; the others keep their start values) give them."""
        scalars = {v.vr: v for _, v in self._scalars}
        by_name = {v.name: v for v in scalars.values()}
        unknown = [n for n in structural if n not in by_name]
        if unknown:
            raise FMUFileError(f"{self.path}: no structural parameter {', '.join(unknown)}")
        placed: list[tuple[int, list[Variable]]] = [(o, [v]) for o, v in self._scalars]
        shapes = {}
        for arr in self._arrays:
            shape, named = [], []
            for fixed, vr in arr.dims:
                if fixed is not None:
                    shape.append(fixed)
                    named.append(str(fixed))
                    continue
                par = scalars.get(vr)
                if par is None:
                    raise FMUFileError(f"{self.path}: array '{arr.base_name}' has a dimension "
                                       f"given by value reference {vr}, which is no scalar "
                                       "variable of the FMU")
                value = structural.get(par.name, par.start)
                shape.append(int(value))
                named.append(par.name)
            shapes[arr.base_name] = (tuple(shape), tuple(named))
            placed.append((arr.order, _elements(arr, shape)))
        variables = {v.name: v for _, vs in sorted(placed, key=lambda p: p[0]) for v in vs}
        for vr, deps in self._outputs:
            for var in variables.values():
                if var.vr == vr and var.causality == "output":
                    var.depends_on = deps
        return dataclasses.replace(self, variables=variables, array_shapes=shapes)

    # -- what the master uses ----------------------------------------------------------------
    def check_runnable(self, interface: str) -> None:
        """Raise FMUFileError if this machine cannot load the FMU's ``interface`` ("cs"/"me")."""
        import fmpy

        plat = fmpy.platform_tuple if self.fmi_version == "3.0" else fmpy.platform
        lib = f"binaries/{plat}/{self.identifiers[interface]}{fmpy.sharedLibraryExtension}"
        with zipfile.ZipFile(self.path) as zf:
            if lib in zf.namelist():
                return
        has = ", ".join(self.platforms) or "none"
        src = (" It ships C sources (sources/): compile them for this platform "
               "(fmpy.util.compile_platform_binary) or" if self.has_sources else " Ask")
        raise FMUFileError(f"{self.path}: no binary for this platform ({plat}): {lib} is "
                           f"missing; the FMU has binaries for: {has}.{src} "
                           f"{'ask ' if self.has_sources else ''}its exporter for a {plat} "
                           "binary")

    def signals(self, causality: str) -> list[Variable]:
        """The connectable variables of ``causality`` in buffer order: the float64 type first
        (read straight into the signal vector), then the other numeric types by type, each
        in description order (so one get/set per type covers a contiguous run)."""
        out = [v for v in self.variables.values() if v.causality == causality
               and v.kind in SIGNAL_KINDS]
        f64 = "Float64" if self.fmi_version == "3.0" else "Real"
        types = list(dict.fromkeys([f64, *(v.type for v in out)]))
        return sorted(out, key=lambda v: types.index(v.type))

    def by_causality(self, causality: str, kinds: Iterable[str] = SIGNAL_KINDS
                     ) -> list[Variable]:
        kinds = tuple(kinds)
        return [v for v in self.variables.values() if v.causality == causality
                and v.kind in kinds]

    def structural_parameters(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "structuralParameter"]


def _elements(arr: _ArraySpec, shape: list[int]) -> list[Variable]:
    n = int(np.prod(shape)) if shape else 1
    starts: list[Any] = str(arr.start).split() if arr.start is not None else [None]
    if len(starts) == 1:
        starts = starts * n
    if len(starts) != n:
        log.debug("%s: %d start values for %d elements; elements start at 0",
                    arr.base_name, len(starts), n)
        starts = [None] * n
    out = []
    for i, idx in enumerate(itertools.product(*[range(1, s + 1) for s in shape])):
        suffix = ",".join(map(str, idx))
        out.append(Variable(name=f"{arr.base_name}[{suffix}]",
                            start=parse_start(starts[i], arr.base["type"]), index=i, length=n,
                            array=arr.base_name, **arr.base))
    return out


def _bound(own: Any, declared: Any) -> float | None:
    value = own if own is not None else declared
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):
        return None
