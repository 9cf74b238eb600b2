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
fmus/plant_table.py reads the table (parsed, not imported: DATA only), checks the package and
resolves sizes, parameter types, starts and units for one set of structural values. The build
then copies the package into the FMU's resources under a hash-unique package name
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

import importlib.metadata
import io
import logging
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from functools import partial
from pathlib import Path

from cosim.errors import BuildError
from fmus.fmi_units import base_units
from fmus.plant_table import (
    BASE,
    Plant,
    package_files,
    read_table,
    resolve,
    sources,
    structural_values,
)
from fmus.registry import BuiltinFMU, register

log = logging.getLogger(__name__)

#: where the built-in plant packages live (each subfolder with an fmu_table.py is one)
PLANT_ROOT = Path(__file__).resolve().parent.parent / "plant"

__all__ = ["PLANT_ROOT", "build", "complete_model_description", "description", "plant_fmu",
           "plant_packages", "read_table", "resolve", "sources"]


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
        structural=structural_values(t, {}))


def plant_packages(root: Path = PLANT_ROOT) -> list[Path]:
    """The plant packages under ``root``: subfolders with __init__.py and fmu_table.py."""
    return sorted(p.parent for p in Path(root).glob("*/fmu_table.py")
                  if (p.parent / "__init__.py").is_file())


for _package in plant_packages():
    register(plant_fmu(_package))

