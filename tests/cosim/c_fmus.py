"""The test FMUs of the FMU adapter: C sources in fmu_src/c, built here for FMI 2.0 and 3.0.

One table per model (:data:`MODELS`) gives the variables; from it come the modelDescription.xml
of each FMI version and the C header ``<model>_vars.h`` (value references, storage slots,
start values, the variable table of the C core), so the XML and the binary cannot disagree.
FMI 2 builds leave out what FMI 2 cannot express (the sized integer types, Float32, Binary,
Clock, arrays). Builds go into pytest's temporary folders; nothing built is committed.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import fmpy

SRC = Path(__file__).parent / "fmu_src" / "c"
INCLUDE = Path(__file__).resolve().parents[2] / "fmus" / "c" / "include"
FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
              "Enumeration": "Enumeration"}
C_TYPES = {"Float64": "T_F64", "Float32": "T_F32", "Int8": "T_I8", "UInt8": "T_U8",
           "Int16": "T_I16", "UInt16": "T_U16", "Int32": "T_I32", "UInt32": "T_U32",
           "Int64": "T_I64", "UInt64": "T_U64", "Boolean": "T_BOOL", "String": "T_STR",
           "Binary": "T_BIN", "Enumeration": "T_ENUM", "Clock": "T_CLOCK"}
MEMBER = {"Float64": "f64", "Float32": "f32", "Int8": "i8", "UInt8": "u8", "Int16": "i16",
          "UInt16": "u16", "Int32": "i32", "UInt32": "u32", "Int64": "i64", "UInt64": "u64",
          "Boolean": "b", "Enumeration": "i64"}
#: largest size of a dimension given by a structural parameter
MAX_DIM = 4


@dataclass
class V:
    name: str
    type: str  # FMI 3 type name
    causality: str
    variability: str = "continuous"
    start: object = None
    initial: str | None = None
    unit: str | None = None
    min: float | None = None
    max: float | None = None
    dims: tuple = ()  # ints or names of structural parameters
    declared: str | None = None
    derivative: str | None = None
    deps: tuple | None = None  # outputs: names of the inputs they depend on


@dataclass
class Model:
    name: str
    variables: list[V]
    versions: tuple = ("2.0", "3.0")
    interfaces: tuple = ("cs", "me")
    enums: dict = field(default_factory=dict)
    n_event_indicators: int = 0


def _types_model() -> Model:
    ints = ["Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"]
    vs = [V("p_f64", "Float64", "parameter", "tunable", 0.5, "exact", unit="m", min=-10,
            max=10),
          V("p_f32", "Float32", "parameter", "tunable", 0.25, "exact"),
          V("p_i8", "Int8", "parameter", "tunable", 3, "exact", min=-100, max=100),
          V("p_u64", "UInt64", "parameter", "tunable", 7, "exact"),
          V("p_i32", "Int32", "parameter", "fixed", 2, "exact", min=0, max=5),
          V("p_bool", "Boolean", "parameter", "tunable", False, "exact"),
          V("p_str", "String", "parameter", "tunable", "abc", "exact"),
          V("p_bin", "Binary", "parameter", "tunable", "0a0b0c", "exact"),
          V("p_enum", "Enumeration", "parameter", "tunable", 2, "exact", declared="Mode"),
          V("c_f64", "Float64", "calculatedParameter", "tunable", None, "calculated"),
          V("u_f64", "Float64", "input", "continuous", 0.0),
          V("u_f32", "Float32", "input", "continuous", 0.0),
          *[V(f"u_{t.lower()}", t, "input", "discrete", 0) for t in ints],
          V("u_bool", "Boolean", "input", "discrete", False),
          V("u_enum", "Enumeration", "input", "discrete", 1, declared="Mode"),
          V("tick", "Clock", "input", "discrete"),
          V("y_f64", "Float64", "output", "continuous", None, "calculated", unit="m",
            deps=("u_f64",)),
          V("y_f32", "Float32", "output", "continuous", None, "calculated", deps=("u_f32",)),
          *[V(f"y_{t.lower()}", t, "output", "discrete", None, "calculated",
              deps=(f"u_{t.lower()}",)) for t in ints],
          V("y_bool", "Boolean", "output", "discrete", None, "calculated", deps=("u_bool",)),
          V("y_enum", "Enumeration", "output", "discrete", None, "calculated",
            declared="Mode", deps=("u_enum",)),
          V("y_strlen", "Int32", "output", "discrete", None, "calculated", deps=()),
          V("y_binsum", "UInt32", "output", "discrete", None, "calculated", deps=()),
          V("y_str", "String", "output", "discrete", None, "calculated", deps=()),
          V("y_count", "Int32", "output", "discrete", None, "calculated", deps=()),
          V("l_f64", "Float64", "local", "continuous", None, "calculated")]
    return Model("types", vs, interfaces=("cs",),
                 enums={"Mode": [("Off", 1), ("Slow", 2), ("Fast", 3)]})


MODELS = {m.name: m for m in [
    _types_model(),
    Model("stopper", [
        V("t_stop", "Float64", "parameter", "fixed", 0.0555, "exact", unit="s"),
        V("rate", "Float64", "parameter", "fixed", 2.0, "exact"),
        V("x", "Float64", "output", "continuous", 0.0, "exact", deps=()),
        V("der_x", "Float64", "local", "continuous", None, "calculated", derivative="x"),
        V("alive", "Boolean", "output", "discrete", None, "calculated", deps=())]),
    Model("statespace", [
        V("n", "UInt64", "structuralParameter", "fixed", 2, "exact"),
        V("m", "UInt64", "structuralParameter", "fixed", 1, "exact"),
        V("r", "UInt64", "structuralParameter", "fixed", 1, "exact"),
        V("A", "Float64", "parameter", "tunable", "0 1 -4 -0.4", "exact", dims=("n", "n")),
        V("B", "Float64", "parameter", "tunable", "0 1", "exact", dims=("n", "m")),
        V("C", "Float64", "parameter", "tunable", "1 0", "exact", dims=("r", "n")),
        V("D", "Float64", "parameter", "tunable", "0", "exact", dims=("r", "m")),
        V("x0", "Float64", "parameter", "fixed", "1 0", "exact", dims=("n",)),
        V("u", "Float64", "input", "continuous", "0", dims=("m",)),
        V("y", "Float64", "output", "continuous", None, "calculated", dims=("r",)),
        V("x", "Float64", "local", "continuous", None, "calculated", dims=("n",))],
        versions=("3.0",), interfaces=("cs",)),
    Model("oscillator", [
        V("k", "Float64", "parameter", "fixed", 40.0, "exact", unit="N/m", min=0.0),
        V("c", "Float64", "parameter", "fixed", 0.8, "exact"),
        V("mass", "Float64", "parameter", "fixed", 1.0, "exact", unit="kg", min=1e-6),
        V("F", "Float64", "input", "continuous", 0.0, unit="N"),
        V("x", "Float64", "output", "continuous", 0.1, "exact", unit="m", deps=()),
        V("der_x", "Float64", "local", "continuous", None, "calculated", derivative="x"),
        V("v", "Float64", "output", "continuous", 0.0, "exact", unit="m/s", deps=()),
        V("der_v", "Float64", "local", "continuous", None, "calculated", derivative="v")],
        interfaces=("me",)),
    Model("bouncer", [
        V("g", "Float64", "parameter", "fixed", 9.81, "exact", unit="m/s2"),
        V("e", "Float64", "parameter", "tunable", 0.7, "exact", min=0.0, max=1.0),
        V("t_kick", "Float64", "parameter", "fixed", 1.5, "exact", unit="s"),
        V("kick", "Float64", "parameter", "fixed", 4.0, "exact", unit="m/s"),
        V("early_at_events", "Boolean", "parameter", "fixed", False, "exact"),
        V("h", "Float64", "output", "continuous", 1.0, "exact", unit="m", deps=()),
        V("der_h", "Float64", "local", "continuous", None, "calculated", derivative="h"),
        V("v", "Float64", "output", "continuous", 0.0, "exact", unit="m/s", deps=()),
        V("der_v", "Float64", "local", "continuous", None, "calculated", derivative="v"),
        V("bounces", "Int32", "output", "discrete", None, "calculated", deps=()),
        V("z1", "Float64", "local", "continuous", None, "calculated")],
        n_event_indicators=1),
]}


def _vars(model: Model, version: str) -> list[V]:
    return [v for v in model.variables if version == "3.0" or (v.type in FMI2_TYPES
                                                               and not v.dims)]


def _vr(model: Model) -> dict[str, int]:
    return {v.name: i + 1 for i, v in enumerate(model.variables)}


def _esc(text: object) -> str:
    return str(text).replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")


def _start_text(v: V) -> str:
    if isinstance(v.start, bool):
        return "true" if v.start else "false"
    return str(v.start)


def _attrs(v: V, vr: int, version: str, vrs: dict[str, int]) -> str:
    a = [f'name="{v.name}"', f'valueReference="{vr}"', f'causality="{v.causality}"']
    if v.type != "Clock":
        a.append(f'variability="{v.variability}"')
    else:
        a.append('intervalVariability="triggered"')
    if v.initial:
        a.append(f'initial="{v.initial}"')
    return " ".join(a)


def _type_attrs(v: V, vrs: dict[str, int]) -> str:
    a = []
    if v.declared:
        a.append(f'declaredType="{v.declared}"')
    if v.start is not None:
        a.append(f'start="{_esc(_start_text(v))}"')
    for key in ("unit", "min", "max"):
        if getattr(v, key) is not None:
            a.append(f'{key}="{getattr(v, key)}"')
    if v.derivative:
        a.append(f'derivative="{vrs[v.derivative]}"')
    return " ".join(a)


def model_description(model: Model, version: str, token: str) -> str:
    vrs = _vr(model)
    variables = _vars(model, version)
    ident = model.name
    lines = []
    if version == "3.0":
        lines.append(f'<fmiModelDescription fmiVersion="3.0" modelName="{ident}" '
                     f'instantiationToken="{token}" generationTool="exocosim tests" '
                     'description="exocosim test FMU">')
        if "me" in model.interfaces:
            lines.append(f'  <ModelExchange modelIdentifier="{ident}"/>')
        if "cs" in model.interfaces:
            lines.append(f'  <CoSimulation modelIdentifier="{ident}" '
                         'canHandleVariableCommunicationStepSize="true" '
                         'canReturnEarlyAfterIntermediateUpdate="false"/>')
    else:
        lines.append(f'<fmiModelDescription fmiVersion="2.0" modelName="{ident}" guid="{token}" '
                     'generationTool="exocosim tests" description="exocosim test FMU" '
                     f'numberOfEventIndicators="{model.n_event_indicators}">')
        if "me" in model.interfaces:
            lines.append(f'  <ModelExchange modelIdentifier="{ident}"/>')
        if "cs" in model.interfaces:
            lines.append(f'  <CoSimulation modelIdentifier="{ident}" '
                         'canHandleVariableCommunicationStepSize="true"/>')
    units = sorted({v.unit for v in variables if v.unit})
    if units:
        lines.append("  <UnitDefinitions>" + "".join(f'<Unit name="{u}"/>' for u in units)
                     + "</UnitDefinitions>")
    if model.enums:
        lines.append("  <TypeDefinitions>")
        for name, items in model.enums.items():
            its = "".join(f'<Item name="{n}" value="{x}"/>' for n, x in items)
            if version == "3.0":
                lines.append(f'    <EnumerationType name="{name}">{its}</EnumerationType>')
            else:
                lines.append(f'    <SimpleType name="{name}"><Enumeration>{its}</Enumeration>'
                             "</SimpleType>")
        lines.append("  </TypeDefinitions>")
    lines.append('  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>')
    lines.append("  <ModelVariables>")
    index = {v.name: i + 2 for i, v in enumerate(variables)}  # FMI 2: 1-based, time is 1
    if version == "3.0":
        lines.append('    <Float64 name="time" valueReference="0" causality="independent" '
                     'variability="continuous"/>')
    else:
        lines.append('    <ScalarVariable name="time" valueReference="0" '
                     'causality="independent" variability="continuous"><Real/></ScalarVariable>')
    for v in variables:
        if version == "3.0":
            dims = "".join(f'<Dimension start="{d}"/>' if isinstance(d, int)
                           else f'<Dimension valueReference="{vrs[d]}"/>' for d in v.dims)
            child = dims
            if v.type in ("String", "Binary") and v.start is not None:
                child += f'<Start value="{_esc(v.start)}"/>'
                v = V(**{**v.__dict__, "start": None})
            body = f"    <{v.type} {_attrs(v, vrs[v.name], version, vrs)} {_type_attrs(v, vrs)}"
            lines.append(body + (f">{child}</{v.type}>" if child else "/>"))
        else:
            lines.append(f"    <ScalarVariable {_attrs(v, vrs[v.name], version, vrs)}>"
                         f"<{FMI2_TYPES[v.type]} {_type_attrs_fmi2(v, index)}/></ScalarVariable>")
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    lines += _structure(model, variables, version, vrs, index)
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + "\n".join(lines) + "\n"


def _type_attrs_fmi2(v: V, index: dict[str, int]) -> str:
    return _type_attrs(v, index)  # FMI 2 names the state by its 1-based index


def _structure(model: Model, variables: list[V], version: str, vrs: dict[str, int],
               index: dict[str, int]) -> list[str]:
    out = []
    names = {v.name for v in variables}
    for v in variables:
        if v.causality != "output":
            continue
        deps = v.deps
        if deps is not None:
            deps = [d for d in deps if d in names]
        if version == "3.0":
            d = "" if deps is None else f' dependencies="{" ".join(str(vrs[x]) for x in deps)}"'
            out.append(f'    <Output valueReference="{vrs[v.name]}"{d}/>')
    if version == "2.0":
        outs = [v for v in variables if v.causality == "output"]
        out.append("    <Outputs>" + "".join(
            f'<Unknown index="{index[v.name]}" dependencies='
            f'"{" ".join(str(index[x]) for x in (v.deps or ()) if x in names)}"/>'
            for v in outs) + "</Outputs>")
        ders = [v for v in variables if v.derivative]
        if ders:
            out.append("    <Derivatives>" + "".join(f'<Unknown index="{index[v.name]}"/>'
                                                     for v in ders) + "</Derivatives>")
        init = [v for v in variables if _initial_unknown(v)]
        if init:
            out.append("    <InitialUnknowns>" + "".join(f'<Unknown index="{index[v.name]}"/>'
                                                         for v in init) + "</InitialUnknowns>")
    else:
        out += [f'    <ContinuousStateDerivative valueReference="{vrs[v.name]}"/>'
                for v in variables if v.derivative]
        out += [f'    <InitialUnknown valueReference="{vrs[v.name]}"/>'
                for v in variables if _initial_unknown(v)]
        out += [f'    <EventIndicator valueReference="{vrs[f"z{i + 1}"]}"/>'
                for i in range(model.n_event_indicators)]
    return out


def _initial_unknown(v: V) -> bool:
    return v.initial == "calculated" and (v.causality in ("output", "calculatedParameter")
                                          or v.derivative is not None)


def c_header(model: Model, version: str, token: str) -> str:
    vrs = _vr(model)
    exposed = {v.name for v in _vars(model, version)}
    slot = {"num": 0, "str": 0}
    defs, starts, table = [], [], []
    for v in model.variables:
        kind = "str" if v.type in ("String", "Binary") else "num"
        n = 1
        for d in v.dims:
            n *= d if isinstance(d, int) else MAX_DIM
        s = slot[kind]
        slot[kind] += n
        defs.append(f"#define SLOT_{v.name} {s}\n#define VR_{v.name} {vrs[v.name]}")
        if v.start is not None:
            starts += _c_starts(v, s)
        if v.name in exposed:
            fixed = [d if isinstance(d, int) else 0 for d in v.dims] + [0, 0]
            dvr = [0 if isinstance(d, int) else vrs[d] for d in v.dims] + [0, 0]
            settable = (2 if v.causality == "structuralParameter" else
                        1 if v.causality in ("parameter", "input") or v.initial == "exact"
                        else 0)
            table.append(f"    {{{vrs[v.name]}, {C_TYPES[v.type]}, {s}, {len(v.dims)}, "
                         f"{{{fixed[0]}, {fixed[1]}}}, {{{dvr[0]}, {dvr[1]}}}, {settable}}},")
    return "\n".join([
        "/* generated by tests/cosim/c_fmus.py: do not edit */",
        '#include <stdlib.h>\n#include <string.h>\n#include "tfmu.h"',
        *defs,
        f'const char *MODEL_TOKEN = "{token}";',
        "const VarDef VARS[] = {", *table, "};",
        f"const size_t NVARS = {len(table)};",
        "void model_starts(Inst *in) {", *[f"    {s}" for s in starts], "}", ""])


def _c_starts(v: V, s: int) -> list[str]:
    if v.type == "String":
        return [f'in->s[{s}] = strdup("{v.start}");']
    if v.type == "Binary":
        data = bytes.fromhex(str(v.start))
        arr = ", ".join(str(b) for b in data)
        return [f"in->bin[{s}] = malloc({len(data)});",
                f"{{ static const unsigned char d[] = {{{arr}}}; "
                f"memcpy(in->bin[{s}], d, {len(data)}); in->binlen[{s}] = {len(data)}; }}"]
    values = str(v.start).split() if isinstance(v.start, str) else [v.start]
    out = []
    for i, x in enumerate(values):
        text = ("true" if x else "false") if isinstance(x, bool) else str(x)
        out.append(f"in->v[{s + i}].{MEMBER[v.type]} = {text};")
    return out


def build(name: str, version: str, dest: Path) -> Path:
    """Build the test FMU ``name`` for ``version`` into ``dest``; returns the .fmu path."""
    model = MODELS[name]
    if version not in model.versions:
        raise ValueError(f"{name} has no FMI {version} build")
    token = "{" + str(uuid.UUID(bytes=hashlib.sha256(f"{name}|{version}".encode())
                               .digest()[:16], version=4)) + "}"
    root = dest / f"{name}_{version[0]}"
    if root.exists():
        shutil.rmtree(root)
    src = root / "sources"
    src.mkdir(parents=True)
    glue = "tfmu_fmi2.c" if version == "2.0" else "tfmu_fmi3.c"
    for f in ("tfmu.h", "tfmu_core.c", glue, f"{name}.c"):
        shutil.copy2(SRC / f, src / f)
    prefix = "fmi2" if version == "2.0" else "fmi3"
    for h in INCLUDE.glob(f"{prefix}*.h"):
        shutil.copy2(h, src / h.name)
    (src / f"{name}_vars.h").write_text(c_header(model, version, token))
    plat = fmpy.platform if version == "2.0" else fmpy.platform_tuple
    lib = root / "binaries" / plat / f"{name}.so"
    lib.parent.mkdir(parents=True)
    subprocess.run(["cc", "-std=c99", "-O1", "-fPIC", "-shared", "-Wall", "-Werror",
                    "-Wno-unused-parameter", "-D_POSIX_C_SOURCE=200809L", "-I.", "-o",
                    str(lib), "tfmu_core.c", glue, f"{name}.c", "-lm"], cwd=src, check=True,
                   capture_output=True, text=True)
    (root / "modelDescription.xml").write_text(model_description(model, version, token))
    out = dest / f"{name}_fmi{version[0]}.fmu"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(root.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(root).as_posix())
    return out
