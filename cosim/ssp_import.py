"""Read an SSP archive (or a bare ``.ssd``) as scenario data: ``exocosim run X.ssp``,
``exocosim validate X.ssp`` and ``include: X.ssp`` in a scenario YAML.

:func:`read_ssp` returns plain scenario data and, per field, the file and line it came from
(like the YAML reader in cosim/scenario.py), so the SSP then goes through every check a
scenario gets (schema, names, causality, units, rates, wiring) with problems located in
``X.ssp[SystemStructure.ssd]:LINE``. Checked here, before that: the SSD against the SSP 1.0
schema (the XSDs that fmpy ships), that each component is an FMU inside the archive (or a
file next to it), and that each connector exists in its FMU with the same causality and unit.

Read: ``ssd:Component`` (FMU, its inline or ``.ssv`` parameter sets, libcosim's
``osp:StepSizeHint`` as its period), ``ssd:Connection`` (``ssc:LinearTransformation`` as gain
and offset; ``suppressUnitConversion="true"`` as ``units: ignore``), ``ssd:DefaultExperiment``
(start 0, ``stopTime`` the duration; libcosim's ``osp:FixedStepAlgorithm`` the base step),
and exocosim's own annotation (cosim/ssp_export.py) for what SSP has no place for. Refused
with a located message: nested systems, connections to system connectors, transformations
other than linear, parameter mappings, and components that are not FMUs.

The archive is unpacked once into a cache folder named by its SHA-256 (``$EXOCOSIM_CACHE`` or
``~/.cache/exocosim``, subfolder ``ssp``); the scenario's FMU paths point there.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from lxml import etree

from .errors import Problem, ScenarioError
from .ssp_export import EXO_TYPE, NSMAP, OSP_TYPE, SSD_NAME

_KINDS = {"input": "input", "output": "output", "parameter": "parameter",
          "calculatedParameter": "calculatedParameter", "inout": "input"}


def cache_root() -> Path:
    return Path(os.environ.get("EXOCOSIM_CACHE") or Path.home() / ".cache" / "exocosim") / "ssp"


def unpack(path: Path) -> Path:
    """The folder holding the archive's files (unpacked once, by content hash)."""
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:20]
    except OSError as exc:
        raise ScenarioError(Problem(str(path), None, "", f"cannot read: {exc}")) from None
    folder = cache_root() / digest
    if (folder / ".complete").exists():
        return folder
    try:
        with zipfile.ZipFile(path) as z:
            for member in z.namelist():
                target = (folder / member).resolve()
                if not str(target).startswith(str(folder.resolve())):
                    raise ScenarioError(Problem(str(path), None, "", f"archive member "
                                                f"'{member}' points outside the archive"))
            z.extractall(folder)
    except zipfile.BadZipFile as exc:
        raise ScenarioError(Problem(str(path), None, "", f"not an SSP archive (a zip with "
                                    f"{SSD_NAME}): {exc}")) from None
    (folder / ".complete").write_text(str(path))
    return folder


def _q(ns: str, tag: str) -> str:
    return f"{{{NSMAP[ns]}}}{tag}"


class _Reader:
    def __init__(self, ssp: Path, folder: Path, ssd: Path):
        self.ssp, self.folder, self.ssd = ssp, folder, ssd
        self.label = f"{ssp}[{ssd.name}]" if ssp != ssd else str(ssd)
        self.problems: list[Problem] = []
        self.where: dict[tuple, tuple[str, int | None]] = {}
        self.variables: dict[str, dict[str, Any]] = {}     # per component, its FMU's

    def problem(self, line: int | None, fieldpath: str, message: str) -> None:
        self.problems.append(Problem(self.label, line, fieldpath, message))

    def at(self, path: tuple, el: Any) -> None:
        self.where[path] = (self.label, el.sourceline)

    # -- the document ------------------------------------------------------------------------
    def parse(self) -> Any:
        if not self.ssd.is_file():
            raise ScenarioError(Problem(str(self.ssp), None, "", f"no {SSD_NAME} in the "
                                        "archive: not an SSP file"))
        try:
            tree = etree.parse(str(self.ssd))
        except etree.XMLSyntaxError as exc:
            raise ScenarioError(Problem(self.label, exc.lineno, "", f"XML syntax error: "
                                        f"{exc.msg}")) from None
        schema = _schema()
        if schema is not None and not schema.validate(tree):
            for err in schema.error_log:
                self.problem(err.line, "", f"not valid SSP 1.0: {err.message}")
            raise ScenarioError(self.problems)
        return tree.getroot()

    def read(self) -> dict[str, Any]:
        root = self.parse()
        self.where[()] = (self.label, root.sourceline)
        data: dict[str, Any] = {"name": root.get("name")}
        self.at(("name",), root)
        kept = self._kept(root)
        data.update(kept)
        self._experiment(root, data)
        system = root.find(_q("ssd", "System"))
        data["components"] = {}
        elements = system.find(_q("ssd", "Elements"))
        for el in (elements if elements is not None else []):
            self._element(el, data["components"])
        data["connections"] = []
        cons = system.find(_q("ssd", "Connections"))
        for con in (cons if cons is not None else []):
            self._connection(con, data)
        if self.problems:
            raise ScenarioError(self.problems)
        return data

    def _kept(self, root: Any) -> dict[str, Any]:
        for ann in root.iterfind(f"{_q('ssd', 'Annotations')}/{_q('ssc', 'Annotation')}"):
            node = ann.find(_q("exo", "Scenario"))
            if ann.get("type") == EXO_TYPE and node is not None:
                try:
                    kept = json.loads(node.text or "{}")
                except json.JSONDecodeError as exc:
                    self.problem(node.sourceline, "", f"exocosim annotation: {exc}")
                    return {}
                kept = {k: v for k, v in kept.items() if v is not None}
                for k in kept:
                    self.at((k,), node)
                return kept
        return {}

    def _experiment(self, root: Any, data: dict[str, Any]) -> None:
        exp = root.find(_q("ssd", "DefaultExperiment"))
        if exp is None or exp.get("stopTime") is None:
            self.problem((exp if exp is not None else root).sourceline, "duration",
                         "the SSP gives no ssd:DefaultExperiment stopTime, which is the "
                         "run's duration; add it (or include this SSP from a YAML that sets "
                         "duration)")
            return
        start = float(exp.get("startTime", "0"))
        if start != 0.0:
            self.problem(exp.sourceline, "duration", f"startTime {start:g} s: exocosim runs "
                         "start at t = 0")
        data["duration"] = float(exp.get("stopTime")) - start
        self.at(("duration",), exp)
        step = exp.find(f".//{_q('osp', 'FixedStepAlgorithm')}")
        if step is not None and step.get("baseStepSize"):
            data["step"] = float(step.get("baseStepSize"))
            self.at(("step",), step)

    # -- components --------------------------------------------------------------------------
    def _element(self, el: Any, comps: dict[str, Any]) -> None:
        name = el.get("name")
        if el.tag != _q("ssd", "Component"):
            what = etree.QName(el).localname
            self.problem(el.sourceline, f"components.{name}", f"'{name}' is an ssd:{what}; "
                         "exocosim reads flat systems of FMU components")
            return
        path = ("components", name)
        self.at(path, el)
        kind = el.get("type", "application/x-fmu-sharedlibrary")
        if kind != "application/x-fmu-sharedlibrary":
            self.problem(el.sourceline, f"components.{name}", f"component type '{kind}' is "
                         "not an FMU (application/x-fmu-sharedlibrary)")
            return
        fmu = self._source(el, name)
        if fmu is None:
            return
        spec: dict[str, Any] = {"fmu": str(fmu)}
        self.at(path + ("fmu",), el)
        self._annotations(el, spec, path)
        params = self._parameters(el, path)
        if params:
            spec["parameters"] = params
        comps[name] = spec
        from .fmu import FMUInfo

        try:
            self.variables[name] = FMUInfo.read(fmu).variables
        except ScenarioError:
            raise
        except Exception:  # noqa: BLE001 - reported by the plan, located at the component
            return
        self._connectors(el, name, fmu)

    def _source(self, el: Any, name: str) -> Path | None:
        src = el.get("source", "")
        url = urlparse(src)
        if url.scheme in ("", "file"):
            p = Path(unquote(url.path)) if url.scheme == "file" else Path(src)
            p = p if p.is_absolute() else self.folder / p
            if p.is_file():
                return p
            self.problem(el.sourceline, f"components.{name}.source", f"FMU '{src}' is not in "
                         "the archive")
            return None
        self.problem(el.sourceline, f"components.{name}.source", f"source '{src}': only FMUs "
                     "in the archive or file: paths are read")
        return None

    def _annotations(self, el: Any, spec: dict[str, Any], path: tuple) -> None:
        anns = el.find(_q("ssd", "Annotations"))
        for ann in (anns if anns is not None else []):
            hint = ann.find(_q("osp", "StepSizeHint"))
            own = ann.find(_q("exo", "Component"))
            if ann.get("type") == OSP_TYPE and hint is not None and "period" not in spec:
                spec["period"] = float(hint.get("value"))
                self.at(path + ("period",), hint)
            if ann.get("type") == EXO_TYPE and own is not None:
                if own.get("period"):
                    spec["period"] = float(own.get("period"))
                    self.at(path + ("period",), own)
                if own.get("logging") == "true":
                    spec["logging"] = True

    def _parameters(self, el: Any, path: tuple) -> dict[str, Any]:
        out: dict[str, Any] = {}
        bindings = el.find(_q("ssd", "ParameterBindings"))
        for b in (bindings if bindings is not None else []):
            where = f"{'.'.join(path)}.parameters"
            if b.find(_q("ssd", "ParameterMapping")) is not None:
                self.problem(b.sourceline, where, "parameter mappings (ssd:ParameterMapping) "
                             "are not read; give the values directly")
            prefix = b.get("prefix", "")
            if b.get("source"):
                pset = self._ssv(b, where)
            else:
                pset = b.find(f"{_q('ssd', 'ParameterValues')}/{_q('ssv', 'ParameterSet')}")
            if pset is None:
                continue
            for p in pset.iterfind(f"{_q('ssv', 'Parameters')}/{_q('ssv', 'Parameter')}"):
                value = _value(p)
                if value is not None:
                    out[prefix + p.get("name")] = value
                    self.at(path + ("parameters", prefix + p.get("name")), p)
        return out

    def _ssv(self, binding: Any, where: str) -> Any:
        ssv = self.folder / binding.get("source")
        try:
            root = etree.parse(str(ssv)).getroot()
        except (OSError, etree.XMLSyntaxError) as exc:
            self.problem(binding.sourceline, where, f"parameter file "
                         f"'{binding.get('source')}': {exc}")
            return None
        return root

    def _connectors(self, el: Any, name: str, fmu: Path) -> None:
        conns = el.find(_q("ssd", "Connectors"))
        variables = self.variables[name]
        for c in (conns if conns is not None else []):
            cname, kind = c.get("name"), c.get("kind")
            where = f"components.{name}.connectors.{cname}"
            var = variables.get(cname)
            if var is None:
                self.problem(c.sourceline, where, f"connector '{cname}' is not a variable of "
                             f"the FMU {fmu.name}")
                continue
            if _KINDS.get(kind) != var.causality and not (
                    kind == "parameter" and var.causality in ("parameter", "input")):
                self.problem(c.sourceline, where, f"connector '{cname}' is kind '{kind}', the "
                             f"FMU's variable has causality '{var.causality}'")
            real = c.find(_q("ssc", "Real"))
            unit = real.get("unit") if real is not None else None
            if unit is not None and var.unit is not None and unit != var.unit:
                self.problem(c.sourceline, where, f"connector '{cname}' declares unit "
                             f"'{unit}', the FMU's variable is in '{var.unit}'")

    # -- connections -------------------------------------------------------------------------
    def _connection(self, con: Any, data: dict[str, Any]) -> None:
        i = len(data["connections"])
        se, sc = con.get("startElement"), con.get("startConnector")
        ee, ec = con.get("endElement"), con.get("endConnector")
        if se is None or ee is None:
            self.problem(con.sourceline, f"connections.{i}", "a connection to the system's own "
                         "connectors: exocosim reads flat systems (connect components)")
            return
        if self._kind(se, sc) == "input" and self._kind(ee, ec) == "output":
            (se, sc), (ee, ec) = (ee, ec), (se, sc)        # start/end carry no direction
        spec: dict[str, Any] = {"from": f"{se}.{sc}", "to": f"{ee}.{ec}"}
        for child in con:
            tag = etree.QName(child).localname
            if tag == "LinearTransformation":
                spec["gain"] = float(child.get("factor", "1.0"))
                spec["offset"] = float(child.get("offset", "0.0"))
            elif tag not in ("ConnectionGeometry", "Annotations"):
                self.problem(child.sourceline, f"connections.{i}", f"ssc:{tag} is not read; "
                             "exocosim connections take a linear transformation only")
        if con.get("suppressUnitConversion") in ("true", "1"):
            spec["units"] = "ignore"
        data["connections"].append(spec)
        self.at(("connections", i), con)

    def _kind(self, element: str, connector: str) -> str | None:
        var = self.variables.get(element, {}).get(connector)
        return var.causality if var is not None else None


def _value(p: Any) -> Any:
    for child in p:
        tag = etree.QName(child).localname
        raw = child.get("value")
        if tag == "Real":
            unit = child.get("unit")
            return f"{raw} {unit}" if unit else float(raw)
        if tag == "Integer":
            return int(raw)
        if tag == "Boolean":
            return raw.strip().lower() in ("true", "1")
        if tag in ("String", "Enumeration"):
            return raw
    return None


def _schema() -> Any:
    """SSP 1.0's SystemStructureDescription schema (as fmpy ships it), or None."""
    try:
        import fmpy.ssp

        path = Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureDescription.xsd"
        return etree.XMLSchema(file=str(path))
    except (ImportError, OSError, etree.XMLSchemaParseError):
        return None


def read_ssp(path: str | Path) -> tuple[dict[str, Any], dict[tuple, tuple[str, int | None]]]:
    """Scenario data from the SSP archive (or ``.ssd`` file) ``path`` and where each field
    came from. Raises ScenarioError listing every problem found."""
    path = Path(path).resolve()
    if path.suffix.lower() == ".ssd":
        reader = _Reader(path, path.parent, path)
    else:
        folder = unpack(path)
        reader = _Reader(path, folder, folder / SSD_NAME)
    data = reader.read()
    return data, reader.where
