"""The wrist_plant FMU (pythonfmu, built from plant/wrist/ by fmus/python_plant.py) through
fmpy, against the Exudyn model stepped directly and against the signals of the pre-refactor
plant (commit 726b7a5, tests/fmus/data)."""

from __future__ import annotations

import dataclasses
import math
import zipfile
from collections.abc import Iterator
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmus import registry
from plant import wrist as w

DATA = Path(__file__).parent / "data"

INPUTS = ["tau_exo[1]", "tau_exo[2]", "tau_human[1]", "tau_human[2]", "tau_tremor[1]",
          "tau_tremor[2]", "tau_dist[1]", "tau_dist[2]"]
OUTPUTS = ["q[1]", "q[2]", "qd[1]", "qd[2]", "theta[1]", "theta[2]", "thetad[1]", "thetad[2]",
           "constraint_error"]


@pytest.fixture(scope="module")
def wrist_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    build_dir = tmp_path_factory.mktemp("wrist_fmu")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(registry, "BUILD_DIR", build_dir)
        mp.setattr(registry, "_PROVIDERS", ("fmus.python_plant",))
        mp.setattr(registry, "_loaded", False)
        mp.setattr(registry, "_REGISTRY", {})
        path = registry.builtin_path("wrist_plant")
        assert "wrist_plant" in registry.names()
    return path


@pytest.fixture
def open_plant(wrist_fmu: Path, open_plant_fmu) -> Iterator:
    """open_plant(name) -> the conftest's PlantDriver on the wrist FMU (inputs and outputs in
    the model description's order, which is INPUTS and OUTPUTS)."""

    def make(name: str = "plant"):
        plant = open_plant_fmu(wrist_fmu, name)
        assert plant.input_names == INPUTS and plant.output_names == OUTPUTS
        return plant

    yield make


def inputs(k: int, scale: float = 1.0) -> list[float]:
    t = k * 1e-3
    return [scale * 0.4 * math.sin(5 * t), scale * (0.3 * math.cos(3 * t) - 0.1),
            0.05 * math.sin(2 * t), -0.03, 0.01 * math.sin(40 * t), 0.01 * math.cos(37 * t),
            0.002 * math.sin(90 * t), 0.0]


def direct(params: w.WristParams, q0, qd0, n: int, h: float = 1e-3,
           scale: float = 1.0, settings: w.StepperSettings | None = None) -> np.ndarray:
    """The same run with plant.wrist.WristStepper; its outputs read as the Exudyn state and the
    loop-closure residual (not through outputs(), which the FMU's slave calls)."""
    out = np.empty((n, 9))
    with w.WristStepper(params, q0, qd0, settings) as s:
        for k in range(n):
            s.set_inputs(inputs(k, scale))
            s.advance_to(k * h + h)
            q, qd, theta, thetad = s.state()
            out[k] = [*q, *qd, *theta, *thetad, s.constraint_error()]
    return out


def test_passes_fmpy_validate(wrist_fmu: Path):
    assert validate_fmu(str(wrist_fmu)) == []


def test_model_description_declares_units_and_requirements(wrist_fmu: Path):
    md = fmpy.read_model_description(str(wrist_fmu))
    v = {x.name: x for x in md.modelVariables}
    expected = {"tau_exo[1]": "N.m", "tau_dist[2]": "N.m", "q[1]": "rad", "qd[2]": "rad/s",
                "theta[1]": "rad", "thetad[2]": "rad/s", "constraint_error": "m",
                "hand_mass_kg": "kg", "stiffness_fe_nm_per_rad": "N.m/rad",
                "hand_inertia_zz_kgm2": "kg.m2", "q0[1]": "rad", "max_step_s": "s"}
    for name, unit in expected.items():
        assert v[name].unit == unit, name
    assert {u.name for u in md.unitDefinitions} >= set(expected.values())
    for name in OUTPUTS:
        assert v[name].causality == "output" and v[name].initial == "exact"
    for name in INPUTS:
        assert v[name].causality == "input"
    assert all(u.dependencies == [] for u in md.outputs)      # no direct feedthrough
    assert "exudyn" in md.description and "1.13" in md.description
    # every parameter's start is its default in the plant's own classes (issue 16: not a
    # literal compared with itself), with the FMI type of the default
    defaults = {**w.WristParams().as_dict(), **dataclasses.asdict(w.StepperSettings())}
    assert {n for n, x in v.items() if x.causality == "parameter"} == {
        *defaults, "q0[1]", "q0[2]", "qd0[1]", "qd0[2]"}
    convert = {"Real": float, "Integer": int, "Boolean": lambda x: x == "true"}
    for name, value in defaults.items():
        assert v[name].type == {bool: "Boolean", int: "Integer", float: "Real"}[type(value)]
        assert convert[v[name].type](v[name].start) == value, name
    with zipfile.ZipFile(wrist_fmu) as z:
        names = z.namelist()
        slavemodule = z.read("resources/slavemodule.txt").decode().strip()
    package = slavemodule.removesuffix("_slave")
    assert package.startswith("exocosim_wrist_plant_") and len(package) == 31   # 10-hex tag
    shipped = {n.removeprefix(f"resources/{package}/") for n in names
               if n.startswith(f"resources/{package}/")}
    assert shipped == {p.name for p in (Path(w.__file__).parent).glob("*.py")}
    assert {f"resources/{slavemodule}.py", f"resources/{package}_base.py"} <= set(names)


def test_outputs_equal_direct_stepping_to_the_last_digit(open_plant):
    params = {"axis_offset_m": 0.003, "hand_mass_kg": 0.5, "q0[1]": 0.1, "q0[2]": 0.3,
              "qd0[2]": -0.4}
    plant = open_plant()
    plant.init(params)
    np.testing.assert_array_equal(plant.outputs()[:2], [0.1, 0.3])
    n = 400
    fmu_out = np.array([plant.step(k * 1e-3, 1e-3, inputs(k)) for k in range(n)])
    p = w.WristParams(axis_offset_m=0.003, hand_mass_kg=0.5)
    np.testing.assert_array_equal(fmu_out, direct(p, (0.1, 0.3), (0.0, -0.4), n))
    assert np.ptp(fmu_out[:, 1]) > 0.01


@pytest.mark.parametrize("full_restart", [False, True])
def test_input_jump_settings_reach_the_stepper(open_plant, full_restart):
    """restart_on_input_change and full_restart are FMU parameters: each combination gives
    exactly the direct stepper's outputs with the same settings, and they differ."""
    n, runs = 60, {}
    for restart in (True, False):
        plant = open_plant(f"p{restart}{full_restart}")
        plant.fmu.setupExperiment(startTime=0.0)
        plant.fmu.setBoolean([plant.vr["restart_on_input_change"], plant.vr["full_restart"]],
                             [restart, full_restart])
        plant.fmu.enterInitializationMode()
        plant.fmu.exitInitializationMode()
        runs[restart] = np.array([plant.step(k * 1e-3, 1e-3, inputs(k)) for k in range(n)])
        settings = w.StepperSettings(restart_on_input_change=restart, full_restart=full_restart)
        np.testing.assert_array_equal(runs[restart], direct(w.WristParams(), (0.0, 0.0),
                                                            (0.0, 0.0), n, settings=settings))
    assert np.max(np.abs(runs[True][:, :2] - runs[False][:, :2])) > 1e-9


def test_two_instances_are_independent(open_plant):
    a, b = open_plant("a"), open_plant("b")
    a.init({"q0[2]": 0.2})
    b.init({"q0[2]": -0.3, "stiffness_fe_nm_per_rad": 2.5})
    n = 200
    out_a, out_b = [], []
    for k in range(n):                               # interleaved, different inputs
        out_a.append(a.step(k * 1e-3, 1e-3, inputs(k)))
        out_b.append(b.step(k * 1e-3, 1e-3, inputs(k, scale=-0.5)))
    p = w.WristParams()
    np.testing.assert_array_equal(np.array(out_a), direct(p, (0.0, 0.2), (0.0, 0.0), n))
    np.testing.assert_array_equal(
        np.array(out_b),
        direct(p.replace(stiffness_fe_nm_per_rad=2.5), (0.0, -0.3), (0.0, 0.0), n, scale=-0.5))


def test_any_communication_step_size(open_plant):
    plant = open_plant()
    plant.init()
    t = 0.0
    for h in (1e-3, 0.37e-3, 4e-3, 1e-3):
        for _ in range(5):
            plant.step(t, h, inputs(0))
            t += h
    with w.WristStepper() as s:
        s.set_inputs(inputs(0))
        t = 0.0
        for h in (1e-3, 0.37e-3, 4e-3, 1e-3):
            for _ in range(5):
                s.advance_to(t + h)
                t += h
        np.testing.assert_array_equal(plant.outputs()[:4], np.concatenate(s.state()[:2]))


def test_reset_starts_over(open_plant):
    plant = open_plant()
    plant.init({"q0[1]": 0.05})
    first = [plant.step(k * 1e-3, 1e-3, inputs(k)) for k in range(20)]
    plant.fmu.reset()
    plant.init({"q0[1]": 0.05})
    again = [plant.step(k * 1e-3, 1e-3, inputs(k)) for k in range(20)]
    np.testing.assert_array_equal(first, again)


def test_bad_parameter_fails_initialization_with_a_message(open_plant):
    plant = open_plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.setReal([plant.vr["crank_length_m"]], [0.01])
    plant.fmu.enterInitializationMode()
    with pytest.raises(fmpy.fmi1.FMICallException):
        plant.fmu.exitInitializationMode()
    assert any("linkage is singular or cannot close" in m for m in plant.messages)


def test_step_errors_are_reported_not_fatal(open_plant):
    plant = open_plant()
    plant.init()
    plant.step(0.0, 1e-3, inputs(0))
    with pytest.raises(fmpy.fmi1.FMICallException):
        plant.fmu.doStep(0.5, 1e-3)                   # not where the plant is
    assert any("steps must follow each other" in m for m in plant.messages)
    with pytest.raises(fmpy.fmi1.FMICallException):
        plant.step(1e-3, 1e-3, [math.nan] + inputs(1)[1:])
    assert any("not finite" in m for m in plant.messages)
    # the instance is still usable after a refused step
    y = plant.step(1e-3, 1e-3, inputs(1))
    assert np.all(np.isfinite(y))


def test_parameters_are_fixed_after_initialization(open_plant):
    plant = open_plant()
    plant.init()
    with pytest.raises(fmpy.fmi1.FMICallException):
        plant.fmu.setReal([plant.vr["hand_mass_kg"]], [0.7])


@pytest.mark.parametrize("case, params, settings", [
    ("full_restart", {}, {"full_restart": True}),
    ("no_restart", {}, {"restart_on_input_change": False}),
    ("default", {}, {}),
    ("offset", {"axis_offset_m": 0.003, "hand_mass_kg": 0.5}, {}),
])
def test_signals_equal_the_pre_refactor_plant(open_plant, case, params, settings):
    """The same 100 steps as tests/fmus/data/make_wrist_reference.py ran on the one-module
    plant of commit 726b7a5. Without the closed-form acceleration shift (full restarts, or
    integrating through the input jumps) the signals are bit-identical. With it (the
    defaults) the shift now uses the reduced model's M and psi' instead of its own copy: the
    same closed form in another order of operations, 2e-15 relative in the shift, which moves
    Newton's converged state by round-off; measured 4.5e-12 rad after 100 steps."""
    ref = np.load(DATA / "wrist_plant_reference_726b7a5.npz")
    plant = open_plant(case)
    plant.fmu.setupExperiment(startTime=0.0)
    start = {"q0[1]": 0.1, "q0[2]": 0.3, "qd0[1]": 0.0, "qd0[2]": -0.4, **params}
    for name, value in start.items():
        plant.fmu.setReal([plant.vr[name]], [value])
    for name, value in settings.items():
        plant.fmu.setBoolean([plant.vr[name]], [value])
    plant.fmu.enterInitializationMode()
    plant.fmu.exitInitializationMode()
    out = np.array([plant.step(k * 1e-3, 1e-3, inputs(k)) for k in range(100)])
    if settings:
        np.testing.assert_array_equal(out, ref[case])
    else:
        assert np.max(np.abs(out[:, :8] - ref[case][:, :8])) < 2e-11
        assert np.max(np.abs(out[:, 8] - ref[case][:, 8])) < 1e-15    # loop closure, m
    assert np.ptp(out[:, 1]) > 1e-3                                   # it moved
