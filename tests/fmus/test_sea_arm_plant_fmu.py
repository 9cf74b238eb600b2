"""The sea_arm_plant FMU (pythonfmu, built from plant/sea_arm/ by fmus/python_plant.py) through
fmpy, against the Exudyn model stepped directly."""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosim.errors import BuildError
from plant.sea_arm.params import SeaArmParams
from plant.sea_arm.stepper import SeaArmStepper

H = 1e-3


def inputs(k: int, n: int = 3) -> list[float]:
    """Motor torques holding the arm against gravity and moving it, a wearer torque, a small
    disturbance: u[n], tau_e[n], tau_dist[n]."""
    t = k * H
    u = [6.0 * math.sin(2.0 * t + j) for j in range(n)]
    tau_e = [0.5 * math.cos(3.0 * t + j) for j in range(n)]
    dist = [0.05 * math.sin(40.0 * t + j) for j in range(n)]
    return u + tau_e + dist


def test_model_description_is_valid_and_has_the_arm_contract_ports(plant_fmu):
    path = plant_fmu("sea_arm_plant")
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    io = {v.name: (v.causality, v.unit) for v in md.modelVariables
          if v.causality in ("input", "output")}
    for port, unit in (("u", "N.m"), ("tau_e", "N.m"), ("tau_dist", "N.m")):
        assert [io[f"{port}[{i}]"] for i in (1, 2, 3)] == [("input", unit)] * 3
    for port, unit in (("q", "rad"), ("qd", "rad/s"), ("theta", "rad"), ("thetad", "rad/s"),
                       ("tau_o", "N.m")):
        assert [io[f"{port}[{i}]"] for i in (1, 2, 3)] == [("output", unit)] * 3
    assert len(io) == 24
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert params["sea_stiffness_nm_per_rad[4]"].unit == "N.m/rad"
    assert float(params["friction_viscous_nms_per_rad[4]"].start) == -18.632
    assert "exudyn" in md.description


def test_fmu_equals_the_model_stepped_directly_to_the_last_digit(plant_fmu, open_plant_fmu):
    path = plant_fmu("sea_arm_plant")
    plant = open_plant_fmu(path)
    q0 = [0.2, 0.4, 0.9]
    plant.init({f"q0[{i + 1}]": v for i, v in enumerate(q0)})
    with SeaArmStepper(SeaArmParams(), q0=q0) as st:
        for k in range(400):
            out = plant.step(k * H, H, inputs(k))
            st.set_inputs(inputs(k))
            st.advance_to(k * H + H)          # what doStep(t, h) computes
            np.testing.assert_array_equal(out, st.outputs())
    assert np.abs(out[:3] - q0).max() > 0.01          # it moved


def test_two_instances_stay_independent(plant_fmu, open_plant_fmu):
    path = plant_fmu("sea_arm_plant")
    a, b = open_plant_fmu(path, "a"), open_plant_fmu(path, "b")
    a.init({"q0[3]": 0.5})
    b.init()
    alone = open_plant_fmu(path, "alone")
    alone.init({"q0[3]": 0.5})
    for k in range(100):
        ya = a.step(k * H, H, inputs(k))
        b.step(k * H, H, [10.0] * 3 + [0.0] * 6)
        y_alone = alone.step(k * H, H, inputs(k))
    np.testing.assert_array_equal(ya, y_alone)


def test_parameters_change_the_plant(plant_fmu, open_plant_fmu):
    """A stiffer series spring: the same motor torque deflects it less (tau_o = K (theta - q)
    is the same torque, theta - q is smaller)."""
    path = plant_fmu("sea_arm_plant")
    soft, stiff = open_plant_fmu(path, "soft"), open_plant_fmu(path, "stiff")
    soft.init()
    stiff.init({f"sea_stiffness_nm_per_rad[{j}]": 4000.0 for j in (1, 2, 4)})
    for k in range(200):
        y_soft = soft.step(k * H, H, [8.0, 8.0, 4.0] + [0.0] * 6)
        y_stiff = stiff.step(k * H, H, [8.0, 8.0, 4.0] + [0.0] * 6)
    defl = lambda y: np.abs(y[6:9] - y[0:3]).max()
    assert defl(y_stiff) < 0.5 * defl(y_soft)


@pytest.mark.parametrize("name, value", [("sea_stiffness_nm_per_rad[2]", 0.0),
                                         ("rotor_inertia_kgm2[4]", -1.0),
                                         ("stop_upper_rad[1]", -0.5)])
def test_bad_parameters_fail_initialization_naming_the_parameter(plant_fmu, open_plant_fmu,
                                                                 name, value):
    plant = open_plant_fmu(plant_fmu("sea_arm_plant"))
    with pytest.raises(fmpy.fmi1.FMICallException):
        plant.init({name: value})
    assert any(name in m for m in plant.messages), plant.messages


@pytest.mark.parametrize("active, message", [(126, "unknown: \\[6\\]"), (0, "empty"),
                                             (421, "increasing")])
def test_bad_active_joints_are_refused_at_build(plant_fmu, active, message):
    with pytest.raises(BuildError, match=message):
        plant_fmu("sea_arm_plant", active_joints=active)


def test_all_five_joints_give_five_channels(plant_fmu, open_plant_fmu):
    path = plant_fmu("sea_arm_plant", active_joints=12345)
    md = fmpy.read_model_description(str(path))
    assert sum(v.causality == "output" for v in md.modelVariables) == 25
    plant = open_plant_fmu(path)
    plant.init()
    with SeaArmStepper(SeaArmParams(active_joints=(1, 2, 3, 4, 5))) as st:
        for k in range(50):
            out = plant.step(k * H, H, inputs(k, 5))
            st.set_inputs(inputs(k, 5))
            st.advance_to(k * H + H)          # what doStep(t, h) computes
    np.testing.assert_array_equal(out, st.outputs())


def test_simulate_fmu_runs_it(plant_fmu):
    """fmpy's own master runs the FMU (a lab's importer): the arm hangs still without input
    and the shoulder, started flexed, falls back toward the rest pose (its gravity torque, about
    10 N.m, beats J2's 2.25 N.m of cable friction)."""
    path = plant_fmu("sea_arm_plant")
    res = fmpy.simulate_fmu(str(path), stop_time=0.5, step_size=H, output_interval=H,
                            start_values={"q0[2]": 1.0}, fmi_call_logger=None)
    assert res["q[2]"][-1] < 1.0 - 0.05
    assert abs(res["q[1]"][-1]) < 1e-3
