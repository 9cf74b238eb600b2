"""A plant package's fmu_table, read and resolved for one build (the half of the generic plant
builder that knows no pythonfmu): the table parsed as data, the package checked (relative
imports only) and imported under its FMU name, port sizes resolved, PARAMS and SETTINGS turned
into typed FMU parameters with units. fmus/python_plant.py describes the interface and packs
the result; every error names the table file, the entry and what was expected.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import importlib.util
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import BuildError
from fmus.fmi_units import base_units

HERE = Path(__file__).resolve().parent
#: the slave base class, copied into every plant FMU
BASE = HERE / "plant_slave.py"
#: the builder's own files: a change to any of them makes every plant FMU stale
BUILDER = (HERE / "python_plant.py", Path(__file__).resolve(), BASE, HERE / "fmi_units.py")

_REQUIRED = ("FMU_NAME", "DESCRIPTION", "INPUTS", "OUTPUTS", "PARAMS", "STATE_PARAMETERS",
             "STEPPER")
_OPTIONAL = {"CLASS_NAME": None, "REQUIRES": (), "FEEDTHROUGH": (), "SETTINGS": None,
             "STRUCTURAL": ()}
#: absolute imports a plant package must not make (it runs inside the FMU without exocosim);
#: cosim.errors and cosim.kernels are allowed inside try/except ImportError
_PROJECT = ("plant", "fmus", "controllers", "planners", "cosim", "exocosim", "tests",
            "benchmarks")
_ALLOWED = ("cosim.errors", "cosim.kernels", "cosim")
_SKIP = ("__pycache__",)
_SKIP_SUFFIXES = (".pyc", ".nbi", ".nbc")


# ---------------------------------------------------------------------------------------------
# the table
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Port:
    """One port of the table, its size resolved: variables name[1..size] or a scalar name."""

    name: str
    size: int | None
    unit: str | None
    description: str
    start: float = 0.0

    @property
    def variables(self) -> list[str]:
        if self.size is None:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(1, self.size + 1)]


@dataclass
class Plant:
    """A plant package's table, resolved for one build: what the slave gets as TABLE, the
    units of every variable and what the model description needs."""

    source: Path
    fmu_name: str
    class_name: str
    description: str
    requires: tuple[str, ...]
    inputs: list[Port]
    outputs: list[Port]
    feedthrough: list[tuple[str, str]]
    structural: dict[str, int]
    slave_table: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    #: exact start of every Real parameter (pythonfmu writes 16 digits, which do not round-trip)
    starts: dict[str, float] = field(default_factory=dict)


def read_table(package_dir: Path) -> dict[str, Any]:
    """The literal assignments of ``package_dir/fmu_table.py`` (data only: it is parsed, not
    imported), with the optional names filled in."""
    path = Path(package_dir) / "fmu_table.py"
    if not path.is_file():
        raise BuildError(f"{package_dir}: no fmu_table.py; a plant package declares its FMU there "
                         "(fmus/python_plant.py describes the names it needs)")
    values: dict[str, Any] = {}
    for node in ast.parse(path.read_text(), str(path)).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(
                node.targets[0], ast.Name):
            name = node.targets[0].id
            try:
                values[name] = ast.literal_eval(node.value)
            except ValueError:
                raise BuildError(f"{path}:{node.lineno}: {name} must be a literal (data only, "
                                 "no names or calls)") from None
        elif not isinstance(node, ast.Expr):          # docstrings are fine
            raise BuildError(f"{path}:{node.lineno}: fmu_table.py holds literal assignments "
                             "only (no imports, functions or classes)")
    missing = [n for n in _REQUIRED if n not in values]
    if missing:
        raise BuildError(f"{path}: missing {', '.join(missing)}")
    unknown = sorted(set(values) - set(_REQUIRED) - set(_OPTIONAL))
    if unknown:
        raise BuildError(f"{path}: unknown name(s) {', '.join(unknown)}; known: "
                         f"{', '.join(list(_REQUIRED) + list(_OPTIONAL))}")
    return {**_OPTIONAL, **values, "_path": path}


def _ports(t: dict[str, Any], key: str, sizes: Mapping[str, int]) -> list[Port]:
    """The ports of table entry ``key``; ``sizes`` holds the named sizes (the structural
    values and the integer attributes of the PARAMS instance built from them)."""
    where = f"{t['_path']}: {key}"
    ports, seen = [], set()
    for i, entry in enumerate(t[key]):
        if not isinstance(entry, tuple | list) or len(entry) not in (4, 5):
            raise BuildError(f"{where}[{i}]: expected (name, size, unit, description"
                             f"{'[, start]' if key == 'STATE_PARAMETERS' else ''}), "
                             f"found {entry!r}")
        name, size, unit, desc, *start = entry
        if not (isinstance(name, str) and name.isidentifier()) or name in seen:
            raise BuildError(f"{where}[{i}]: name must be a new identifier, found {name!r}")
        seen.add(name)
        if isinstance(size, str):
            if size not in sizes:
                raise BuildError(f"{where}[{i}] '{name}': size '{size}' is neither a "
                                 f"STRUCTURAL parameter nor an int attribute of PARAMS "
                                 f"({', '.join(sizes) or 'none'})")
            size = sizes[size]
        if size is not None and (isinstance(size, bool) or not isinstance(size, int)
                                 or size < 1):
            raise BuildError(f"{where}[{i}] '{name}': size must be an int >= 1, None (a "
                             f"scalar) or a STRUCTURAL name, found {size!r}")
        if start and key != "STATE_PARAMETERS":
            raise BuildError(f"{where}[{i}] '{name}': only STATE_PARAMETERS take a start value")
        if unit is not None:
            base_units(unit)               # an unknown unit is an error here, not in the XML
        first = float(start[0]) if start else 0.0
        if not math.isfinite(first):
            raise BuildError(f"{where}[{i}] '{name}': start must be finite, found {first}")
        ports.append(Port(name, size, unit, str(desc), first))
    return ports


def structural_values(t: dict[str, Any], overrides: Mapping[str, int]) -> dict[str, int]:
    where = f"{t['_path']}: STRUCTURAL"
    defaults = {}
    for i, entry in enumerate(t["STRUCTURAL"]):
        if not isinstance(entry, tuple | list) or len(entry) != 3 or not isinstance(
                entry[1], int) or isinstance(entry[1], bool):
            raise BuildError(f"{where}[{i}]: expected (name, default int, description), "
                             f"found {entry!r}")
        defaults[entry[0]] = entry[1]
    unknown = sorted(set(overrides) - set(defaults))
    if unknown:
        raise BuildError(f"{t['FMU_NAME']}: no structural parameter {', '.join(unknown)}; it "
                         f"has {', '.join(defaults) or 'none'}")
    return {**defaults, **{k: int(v) for k, v in overrides.items()}}


def _fmi_type(value: object, where: str) -> str:
    if isinstance(value, bool):
        return "Boolean"
    if isinstance(value, int):
        return "Integer"
    if isinstance(value, float) and math.isfinite(value):
        return "Real"
    raise BuildError(f"{where}: an FMU parameter must be a finite float, an int or a bool, "
                     f"found {value!r} ({type(value).__name__})")


def _unit(cls: type, name: str) -> str | None:
    unit_of = getattr(cls, "unit_of", None)
    return unit_of(name) if unit_of is not None else None


# ---------------------------------------------------------------------------------------------
# the package
# ---------------------------------------------------------------------------------------------
def package_files(package_dir: Path) -> list[Path]:
    """Every file the plant package ships (its sources and data), without caches."""
    root = Path(package_dir)
    return sorted(p for p in root.rglob("*") if p.is_file()
                  and not any(part in _SKIP for part in p.relative_to(root).parts)
                  and p.suffix not in _SKIP_SUFFIXES)


def sources(package_dir: Path) -> list[Path]:
    """The files a build of ``package_dir`` depends on (the registry's staleness hash)."""
    return [*package_files(package_dir), *BUILDER]


def check_imports(package_dir: Path) -> None:
    """A plant package imports its own modules relatively: an absolute import of exocosim's
    packages would fail inside the FMU (where exocosim may be missing) or, worse, silently use
    another version of the code."""
    bad, own = [], Path(package_dir).name
    for path in package_files(package_dir):
        if path.suffix != ".py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if (top in _PROJECT or top == own) and name not in _ALLOWED:
                    bad.append(f"{path}:{node.lineno}: imports {name}")
    if bad:
        raise BuildError("a plant package must import its own modules relatively (from .params "
                         "import ...) and nothing of exocosim but cosim.errors / cosim.kernels "
                         "inside try/except ImportError:\n  " + "\n  ".join(bad))


def _tag(package_dir: Path, structural: Mapping[str, int]) -> str:
    h = hashlib.sha256(repr(sorted(structural.items())).encode())
    root = Path(package_dir)
    for p in sources(root):
        h.update(str(p.relative_to(root) if p.is_relative_to(root) else p.name).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:10]


def _load_package(package_dir: Path, name: str) -> Any:
    """Import the package at ``package_dir`` under ``name`` (its name inside the FMU)."""
    spec = importlib.util.spec_from_file_location(
        name, Path(package_dir) / "__init__.py",
        submodule_search_locations=[str(package_dir)])
    if spec is None or spec.loader is None:
        raise BuildError(f"{package_dir}: not a Python package (no __init__.py)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _unload(name: str) -> None:
    for mod in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
        del sys.modules[mod]


def _class(package: str, ref: object, where: str) -> type:
    if not isinstance(ref, str) or ref.count(":") != 1:
        raise BuildError(f"{where}: expected 'module:Class' in the package, found {ref!r}")
    module, _, name = ref.partition(":")
    try:
        return getattr(importlib.import_module(f"{package}.{module}"), name)
    except (ImportError, AttributeError) as exc:
        raise BuildError(f"{where}: cannot load {ref!r} from the package: {exc}") from exc


# ---------------------------------------------------------------------------------------------
# resolving a table for one build
# ---------------------------------------------------------------------------------------------
def resolve(package_dir: Path, **structural: int) -> Plant:
    """Check the package and its table and resolve them for one build (structural values
    given or defaults): sizes, parameter types, starts and units."""
    package_dir = Path(package_dir).resolve()
    t = read_table(package_dir)
    check_imports(package_dir)
    values = structural_values(t, structural)
    tag = _tag(package_dir, values)
    package = f"exocosim_{t['FMU_NAME']}_{tag}"
    units: dict[str, str] = {}
    _load_package(package_dir, package)
    try:        # the plant's own checks of the structural values come first
        params, sizes = _parameters(t, package, values, units)
        settings = _settings(t, package, units)
        _class(package, t["STEPPER"], f"{t['_path']}: STEPPER")
    finally:
        _unload(package)
    inputs, outputs = _ports(t, "INPUTS", sizes), _ports(t, "OUTPUTS", sizes)
    state = _ports(t, "STATE_PARAMETERS", sizes)
    plant = Plant(package_dir, t["FMU_NAME"],
                  t["CLASS_NAME"] or "".join(w.title() for w in t["FMU_NAME"].split("_")),
                  str(t["DESCRIPTION"]), tuple(t["REQUIRES"]), inputs, outputs,
                  _feedthrough(t, inputs, outputs), values, units=units)
    for port in (*inputs, *outputs, *state):
        for var in port.variables:
            if port.unit is not None:
                plant.units[var] = port.unit
    plant.slave_table = {
        "fmu_name": plant.fmu_name, "package": package, "params": t["PARAMS"],
        "settings": t["SETTINGS"], "stepper": t["STEPPER"],
        "inputs": [[v, p.description] for p in inputs for v in p.variables],
        "outputs": [[v, p.description] for p in outputs for v in p.variables],
        "parameters": params,
        "state": [[p.name, p.variables, [p.start] * len(p.variables), p.description]
                  for p in state],
        "settings_fields": settings, "structural": values,
    }
    plant.starts = {name: value for name, typ, value, _ in (*params, *settings)
                    if typ == "Real"}
    plant.starts.update({v: p.start for p in state for v in p.variables})
    names = [v[0] for v in (*plant.slave_table["inputs"], *plant.slave_table["outputs"],
                            *params, *settings)] + [v for p in state for v in p.variables]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BuildError(f"{t['_path']}: variable name(s) {', '.join(dup)} used twice (ports, "
                         "PARAMS fields, SETTINGS fields and STATE_PARAMETERS share one "
                         "namespace)")
    return plant


def _feedthrough(t: dict[str, Any], inputs: list[Port], outputs: list[Port]
                 ) -> list[tuple[str, str]]:
    ins, outs = {p.name for p in inputs}, {p.name for p in outputs}
    pairs = []
    for i, entry in enumerate(t["FEEDTHROUGH"]):
        if (not isinstance(entry, tuple | list) or len(entry) != 2 or entry[0] not in outs
                or entry[1] not in ins):
            raise BuildError(f"{t['_path']}: FEEDTHROUGH[{i}]: expected (output port, input "
                             f"port), found {entry!r}; outputs {sorted(outs)}, inputs "
                             f"{sorted(ins)}")
        pairs.append((entry[0], entry[1]))
    return pairs


def _parameters(t: dict[str, Any], package: str, structural: Mapping[str, int],
                units: dict[str, str]) -> tuple[list[list[Any]], dict[str, int]]:
    """The FMU parameters of PARAMS at the structural values, and the named sizes: the
    structural values and the int attributes (properties included) of that PARAMS instance
    that are not FMU parameters, such as a number of joints ``n``."""
    where = f"{t['_path']}: PARAMS"
    cls = _class(package, t["PARAMS"], where)
    try:
        instance = cls.from_mapping(dict(structural), where=t["FMU_NAME"])
        defaults = instance.as_dict()
    except ValueError as exc:
        raise BuildError(f"{t['FMU_NAME']}: the structural values {dict(structural)} are not "
                         f"valid parameters: {exc}") from exc
    missing = sorted(set(structural) - set(defaults))
    if missing:
        raise BuildError(f"{where}: STRUCTURAL {', '.join(missing)} must be fields of "
                         f"{t['PARAMS']} (the slave passes them to from_mapping)")
    out = []
    for name, value in defaults.items():
        if name in structural:
            continue
        typ = _fmi_type(value, f"{where} field '{name}'")
        unit = _unit(cls, name) if typ == "Real" else None
        if unit is not None:
            base_units(unit)
            units[name] = unit
        out.append([name, typ, value, ""])
    sizes = dict(structural)
    for name in dir(instance):
        if name.startswith("_") or name in defaults:
            continue
        value = getattr(instance, name, None)
        if isinstance(value, int) and not isinstance(value, bool):
            sizes[name] = value
    return out, sizes


def _settings(t: dict[str, Any], package: str, units: dict[str, str]) -> list[list[Any]]:
    if t["SETTINGS"] is None:
        return []
    where = f"{t['_path']}: SETTINGS"
    cls = _class(package, t["SETTINGS"], where)
    if not dataclasses.is_dataclass(cls):
        raise BuildError(f"{where}: {t['SETTINGS']} must be a dataclass")
    defaults = cls()
    out = []
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        typ = _fmi_type(value, f"{where} field '{f.name}'")
        unit = _unit(cls, f.name) if typ == "Real" else None
        if unit is not None:
            base_units(unit)
            units[f.name] = unit
        out.append([f.name, typ, value, ""])
    return out
