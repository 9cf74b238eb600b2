"""modelDescription.xml (FMI 2.0 and 3.0), buildDescription.xml and the generated C header of
the C signal FMUs, all written from the declarations in :mod:`fmus.signal_spec`.

Value references: 0 is ``time`` (the independent variable), then the variables in the order
of their declaration, the elements of a vector consecutively. Both FMI versions use the same
numbers. Outputs change only in ``doStep``, so they have no direct dependency on inputs at a
communication point (``dependencies=""``); at initialization they depend on everything.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

from fmus.fmi_units import base_units
from fmus.signal_spec import UNITS, FMUSpec, Start, Var

GENERATION_TOOL = "exocosim (fmus/signal_build.py)"
VERSION = "0.1.0"
LOG_CATEGORIES = (
    ("logEvents", "informational messages (only with debug logging on)"),
    ("logStatusWarning", "warnings"),
    ("logStatusError", "errors, such as a bad parameter at initialization"),
)
_C_TYPES = {"Real": "double", "Integer": "int", "Boolean": "int", "String": "char *"}
_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


@dataclass(frozen=True)
class Scalar:
    """One scalar FMI variable of a build: a declared variable's element."""

    vr: int
    name: str
    var: Var
    element: int  # 0-based index in the vector (0 for a scalar)
    start: Start


def scalars(spec: FMUSpec, n: int) -> list[Scalar]:
    out, vr = [], 1
    for v in spec.variables:
        starts = v.starts(n) if v.has_start else [None] * v.length(n)
        for i, (name, start) in enumerate(zip(v.names(n), starts)):
            out.append(Scalar(vr, name, v, i, start))
            vr += 1
    return out


def fmt(value: Start, type_: str) -> str:
    """A start value as XML and C spell it (shortest round-trip repr for floats)."""
    if type_ == "Real":
        return repr(float(value))
    if type_ == "Integer":
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _units(spec: FMUSpec) -> list[str]:
    used = {"s"} | {v.unit for v in spec.variables if v.unit is not None}
    return [u for u in UNITS if u in used] + sorted(used - set(UNITS))


def _base_units(name: str) -> dict[str, int]:
    """SI base-unit exponents: the table of the signal FMUs, else parsed (fmus/fmi_units.py)."""
    return UNITS[name] if name in UNITS else base_units(name)


def _unit_definitions(root: ET.Element, spec: FMUSpec) -> None:
    defs = ET.SubElement(root, "UnitDefinitions")
    for name in _units(spec):
        unit = ET.SubElement(defs, "Unit", name=name)
        if _base_units(name):
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in _base_units(name).items()})


def _common_tail(root: ET.Element, spec: FMUSpec) -> None:
    _unit_definitions(root, spec)
    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=text)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime=repr(spec.default_stop_s),
                  stepSize=repr(spec.default_step_s))


def _bool(b: bool) -> str:
    return "true" if b else "false"


def _initial(v: Var) -> str | None:
    return "calculated" if v.causality in ("output", "local") else None


def _type_attrs(s: Scalar) -> dict[str, str]:
    v = s.var
    attrs: dict[str, str] = {}
    if v.unit is not None:
        attrs["unit"] = v.unit
    if v.min is not None and v.name != "n":
        attrs["min"] = fmt(v.min, v.type)
    if v.max is not None and v.name != "n":
        attrs["max"] = fmt(v.max, v.type)
    if s.start is not None and v.type != "String":
        attrs["start"] = fmt(s.start, v.type)
    return attrs


def _to_text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def model_description_fmi2(spec: FMUSpec, n: int, token: str, source_files: list[str]) -> str:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": spec.name, "guid": token,
        "description": f"{spec.description} Built for n = {n} channels.", "version": VERSION,
        "generationTool": GENERATION_TOOL,
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": _bool(spec.variable_step),
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false", "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for f in source_files:
        ET.SubElement(files, "File", name=f)
    _common_tail(root, spec)
    mv = ET.SubElement(root, "ModelVariables")
    sv = ET.SubElement(mv, "ScalarVariable", name="time", valueReference="0",
                       causality="independent", variability="continuous",
                       description="simulation time")
    ET.SubElement(sv, "Real", unit="s")
    outputs = []
    for index, s in enumerate(scalars(spec, n), start=2):
        attrs = {"name": s.name, "valueReference": str(s.vr), "description": s.var.description,
                 "causality": s.var.causality, "variability": s.var.variability}
        if _initial(s.var):
            attrs["initial"] = _initial(s.var)
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        t = ET.SubElement(sv, s.var.type, _type_attrs(s))
        if s.var.type == "String" and s.start is not None:
            t.set("start", str(s.start))
        if s.var.causality == "output":
            outputs.append(index)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for i in outputs:
        ET.SubElement(outs, "Unknown", index=str(i), dependencies="")
    init = ET.SubElement(ms, "InitialUnknowns")
    for i in outputs:
        ET.SubElement(init, "Unknown", index=str(i))
    return _to_text(root)


def model_description_fmi3(spec: FMUSpec, n: int, token: str) -> str:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": spec.name, "instantiationToken": token,
        "description": f"{spec.description} Built for n = {n} channels.", "version": VERSION,
        "generationTool": GENERATION_TOOL,
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "false",
        "canSerializeFMUState": "false", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": _bool(spec.variable_step),
        "maxOutputDerivativeOrder": "0", "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": "false", "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "false", "providesEvaluateDiscreteStates": "false"})
    _common_tail(root, spec)
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(mv, "Float64", name="time", valueReference="0", causality="independent",
                  variability="continuous", description="simulation time", unit="s")
    outputs = []
    for s in scalars(spec, n):
        attrs = {"name": s.name, "valueReference": str(s.vr), "description": s.var.description,
                 "causality": s.var.causality, "variability": s.var.variability}
        if _initial(s.var):
            attrs["initial"] = _initial(s.var)
        attrs.update(_type_attrs(s))
        el = ET.SubElement(mv, _FMI3_TYPES[s.var.type], attrs)
        if s.var.type == "String" and s.start is not None:
            ET.SubElement(el, "Start", value=str(s.start))
        if s.var.causality == "output":
            outputs.append(s.vr)
    ms = ET.SubElement(root, "ModelStructure")
    for vr in outputs:
        ET.SubElement(ms, "Output", valueReference=str(vr), dependencies="")
    for vr in outputs:
        ET.SubElement(ms, "InitialUnknown", valueReference=str(vr))
    return _to_text(root)


def build_description_fmi3(spec: FMUSpec, n: int, c_files: list[str], cflags: str) -> str:
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    cfg = ET.SubElement(root, "BuildConfiguration", modelIdentifier=spec.name,
                        description=f"{spec.name} with n = {n} channels")
    fs = ET.SubElement(cfg, "SourceFileSet", language="C99", compilerOptions=cflags)
    for f in c_files:
        ET.SubElement(fs, "SourceFile", name=f)
    ET.SubElement(fs, "PreprocessorDefinition", name="N_CH", value=str(n),
                  description="number of channels; must match the generated *_vars.h")
    ET.SubElement(cfg, "Library", name="m", external="true", description="the C math library")
    return _to_text(root)


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_field(v: Var) -> str:
    if v.size is None:
        return f"    {_C_TYPES[v.type]} {v.name};"
    length = "N_CH" if v.size == "n" else str(v.size)
    return f"    {_C_TYPES[v.type]} {v.name}[{length}];"


def _c_ref(v: Var, element: int | str) -> str:
    return f"v->{v.name}" if v.size is None else f"v->{v.name}[{element}]"


def _c_defaults(spec: FMUSpec, n: int) -> list[str]:
    lines = ["    v->time = 0.0;"]
    for v in spec.variables:
        if v.type == "String":
            lines += [f"    free(v->{v.name});",
                      f"    v->{v.name} = util_strdup({_c_string(str(v.starts(n)[0] or ''))});"]
            continue
        starts = v.starts(n) if v.has_start else [0] * v.length(n)
        ctext = [fmt(s, v.type) if v.type != "Boolean" else str(int(bool(s))) for s in starts]
        if v.size is None:
            lines.append(f"    {_c_ref(v, 0)} = {ctext[0]};")
        elif len(set(ctext)) == 1:
            length = "N_CH" if v.size == "n" else str(v.size)
            lines.append(f"    for (int i = 0; i < {length}; i++) {_c_ref(v, 'i')} = {ctext[0]};")
        else:
            lines += [f"    {_c_ref(v, i)} = {c};" for i, c in enumerate(ctext)]
    return lines


def _c_condition(v: Var) -> tuple[str, str]:
    """(C condition on X that must hold, its wording) for a parameter's declared range."""
    conds, words = (["isfinite(X)"] if v.type == "Real" else []), []
    if v.min is not None:
        op = ">" if v.above_min else ">="
        conds.append(f"X {op} {fmt(v.min, v.type)}")
        words.append(f"{op} {fmt(v.min, v.type)}")
    if v.max is not None:
        conds.append(f"X <= {fmt(v.max, v.type)}")
        words.append(f"<= {fmt(v.max, v.type)}")
    return " && ".join(conds), " and ".join(words) or "a finite number"


def _c_checks(spec: FMUSpec) -> list[str]:
    lines = []
    for v in spec.variables:
        if v.causality != "parameter" or v.name == "n" or v.type in ("String", "Boolean"):
            continue
        cond, need = _c_condition(v)
        if not cond:
            continue
        unit = f" {v.unit}" if v.unit not in (None, "1") else ""
        value = "%g" if v.type == "Real" else "%d"
        if v.size is None:
            ref, label, args, loop = f"v->{v.name}", v.name, f"v->{v.name}", ""
        else:
            length = "N_CH" if v.size == "n" else str(v.size)
            ref, label = f"v->{v.name}[i]", f"{v.name}[%d]"
            args, loop = f"i + 1, v->{v.name}[i]", f"for (int i = 0; i < {length}; i++) "
        message = f"parameter {label} = {value}{unit} is out of range: it must be {need}"
        lines += [f"    {loop}if (!({cond.replace('X', ref)})) {{",
                  f'        model_log(env, MS_ERROR, "{message}", {args});',
                  "        bad++;", "    }"]
    return lines


def _c_channel_check() -> list[str]:
    """The check that the structural channel count ``n`` is the one the FMU was built for."""
    return [
        "    if (v->n != N_CH) {",
        '        model_log(env, MS_ERROR, "parameter n = %d: this FMU was built for n = %d '
        "channels. n is structural: request a build with n = %d (a scenario sets n in the "
        "parameters; in Python fmus.registry.builtin_path('%s', n=%d))\", v->n, N_CH, v->n, "
        "MODEL_IDENTIFIER, v->n);",
        "        bad++;", "    }"]


def c_header(spec: FMUSpec, n: int, token: str) -> str:
    """The generated ``<name>_vars.h``: the Vars struct, value-reference table, start values
    and range checks. Included by exactly one C file, the model."""
    guard = f"EXOCOSIM_{spec.name.upper()}_VARS_H"
    vrs = ['    {"time", VT_REAL, CAUS_INDEPENDENT, VAR_CONTINUOUS, offsetof(Vars, time)},']
    for s in scalars(spec, n):
        v = s.var
        off = f"offsetof(Vars, {v.name})"
        if v.size is not None:
            off += f" + {s.element} * sizeof({_C_TYPES[v.type]})"
        vrs.append(f'    {{"{s.name}", VT_{v.type.upper()}, CAUS_{v.causality.upper()}, '
                   f"VAR_{v.variability.upper()}, {off}}},")
    strings = [v.name for v in spec.variables if v.type == "String"]
    lines = [
        f"/* {spec.name}_vars.h: generated by fmus/signal_build.py from fmus/signal_spec.py for",
        f" * n = {n} channels. Do not edit; regenerate instead. */",
        f"#ifndef {guard}", f"#define {guard}", "",
        "#include <math.h>", "#include <stddef.h>", "#include <stdlib.h>", "",
        '#include "model.h"', '#include "util.h"', "",
        "#ifndef N_CH", f"#define N_CH {n}", "#endif", f"#if N_CH != {n}",
        f'#error "{spec.name}_vars.h was generated for N_CH = {n}; regenerate it for another '
        'channel count"', "#endif", "",
        "typedef struct {", "    double time;", *[_c_field(v) for v in spec.variables],
        "} Vars;", "",
        f"const char MODEL_IDENTIFIER[] = {_c_string(spec.name)};",
        f"const char MODEL_TOKEN[] = {_c_string(token)};",
        "const VrInfo MODEL_VRS[] = {", *vrs, "};",
        "const unsigned MODEL_NVR = sizeof MODEL_VRS / sizeof MODEL_VRS[0];", "",
        "/* start values (frees strings set before) */",
        "static void vars_defaults(Vars *v) {", *_c_defaults(spec, n), "}", "",
        "static void vars_free(Vars *v) {",
        *[f"    free(v->{s});\n    v->{s} = NULL;" for s in strings], "    (void)v;", "}", "",
        "/* range checks of the declared parameters; returns the number of problems logged */",
        "static int vars_check(const Vars *v, const ModelEnv *env) {", "    int bad = 0;",
        *(_c_channel_check() if any(v.name == "n" for v in spec.variables) else []),
        *_c_checks(spec), "    (void)env;", "    return bad;", "}", "",
        "#endif", ""]
    return "\n".join(lines)


def documentation_html(spec: FMUSpec, n: int) -> str:
    """documentation/index.html: what the FMU is, and its variables."""
    def esc(text: object) -> str:
        return (str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;"))
    rows = []
    for v in spec.variables:
        start = "" if not v.has_start else esc(", ".join(fmt(s, v.type) for s in
                                                         dict.fromkeys(v.starts(n))))
        rows.append(f"<tr><td>{esc(v.names(n)[0] if v.size is None else v.name + '[i]')}</td>"
                    f"<td>{v.causality}</td><td>{v.type}</td><td>{esc(v.unit or '')}</td>"
                    f"<td>{start}</td><td>{esc(v.description)}</td></tr>")
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" + spec.name +
            "</title></head><body>\n<h1>" + spec.name + f" (n = {n})</h1>\n<p>" +
            esc(spec.description) + "</p>\n<table border=\"1\"><tr><th>variable</th>"
            "<th>causality</th><th>type</th><th>unit</th><th>start</th><th>meaning</th></tr>\n" +
            "\n".join(rows) + "\n</table>\n<p>Sources are in sources/ (see README.txt there)."
            "</p></body></html>\n")
