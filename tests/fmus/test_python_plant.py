"""The generic plant builder (fmus/python_plant.py) packs a plant package that is not the wrist:
a 1-DOF mass-spring-damper written in tests/fmus/mass_spring_plant/. The FMU passes
``fmpy validate``, runs in ``fmpy.simulate_fmu`` against the closed-form solution, sizes its
ports from a structural parameter, and bad tables or packages fail with located messages."""

from __future__ import annotations

import ast
import math
import shutil
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from cosim.errors import BuildError
from cosim.fmu import guard_pythonfmu_exit
from fmus import python_plant
from fmus.fmi_units import base_units

PACKAGE = Path(__file__).parent / "mass_spring_plant"
M, K, C = 0.5, 20.0, 0.3                 # the package's defaults (MassSpringParams)


@pytest.fixture(scope="module")
def build(tmp_path_factory: pytest.TempPathFactory):
    """build(n_masses=None) -> Path of the mass-spring FMU (cached per structural value)."""
    folder, cache = tmp_path_factory.mktemp("mass_spring"), {}

    def get(**structural: int) -> Path:
        key = tuple(sorted(structural.items()))
        if key not in cache:
            cache[key] = folder / f"ms{len(cache)}.fmu"
            python_plant.build(PACKAGE, cache[key], **structural)
        return cache[key]

    return get


def closed_form(t: np.ndarray, force: float, x0: float, v0: float, gain: float = 1.0
                ) -> np.ndarray:
    """x(t) of m xdd + c xd + k x = gain * force from (x0, v0), underdamped (by hand)."""
    sigma = C / (2 * M)
    wd = math.sqrt(K / M - sigma ** 2)
    xs = gain * force / K
    a = x0 - xs
    b = (v0 + sigma * a) / wd
    return xs + np.exp(-sigma * t) * (a * np.cos(wd * t) + b * np.sin(wd * t))


def simulate(path: Path, start: dict[str, float], force: float, outputs: list[str],
             name: str = "f[1]") -> np.ndarray:
    """fmpy.simulate_fmu with a constant input, on our own instance (freed without unloading
    pythonfmu's library: simulate_fmu's freeInstance unloads it, see cosim/fmu.py)."""
    md = fmpy.read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="sim")
    fmu.instantiate()
    guard_pythonfmu_exit(fmu.dll)
    signal = np.array([(0.0, force), (2.0, force)], dtype=[("time", float), (name, float)])
    try:
        return simulate_fmu(str(path), start_time=0.0, stop_time=2.0, step_size=1e-3,
                            output_interval=1e-3, fmi_type="CoSimulation", fmu_instance=fmu,
                            start_values=start, input=signal, output=outputs)
    finally:
        fmu._functions["fmi2FreeInstance"](fmu.component)


def test_passes_fmpy_validate_and_declares_units_and_dependencies(build):
    path = build()
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    v = {x.name: x for x in md.modelVariables}
    units = {"f[1]": "N", "x[1]": "m", "v[1]": "m/s", "f_spring[1]": "N", "x0[1]": "m",
             "mass_kg": "kg", "stiffness_n_per_m": "N/m", "damping_ns_per_m": "N.s/m"}
    for name, unit in units.items():
        assert v[name].unit == unit, name
    defs = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert (defs["N.s/m"].kg, defs["N.s/m"].s, defs["N.s/m"].m) == (1, -1, 0)
    assert all(u.dependencies == [] for u in md.outputs)
    assert all(v[n].initial == "exact" for n in ("x[1]", "v[1]", "f_spring[1]"))
    assert "n_masses" not in v                        # structural: fixed at build time
    assert (v["input_gain"].type, v["clip_force"].type) == ("Real", "Boolean")
    assert float(v["x0[1]"].start) == 0.01            # the table's start
    assert "numpy" in md.description and "scipy" in md.description
    assert md.coSimulation.modelIdentifier == "MassSpringTestPlant"


def test_simulate_fmu_matches_the_closed_form(build):
    t = np.arange(1, 2001) * 1e-3
    res = simulate(build(), {"x0[1]": 0.02, "v0[1]": -0.1}, 3.0, ["x[1]", "v[1]",
                                                                  "f_spring[1]"])
    np.testing.assert_allclose(res["time"][1:], t, rtol=0, atol=1e-12)
    x = closed_form(t, 3.0, 0.02, -0.1)
    np.testing.assert_allclose(res["x[1]"][1:], x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["f_spring[1]"][1:], -K * x, rtol=0, atol=1e-10)
    assert res["x[1]"][0] == 0.02                     # outputs before the first step
    # free response from the default start 0.01 m, and a setting that reaches the stepper
    free = simulate(build(), {}, 0.0, ["x[1]"])
    np.testing.assert_allclose(free["x[1]"][1:], closed_form(t, 0.0, 0.01, 0.0), atol=1e-12)
    doubled = simulate(build(), {"input_gain": 2.0, "x0[1]": 0.0}, 3.0, ["x[1]"])
    np.testing.assert_allclose(doubled["x[1]"][1:], closed_form(t, 3.0, 0.0, 0.0, gain=2.0),
                               atol=1e-12)


def test_a_structural_parameter_sizes_the_ports(build):
    path = build(n_masses=3)
    assert validate_fmu(str(path)) == []
    v = {x.name for x in fmpy.read_model_description(str(path)).modelVariables}
    assert {f"{p}[{i}]" for p in ("f", "x", "v", "f_spring", "x0", "v0")
            for i in (1, 2, 3)} <= v and "x[4]" not in v
    res = simulate(path, {"x0[2]": 0.0, "x0[3]": -0.01}, 1.5, ["x[1]", "x[2]", "x[3]"],
                   name="f[2]")
    t = np.arange(1, 2001) * 1e-3
    for i, (force, x0) in enumerate(((0.0, 0.01), (1.5, 0.0), (0.0, -0.01)), start=1):
        np.testing.assert_allclose(res[f"x[{i}]"][1:], closed_form(t, force, x0, 0.0),
                                   atol=1e-12)


def test_two_builds_never_share_modules(build):
    """Each build ships the package under its own name; both load into one process."""
    names = []
    for path in (build(), build(n_masses=3)):
        with zipfile.ZipFile(path) as z:
            names.append(z.read("resources/slavemodule.txt").decode())
    assert names[0] != names[1] and all(n.startswith("exocosim_mass_spring_test_plant_")
                                        for n in names)
    a = simulate(build(), {"x0[1]": 0.0}, 1.0, ["x[1]"])
    b = simulate(build(n_masses=3), {"x0[1]": 0.0}, 1.0, ["x[1]"], name="f[1]")
    loaded = {n.removesuffix("_slave") for n in names}
    assert loaded <= set(sys.modules)               # both packages, side by side
    # the same mass; 3 masses are stepped as one 2x3 product (BLAS rounds differently)
    np.testing.assert_allclose(a["x[1]"], b["x[1]"], rtol=0, atol=1e-15)


def test_the_builder_knows_no_plant():
    """No name or string in the code of the builder, its table reader, the base class or the
    units (docstrings, which cite the wrist as an example, aside) names a plant."""
    for module in ("python_plant.py", "plant_table.py", "plant_slave.py", "fmi_units.py"):
        tree = ast.parse((Path(python_plant.__file__).parent / module).read_text())
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef) and n.body
                and isinstance(n.body[0], ast.Expr)}
        words = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
                 and isinstance(n.value, str) and id(n) not in docs]
        words += [n.id for n in ast.walk(tree) if isinstance(n, ast.Name)]
        words += [n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)]
        assert len(words) > 100
        assert not [w for w in words if "wrist" in w.lower() or "sea_arm" in w.lower()], module


def test_the_built_in_plants_are_registered():
    found = python_plant.plant_packages()
    assert Path(python_plant.PLANT_ROOT, "wrist") in found
    fmu = python_plant.plant_fmu(Path(python_plant.PLANT_ROOT, "wrist"))
    assert fmu.name == "wrist_plant" and fmu.structural == {}
    assert Path(python_plant.PLANT_ROOT, "wrist", "stepper.py") in fmu.sources()


def broken_copy(tmp_path: Path, module: str, old: str, new: str) -> Path:
    dst = tmp_path / "mass_spring_plant"
    shutil.copytree(PACKAGE, dst, ignore=shutil.ignore_patterns("__pycache__"))
    path = dst / module
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    return dst


@pytest.mark.parametrize("module, old, new, match", [
    ("fmu_table.py", 'INPUTS = (("f", "n_masses"', 'INPUTS = (("f", "n_mass"',
     r"INPUTS\[0\] 'f': size 'n_mass' is neither a STRUCTURAL parameter nor an int "
     r"attribute of PARAMS \(n_masses\)"),
    ("fmu_table.py", '"N", "applied force"', '"mm", "applied force"',
     r"unit 'mm': 'mm' is not an SI unit"),
    ("fmu_table.py", 'STEPPER = "stepper:MassSpringStepper"', 'STEPPER = "stepper:Nope"',
     r"fmu_table.py: STEPPER: cannot load 'stepper:Nope'"),
    ("fmu_table.py", 'FMU_NAME = ', 'import os\nFMU_NAME = ',
     r"fmu_table.py:\d+: fmu_table.py holds literal assignments only"),
    ("fmu_table.py", 'REQUIRES = ("numpy", "scipy")', 'REQUIRES = tuple()',
     r"fmu_table.py:\d+: REQUIRES must be a literal"),
    ("fmu_table.py", 'STRUCTURAL = ', 'COLOUR = 1\nSTRUCTURAL = ',
     r"unknown name\(s\) COLOUR"),
    ("stepper.py", "from .params import MassSpringParams",
     "from tests.fmus.mass_spring_plant.params import MassSpringParams",
     r"stepper.py:\d+: imports tests.fmus"),
    ("stepper.py", "from .params import MassSpringParams",
     "from plant.wrist.params import WristParams as MassSpringParams",
     r"stepper.py:\d+: imports plant.wrist.params"),
])
def test_bad_packages_are_located(tmp_path, module, old, new, match):
    with pytest.raises(BuildError, match=match):
        python_plant.resolve(broken_copy(tmp_path, module, old, new))


def test_unknown_structural_parameter_is_named():
    with pytest.raises(BuildError, match=r"no structural parameter n_links; it has n_masses"):
        python_plant.resolve(PACKAGE, n_links=2)
    with pytest.raises(BuildError, match=r"structural values \{'n_masses': 0\} are not valid"):
        python_plant.resolve(PACKAGE, n_masses=0)


@pytest.mark.parametrize("unit, expected", [
    ("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}),
    ("N.m/(rad.s)", {"kg": 1, "m": 2, "s": -3, "rad": -1}),
    ("kg.m2", {"kg": 1, "m": 2}), ("m/s2", {"m": 1, "s": -2}), ("1/s", {"s": -1}),
    ("W", {"kg": 1, "m": 2, "s": -3}), ("1", {}),
])
def test_si_base_units(unit, expected):
    assert base_units(unit) == expected


def test_runtime_errors_are_reported_not_fatal(build, open_fmu):
    """A non-finite input and a bad parameter are logged by the shared slave base class."""
    d = open_fmu(build(), logging_on=True)
    d.setup()
    d.set({"f[1]": math.nan})
    with pytest.raises(fmpy.fmi1.FMICallException):
        d.step(0.0, 1e-3)
    assert "mass_spring_test_plant: inputs at t = 0 s are not finite: {'f[1]': nan}" in (
        d.log_text())
    d.set({"f[1]": 1.0})
    d.step(0.0, 1e-3)                                 # still usable
    assert np.isfinite(d.get(["x[1]"])[0])
    bad = open_fmu(build(), name="bad", logging_on=True)
    bad.fmu.setupExperiment(startTime=0.0)
    bad.set({"mass_kg": -1.0})
    bad.fmu.enterInitializationMode()
    with pytest.raises(fmpy.fmi1.FMICallException):
        bad.fmu.exitInitializationMode()
    assert "cannot initialise: MassSpringParams.mass_kg: must be > 0 kg" in bad.log_text()
    bad.open = False      # after an error pythonfmu 0.7 must not free the instance (cosim/fmu.py)
