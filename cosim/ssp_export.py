"""Export a scenario's FMU system as SSP 1.0 (System Structure and Parameterization, the FMI
project's standard for exchanging whole systems): ``exocosim export-ssp SCENARIO OUT.ssp``.

The archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/``:

* one ``ssd:Component`` per FMU component, in the scenario's order, with a connector per Real
  input and output (``ssc:Real`` with the FMU's unit; the units are defined in ``ssd:Units``
  with their SI base units and factor), and the values the plan sets before initialization
  (parameters, start values, the seed and step each FMU gets) as an inline parameter set
  (``ssd:ParameterValues`` / ``ssv:ParameterSet``);
* one ``ssd:Connection`` per scalar connection; a connection that scales (a unit conversion,
  a gain or an offset) carries an ``ssc:LinearTransformation`` with exocosim's factor and
  ``suppressUnitConversion="true"``, so every tool applies the same numbers;
* ``ssd:DefaultExperiment`` with the duration, and libcosim's annotation for the base step
  (``osp:FixedStepAlgorithm``) and each component's period (``osp:StepSizeHint``);
* an annotation ``org.exocosim`` with what SSP has no place for (the scenario's name, seed,
  master algorithm and order, records, events, metrics, report), which only exocosim reads
  back (cosim/ssp_import.py); other tools ignore it.

Refused, with every offender listed (:class:`SSPError`): blocks (Python classes, not FMUs;
pack them as FMUs or leave them out), components seen through a ``map:`` and inputs that
sum several sources (an SSP connection has one source per input and names the FMU's own
variables; connect those instead).
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree

from . import units
from .errors import ExocosimError, UnitError
from .plan import ComponentPlan, Plan

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
EXO = "https://github.com/exocosim/exocosim/ssp"
NSMAP = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "exo": EXO}
#: annotation types: libcosim's, and exocosim's own
OSP_TYPE = "com.opensimulationplatform"
EXO_TYPE = "org.exocosim"
SSD_NAME = "SystemStructure.ssd"
#: scenario fields kept in exocosim's annotation (SSP has no place for them)
KEPT = ("name", "description", "seed", "events", "record", "master", "metrics", "report",
        "study")


class SSPError(ExocosimError, ValueError):
    """A scenario that SSP cannot hold, or an SSP file that cannot be read."""


@dataclass
class ExportReport:
    path: Path
    components: list[str]
    connections: int
    fmus: list[str]
    #: what other SSP tools will not see (kept in exocosim's annotation only)
    notes: list[str] = field(default_factory=list)


def _q(ns: str, tag: str) -> str:
    return f"{{{NSMAP[ns]}}}{tag}"


def _sub(parent: Any, ns: str, tag: str, **attrs: Any) -> Any:
    return etree.SubElement(parent, _q(ns, tag), {k: str(v) for k, v in attrs.items()
                                                  if v is not None})


def refusals(plan: Plan) -> list[str]:
    """One line per component SSP cannot hold (empty: the system exports)."""
    out = []
    for name, cp in plan.components.items():
        inner = getattr(cp, "inner", None) or cp
        spec = plan.scenario.components[name]
        if inner.block is not None:
            cls = inner.block.block_class
            out.append(f"'{name}' is a block ({cls.__module__}.{cls.__qualname__}), not an FMU")
        elif cp.kind == "mapped":
            out.append(f"'{name}' " + ("is seen through a map: (contract ports onto the FMU's "
                                       "names)" if spec.map is not None or spec.contract
                                       else "has inputs that sum several sources"))
        elif cp.fmu_info is None:
            out.append(f"'{name}' ({cp.kind}) is not an FMU")
    return out


def export_ssp(plan: Plan, out: str | Path) -> ExportReport:
    """Write the FMU system of ``plan`` as the SSP archive ``out``."""
    bad = refusals(plan)
    if bad:
        raise SSPError("cannot export to SSP, which holds FMUs connected one source per "
                       "input: " + "; ".join(bad) + ". Pack blocks as FMUs (or leave them "
                       "out), and connect the FMU's own variables instead of a map or a sum")
    out = Path(out)
    resources = _resources(plan)
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=NSMAP,
                         name=plan.scenario.name, version="1.0", generationTool="exocosim")
    system = _sub(root, "ssd", "System", name=plan.scenario.name,
                  description=plan.scenario.description or None)
    elements = _sub(system, "ssd", "Elements")
    used_units: set[str] = set()
    notes: list[str] = []
    for name in plan.scenario.components:
        _component(elements, plan, plan.components[name], resources[name], used_units, notes)
    connections = _sub(system, "ssd", "Connections")
    for con in plan.connections:
        c = _sub(connections, "ssd", "Connection", startElement=con.src,
                 startConnector=con.src_var, endElement=con.dst, endConnector=con.dst_var)
        if con.scale != 1.0 or con.offset != 0.0 or con.src_unit != con.dst_unit:
            c.set("suppressUnitConversion", "true")
        if con.scale != 1.0 or con.offset != 0.0:
            _sub(c, "ssc", "LinearTransformation", factor=repr(con.scale),
                 offset=repr(con.offset))
    if not len(connections):
        system.remove(connections)
    _units_element(root, used_units)
    experiment = _sub(root, "ssd", "DefaultExperiment", startTime="0.0",
                      stopTime=repr(plan.n_ticks * plan.h))
    ann = _sub(_sub(experiment, "ssd", "Annotations"), "ssc", "Annotation", type=OSP_TYPE)
    _sub(_sub(ann, "osp", "Algorithm"), "osp", "FixedStepAlgorithm",
         baseStepSize=repr(plan.h))
    _scenario_annotation(root, plan, notes)
    xml = etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_NAME, xml)
        for arc, src in sorted(set((a, str(p)) for a, p in _files(plan, resources))):
            z.write(src, arc)
    return ExportReport(out, list(plan.scenario.components), len(plan.connections),
                        sorted(set(resources.values())), notes)


def _resources(plan: Plan) -> dict[str, str]:
    """Component -> its FMU's path in the archive (one file per distinct FMU)."""
    by_hash: dict[str, str] = {}
    taken: set[str] = set()
    out = {}
    for name, cp in plan.components.items():
        info = cp.fmu_info
        digest = info.sha256 or hashlib.sha256(Path(info.path).read_bytes()).hexdigest()
        if digest not in by_hash:
            stem = info.model_name or Path(info.path).stem
            arc, k = f"resources/{stem}.fmu", 1
            while arc in taken:
                k += 1
                arc = f"resources/{stem}-{k}.fmu"
            taken.add(arc)
            by_hash[digest] = arc
        out[name] = by_hash[digest]
    return out


def _files(plan: Plan, resources: dict[str, str]) -> list[tuple[str, Path]]:
    return [(resources[n], Path(cp.fmu_info.path)) for n, cp in plan.components.items()]


def _unit(unit: str | None, used: set[str]) -> str | None:
    if unit is None:
        return None
    try:
        units.si(unit)
    except UnitError:
        return None              # not defined here: left off the connector
    used.add(unit)
    return unit


def _component(parent: Any, plan: Plan, cp: ComponentPlan, source: str, used: set[str],
               notes: list[str]) -> None:
    comp = _sub(parent, "ssd", "Component", name=cp.name, source=source,
                type="application/x-fmu-sharedlibrary")
    conns = _sub(comp, "ssd", "Connectors")
    for kind, names in (("input", cp.input_names), ("output", cp.output_names)):
        for n in names:
            c = _sub(conns, "ssd", "Connector", name=n, kind=kind)
            _sub(c, "ssc", "Real", unit=_unit(cp.variables[n].unit, used))
    if not len(conns):
        comp.remove(conns)
    if cp.start_values:
        values = _sub(_sub(_sub(comp, "ssd", "ParameterBindings"), "ssd", "ParameterBinding"),
                      "ssd", "ParameterValues")
        pset = _sub(values, "ssv", "ParameterSet", version="1.0", name=cp.name)
        params = _sub(pset, "ssv", "Parameters")
        for n, value in cp.start_values.items():
            _parameter(_sub(params, "ssv", "Parameter", name=n), cp.variables[n], value, used)
    anns = _sub(comp, "ssd", "Annotations")
    _sub(_sub(anns, "ssc", "Annotation", type=OSP_TYPE), "osp", "StepSizeHint",
         value=repr(cp.period_s))
    spec = plan.scenario.components[cp.name]
    _sub(_sub(anns, "ssc", "Annotation", type=EXO_TYPE), "exo", "Component",
         period=repr(cp.period_s), logging="true" if spec.logging else None)


def _parameter(p: Any, var: Any, value: Any, used: set[str]) -> None:
    if var.type == "Real":
        _sub(p, "ssv", "Real", value=repr(float(value)), unit=_unit(var.unit, used))
    elif var.type == "Integer":
        _sub(p, "ssv", "Integer", value=int(value))
    elif var.type == "Boolean":
        _sub(p, "ssv", "Boolean", value="true" if value else "false")
    else:
        _sub(p, "ssv", "String", value=str(value))


def _units_element(root: Any, used: set[str]) -> None:
    if not used:
        return
    from fmus.fmi_units import base_units

    defs = _sub(root, "ssd", "Units")
    for name in sorted(used):
        si, f = units.si(name)
        try:
            exps = base_units(si)
        except ExocosimError:
            exps = {}                         # a count: no SI base unit
        attrs = {k: str(v) for k, v in exps.items()}
        if f != 1.0:
            attrs["factor"] = repr(f)
        _sub(_sub(defs, "ssc", "Unit", name=name), "ssc", "BaseUnit", **attrs)


def _scenario_annotation(root: Any, plan: Plan, notes: list[str]) -> None:
    """What only exocosim reads back: the scenario's fields that SSP has no place for."""
    data = plan.scenario.model_dump(mode="json", by_alias=True, include=set(KEPT))
    if plan.events:
        notes.append(f"{len(plan.scenario.events)} event(s): kept for exocosim only; other "
                     "SSP tools run without them")
    ann = _sub(_sub(root, "ssd", "Annotations"), "ssc", "Annotation", type=EXO_TYPE)
    _sub(ann, "exo", "Scenario").text = json.dumps(data, indent=1)
