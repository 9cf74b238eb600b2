"""One builder for every Python plant package: packs ``plant/<name>/`` as a pythonfmu FMI 2.0
co-simulation FMU, and registers each plant package found as a built-in FMU.

Nothing here is specific to one plant; a plant says what it is in its ``fmu_table.py``.

The plant-package interface
---------------------------
A plant package (``plant/wrist/``, ``plant/sea_arm/``, or any folder with an ``__init__.py``)
imports only numpy, scipy and exudyn, its own modules with RELATIVE imports
(``from .params import WristParams``), and optionally ``cosim.errors`` inside
``try/except ImportError``, so that it runs copied inside an FMU without exocosim.

``fmu_table.py`` holds DATA only (no imports, no live objects):

``FMU_NAME``
    the built-in name (``"wrist_plant"``), also the FMU's modelName.
``CLASS_NAME`` (optional)
    the slave class, which pythonfmu makes the model identifier (binary name); default: the
    CamelCase of FMU_NAME.
``DESCRIPTION``
    what the FMU is; the build appends what the importing side needs (a CPython of the build's
    version with the ``REQUIRES`` distributions at their build-time versions) and the timing.
``REQUIRES`` (optional)
    Python distributions the importing side needs, e.g. ``("exudyn", "numpy")``.
``INPUTS``, ``OUTPUTS``
    ``(name, size, unit, description)``; ``size`` is an int n >= 1 (variables ``name[1]`` ..
    ``name[n]``, FMI 2 array style), ``None`` for a scalar ``name``, or a name: a STRUCTURAL
    parameter, or an int attribute (a property such as ``n``) of the PARAMS instance built
    from the structural values, whose value is the size. All are Real; inputs start at 0.
``FEEDTHROUGH`` (optional)
    ``(output, input)`` pairs of port names with direct feedthrough; every other output
    depends on the state only (an empty ``dependencies`` list in ModelStructure).
``PARAMS``
    ``"module:Class"`` in the package: a frozen dataclass with ``from_mapping(values, where)``
    (unknown or bad values raise ValueError naming them), ``as_dict()`` and a static
    ``unit_of(name)`` (str, or None for dimensionless). Every ``as_dict()`` entry except the
    structural ones is an FMU parameter (variability fixed), typed from its default value
    (bool -> Boolean, int -> Integer, float -> Real).
``SETTINGS`` (optional)
    ``"module:Class"``: a frozen dataclass of solver settings, constructed as
    ``Class(**fields)``; each field is an FMU parameter typed from its default; an optional
    static ``unit_of(name)`` gives units.
``STATE_PARAMETERS``
    ``(name, size, unit, description[, start])``: the initial state as FMU parameters
    (Real, start 0.0 unless given).
``STRUCTURAL`` (optional)
    ``(name, default, description)``: build-time integers, each also a PARAMS field (the
    slave passes them to ``from_mapping`` with the other parameters) and not an FMU
    variable; a port ``size`` may name one, or a property of PARAMS derived from them. They
    become the registry's ``structural`` of the FMU: a scenario sets them like parameters and
    each value set is its own build.
``STEPPER``
    ``"module:Class"`` of the stepper.

The stepper class offers, with lists of Python floats throughout:

* ``Class.from_fmu(params, settings, start)``: build it at exitInitializationMode;
  ``settings`` is None when the table has no SETTINGS; ``start`` maps each STATE_PARAMETERS
  name to a list of floats (a scalar: a list of one).
* ``set_inputs(u)``: the inputs held over the next step, flat in INPUTS order (each vector
  as name[1..n]); the slave has checked that they are finite.
* ``advance_to(t_end)``: advance to the absolute time t_end with the inputs held.
* ``time``: the time of the current state, s (a property).
* ``outputs()``: the outputs at ``time``, flat in OUTPUTS order.
* ``close()``.
* ``Class.preview_outputs(params, start)`` (static or class method): the outputs before
  initialization (the initial state); raising ValueError leaves them unchanged (the error
  is reported at exitInitializationMode).

Errors raised by ``from_fmu`` are logged and make exitInitializationMode fail; errors raised
by ``set_inputs``, ``advance_to`` or ``outputs`` are logged with the time and make doStep
return Discard (the instance stays usable). Error reporting, logging, the finite-input check
and the check that doStep continues where the plant is live in the shared slave base class
(fmus/plant_slave.py), not in the plant.

What the build does
-------------------
It copies the package into the FMU's resources under a hash-unique package name
(``exocosim_<fmu_name>_<hash>``: the hash covers the package's files, this builder, the slave
base class and the structural values), and the slave base class beside it as
``<that name>_base``, so two plant FMUs, or two builds of one, never collide in
``sys.modules``. It writes a small slave script (``<that name>_slave``) whose class derives
from the base class under the local name ``Fmi2Slave`` (what pythonfmu's tools look for) and
carries the resolved table as literals. pythonfmu builds the FMU in a subprocess (it imports
the script and changes ``sys.path``); the build then completes modelDescription.xml, which
pythonfmu 0.7 cannot: units with their SI base-unit definitions (fmus/fmi_units.py),
``dependencies`` on every output from FEEDTHROUGH, Real start values that round-trip
(pythonfmu writes 16 significant digits, one short of a double), and the description.

pythonfmu 0.7 pitfalls met here (besides DESIGN.md "Known pitfalls" and cosim/fmu.py, whose
workarounds stay): its binary evaluates the slave script into a fresh namespace per
instance and releases it; unless a function defined in the script references that namespace,
the second instantiation reads freed memory (valgrind) and crashes or hangs. The generated
script therefore defines ``__init__``. A package is checked before it is packed: absolute
imports of exocosim's packages (or of itself) are an error naming file and line, because
inside the FMU they would fail or load another version of the code.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import importlib.metadata
import importlib.util
import io
import logging
import math
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from cosim.errors import BuildError
from fmus.fmi_units import base_units
from fmus.registry import BuiltinFMU, register

log = logging.getLogger(__name__)

HERE = Path(__file__).resolve().parent
#: the slave base class, copied into every plant FMU
BASE = HERE / "plant_slave.py"
#: where the built-in plant packages live (each subfolder with an fmu_table.py is one)
PLANT_ROOT = HERE.parent / "plant"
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


def _structural(t: dict[str, Any], overrides: Mapping[str, int]) -> dict[str, int]:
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
    return [*package_files(package_dir), Path(__file__).resolve(), BASE, HERE / "fmi_units.py"]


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
    values = _structural(t, structural)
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


# ---------------------------------------------------------------------------------------------
# the build
# ---------------------------------------------------------------------------------------------
_SLAVE = '''"""The {fmu} FMU's slave, generated by exocosim's fmus/python_plant.py from
{source}/fmu_table.py; do not edit. PlantSlave is imported under the name Fmi2Slave, which
pythonfmu's binary looks for in the slave class's bases."""

from {package}_base import PlantSlave as Fmi2Slave


class {cls}(Fmi2Slave):
    TABLE = {table!r}

    def __init__(self, **kwargs):
        # a function defined here keeps this module's namespace alive: pythonfmu 0.7 evaluates
        # the script into a fresh dict per instance and releases it, and without a function
        # referencing it the next instantiation reads freed memory (valgrind; a crash or a
        # hang at the second instance)
        super().__init__(**kwargs)
'''


def build(package_dir: Path, out_path: Path, fmi_version: str = "2.0", **structural: int
          ) -> None:
    """Build the plant package at ``package_dir`` as an FMU at ``out_path`` (the registry's
    build callback, with the package bound)."""
    if fmi_version != "2.0":
        raise BuildError(f"{Path(package_dir).name}: pythonfmu builds FMI 2.0 only, not FMI "
                         f"{fmi_version}")
    plant = resolve(package_dir, **structural)
    package = plant.slave_table["package"]
    with tempfile.TemporaryDirectory(prefix="exocosim_plant_") as tmp:
        tmp_dir = Path(tmp)
        copy = tmp_dir / package
        for src in package_files(plant.source):
            dst = copy / src.relative_to(plant.source)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
        base = tmp_dir / f"{package}_base.py"
        shutil.copyfile(BASE, base)
        slave = tmp_dir / f"{package}_slave.py"
        slave.write_text(_SLAVE.format(fmu=plant.fmu_name, source=plant.source.name,
                                       package=package, cls=plant.class_name,
                                       table=plant.slave_table))
        dest = tmp_dir / "out"
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(slave), "-d", str(dest),
               str(copy), str(base)]
        res = subprocess.run(cmd, cwd=tmp_dir, capture_output=True, text=True)
        built = sorted(dest.glob("*.fmu")) if dest.exists() else []
        if res.returncode != 0 or len(built) != 1:
            tail = "\n".join((res.stderr or res.stdout).strip().splitlines()[-15:])
            raise BuildError(f"{plant.fmu_name}: pythonfmu build failed (exit "
                             f"{res.returncode}):\n{tail}")
        _postprocess(built[0], Path(out_path), plant)
    log.info("built %s FMU %s (package %s)", plant.fmu_name, out_path, package)


def description(plant: Plant) -> str:
    """The model description's description: the table's, what the importing side needs, and
    the timing."""
    py = f"{sys.version_info.major}.{sys.version_info.minor}"
    needs = []
    for dist in plant.requires:
        try:
            needs.append(f"{dist} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            needs.append(dist)
    packages = (f" in which the Python packages {', '.join(needs)} (the versions it was built "
                "with) are importable") if needs else ""
    return (f"{plant.description} REQUIRES on the importing side: the FMU must be loaded into "
            f"a CPython {py} process (e.g. through fmpy){packages}; pythonfmu's runtime and the "
            "plant code are inside the FMU. Outputs after doStep(t, h) are at t + h, computed "
            "with the inputs held over [t, t + h].")


def _postprocess(src: Path, dst: Path, plant: Plant) -> None:
    """Copy the FMU from ``src`` to ``dst`` with the completed modelDescription.xml."""
    with zipfile.ZipFile(src) as zin:
        xml = complete_model_description(zin.read("modelDescription.xml"), plant)
        with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                if item.filename == "modelDescription.xml":
                    zout.writestr("modelDescription.xml", xml)
                else:
                    zout.writestr(item, zin.read(item.filename))


def complete_model_description(xml: bytes, plant: Plant) -> bytes:
    """What pythonfmu 0.7 cannot write: units and their UnitDefinitions, the outputs'
    dependencies (FMI 2.0.4, 2.2.8), Real starts that round-trip (repr, 17 digits where
    needed; pythonfmu writes 16) and the description."""
    root = ET.fromstring(xml)
    root.set("description", description(plant))
    used: set[str] = set()
    index: dict[str, int] = {}
    for i, sv in enumerate(root.iter("ScalarVariable"), start=1):
        index[sv.get("name", "")] = i
        name = sv.get("name", "")
        real, unit = sv.find("Real"), plant.units.get(name)
        if real is not None and unit is not None:
            real.set("unit", unit)
            used.add(unit)
        if real is not None and name in plant.starts:
            real.set("start", repr(float(plant.starts[name])))
    defs = ET.Element("UnitDefinitions")
    for name in sorted(used):
        unit = ET.SubElement(defs, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in base_units(name).items()})
    children = list(root)
    cosim = root.find("CoSimulation")
    root.insert(children.index(cosim) + 1 if cosim is not None else 0, defs)
    port_of = {v: p for p in plant.outputs for v in p.variables}
    inputs = {p.name: p for p in plant.inputs}
    by_index = {i: n for n, i in index.items()}
    outputs = root.find("ModelStructure/Outputs")
    for unknown in outputs if outputs is not None else ():
        port = port_of[by_index[int(unknown.get("index"))]]
        deps = [index[v] for out, inp in plant.feedthrough if out == port.name
                for v in inputs[inp].variables]
        unknown.set("dependencies", " ".join(str(d) for d in sorted(deps)))
        if deps:
            unknown.set("dependenciesKind", " ".join(["dependent"] * len(deps)))
    ET.indent(root)
    buf = io.BytesIO()
    ET.ElementTree(root).write(buf, encoding="UTF-8", xml_declaration=True)
    return buf.getvalue()


# ---------------------------------------------------------------------------------------------
# registration of the built-in plant FMUs
# ---------------------------------------------------------------------------------------------
def plant_fmu(package_dir: Path) -> BuiltinFMU:
    """The registry entry of the plant package at ``package_dir`` (its table is read, the
    package is not imported)."""
    t = read_table(package_dir)
    first = str(t["DESCRIPTION"]).split(". ")[0].rstrip(".")

    def build_package(out_path: Path, fmi_version: str = "2.0", **structural: int) -> None:
        build(package_dir, out_path, fmi_version, **structural)

    return BuiltinFMU(
        name=t["FMU_NAME"], fmi_versions=("2.0",), sources=partial(sources, package_dir),
        build=build_package, description=f"{first} (pythonfmu; needs Python "
        f"with {', '.join(t['REQUIRES']) or 'its packages'} on the importing side)",
        structural=_structural(t, {}))


def plant_packages(root: Path = PLANT_ROOT) -> list[Path]:
    """The plant packages under ``root``: subfolders with __init__.py and fmu_table.py."""
    return sorted(p.parent for p in Path(root).glob("*/fmu_table.py")
                  if (p.parent / "__init__.py").is_file())


for _package in plant_packages():
    register(plant_fmu(_package))
