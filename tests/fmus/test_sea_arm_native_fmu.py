"""The sea_arm_plant_native FMU (the SEA arm's reduced model in C, fmus/native_build.py):
valid for FMI 2 and 3 and for other joint sets, no Python needed, the sea_arm_plant's ports,
its Python twin to 1e-12, the integrator's order and its error against an independent
stiff solver, the Exudyn arm over 3 s, the rotors' initial state, located errors."""

from __future__ import annotations

import math
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from fmus import registry
from fmus.plant_table import read_table
from plant.sea_arm import dynamics
from plant.sea_arm import native as arm_native
from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParameterError, SeaArmParams
from plant.sea_arm.stepper import SeaArmStepper, StepperSettings

TABLE = read_table(Path(__file__).resolve().parents[2] / "plant" / "sea_arm")
H = 1e-3


def names(n: int) -> tuple[list[str], list[str]]:
    ins = [f"{p}[{i}]" for p, *_ in TABLE["INPUTS"] for i in range(1, n + 1)]
    outs = [f"{p}[{i}]" for p, *_ in TABLE["OUTPUTS"] for i in range(1, n + 1)]
    return ins, outs


@pytest.fixture(scope="module")
def native(tmp_path_factory: pytest.TempPathFactory):
    """native(fmi_version="2.0", active_joints=124) -> Path of the built FMU."""
    build_dir = tmp_path_factory.mktemp("native_arm")
    cache: dict[tuple, Path] = {}

    def get(version: str = "2.0", active_joints: int = 124) -> Path:
        key = (version, active_joints)
        if key not in cache:
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(registry, "BUILD_DIR", build_dir)
                mp.setattr(registry, "_PROVIDERS", ("fmus.native_build",))
                mp.setattr(registry, "_loaded", False)
                mp.setattr(registry, "_REGISTRY", {})
                cache[key] = registry.builtin_path("sea_arm_plant_native", version,
                                                   active_joints=active_joints)
        return cache[key]

    return get


def smooth_inputs(k: int) -> list[float]:
    """Motor torques that lift J1 and J2 and push J4 against its friction (it sticks), and a
    smooth wearer torque; u[3], tau_e[3], tau_dist[3]."""
    t = k * H
    u = [2 + 6 * math.sin(1.1 * t), 3 + 8 * math.sin(0.7 * t), 1 + 3 * math.sin(1.3 * t)]
    te = [0.5 * math.sin(2 * t), 0.3 * math.cos(1.5 * t), 0.2 * math.sin(3 * t)]
    return [*u, *te, 0.0, 0.0, 0.0]


def step_all(d, rows, outs) -> np.ndarray:
    ins = names(3)[0]
    out = np.empty((len(rows), len(outs)))
    for k, u in enumerate(rows):
        d.set(dict(zip(ins, u)))
        d.step(k * H, H)
        out[k] = d.get(outs)
    return out


@pytest.mark.parametrize("version, joints", [("2.0", 124), ("3.0", 124), ("2.0", 12345)])
def test_valid_with_its_sources_inside(native, version, joints):
    path = native(version, joints)
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as zf:
        listed = set(zf.namelist())
    assert {"sources/sea_arm_native.c", "sources/sea_arm_plant_native_kernels.c",
            "sources/sea_arm_plant_native_consts.h"} <= listed
    n = len(str(joints))
    md = fmpy.read_model_description(str(path))
    var = {v.name: v for v in md.modelVariables}
    ins, outs = names(n)
    assert all(var[v].causality == "input" for v in ins)
    assert all(var[v].causality == "output" for v in outs)
    for name, _, unit, _ in (*TABLE["INPUTS"], *TABLE["OUTPUTS"]):
        assert var[f"{name}[1]"].unit == unit
    p = SeaArmParams()
    for key, value in p.as_dict().items():             # every runtime parameter, same start
        if key.split("[")[0] in arm_native.RUNTIME_PARAMETERS:
            assert float(var[key].start) == value, key
    res = fmpy.simulate_fmu(str(path), stop_time=0.2, step_size=H, output=outs[:n])
    assert np.all(np.isfinite(res[outs[0]]))


def test_needs_no_python(native, tmp_path):
    with zipfile.ZipFile(native()) as zf:
        zf.extractall(tmp_path)
    lib = next((tmp_path / "binaries").glob("*/sea_arm_plant_native.so"))
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(lib)], capture_output=True,
                               text=True, check=True).stdout
    assert "Py" not in undefined
    assert "python" not in subprocess.run(["ldd", str(lib)], capture_output=True,
                                          text=True).stdout.lower()


def test_equals_its_python_twin(native, open_fmu):
    """The FMU and NativeSeaArm (the same kernels under numba), 1000 steps with torques
    beyond the motors' limit (clipped) and white noise, to 1e-12."""
    rng = np.random.default_rng(8)
    rows = [[*(np.array(smooth_inputs(k)[:3]) * 10), *rng.normal(0, 0.5, 3), *rng.normal(0, 0.1,
                                                                                     3)]
            for k in range(1000)]
    d = open_fmu(native())
    d.setup({"q0[2]": 0.4, "qd0[1]": 0.2, "torque_limit_nm[1]": 30.0})
    p = SeaArmParams().replace(**{"torque_limit_nm[1]": 30.0})
    twin = arm_native.NativeSeaArm(p, q0=[0.0, 0.4, 0.0], qd0=[0.2, 0.0, 0.0])
    outs = names(3)[1]
    out = step_all(d, rows, outs)
    for u in rows:
        twin.step(u, H)
    np.testing.assert_allclose(out[-1], twin.outputs(), rtol=1e-12, atol=1e-12)


def test_the_rotors_start_holding_the_arms_weight(native, open_fmu):
    """theta0 = q0 + K^-1 g(q0): tau_o at the start is the gravity torque of the reference
    model (SeaArmModel.g), and a step with u = tau_o leaves the arm almost at rest."""
    q0 = np.array([0.3, 0.5, 0.8])
    d = open_fmu(native())
    d.setup({f"q0[{i + 1}]": q for i, q in enumerate(q0)})
    g = SeaArmModel().g(q0)
    np.testing.assert_allclose(d.get(["tau_o[1]", "tau_o[2]", "tau_o[3]"]), g, rtol=1e-12)
    np.testing.assert_allclose(d.get(["theta[1]", "theta[2]", "theta[3]"]), q0 + g / 1000.0,
                               rtol=1e-12)
    d.set({f"u[{i + 1}]": x for i, x in enumerate(g)})
    d.step(0.0, H)
    assert np.abs(d.get(["q[1]", "q[2]", "q[3]"]) - q0).max() < 1e-9


def test_second_order_in_the_sub_step(native, open_fmu):
    """Errors at sub-steps of 1, 0.5, 0.25 ms against 1/32 ms over 0.3 s of a hard input
    (no spring damping, white-noise wearer torque): the fitted slope is 2."""
    rng = np.random.default_rng(3)
    rows = [[*smooth_inputs(k)[:3], *rng.normal(0, 0.5, 3), 0, 0, 0] for k in range(300)]
    undamped = {f"sea_damping_nms_per_rad[{j}]": 0.0 for j in range(1, 6)}

    def run(max_step: float) -> np.ndarray:
        d = open_fmu(native(), f"s{max_step}")
        d.setup({**undamped, "max_step_s": max_step})
        return step_all(d, rows, ["q[1]", "q[2]", "q[3]"])

    ref = run(H / 32)
    steps = np.array([1e-3, 5e-4, 2.5e-4])
    errors = np.array([np.abs(run(s) - ref).max() for s in steps])
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert 1.8 < slope < 2.4, (errors, slope)
    assert errors[1] < 3e-6                               # the default 0.5 ms sub-step


@pytest.mark.slow
def test_within_its_error_estimate_of_an_independent_stiff_solver(native, open_fmu):
    """scipy's Radau (implicit, order 5, rtol 1e-10) on the plant's derivative (pinned to the
    numpy reference in test_native_kernels.py), per 1 ms interval with the inputs held, over
    0.15 s of the hard input: the FMU at its default 0.5 ms sub-step is within 2e-6 rad (its
    second-order error; 4x less at 0.25 ms)."""
    p = SeaArmParams(sea_damping_nms_per_rad=(0.0,) * 5)
    twin = arm_native.NativeSeaArm(p)
    rng = np.random.default_rng(3)
    rows = [[*smooth_inputs(k)[:3], *rng.normal(0, 0.5, 3), 0, 0, 0] for k in range(150)]
    d = open_fmu(native())
    d.setup({f"sea_damping_nms_per_rad[{j}]": 0.0 for j in range(1, 6)})
    q_fmu = step_all(d, rows, ["q[1]", "q[2]", "q[3]"])
    x, work, q_ref = twin.x.copy(), dynamics.scratch(3), []
    xdot = np.empty(12)
    for u in rows:
        uu, tau = np.array(u[:3]), np.array(u[3:6])

        def f(t, y, uu=uu, tau=tau):
            dynamics.derivative(*twin.chain, twin.jp, *twin.law, y, uu, tau, xdot, work)
            return xdot.copy()

        x = solve_ivp(f, (0.0, H), x, method="Radau", rtol=1e-10, atol=1e-12).y[:, -1]
        q_ref.append(x[:3])
    err = np.abs(q_fmu - np.array(q_ref)).max()
    assert np.abs(np.array(q_ref)).max() > 1e-3 and err < 2e-6, err


@pytest.mark.slow
def test_matches_the_exudyn_arm_within_their_error_estimates(native, open_fmu):
    """3 s of smooth torques: J1 and J2 lift and slide, J4 sticks in its friction. The Exudyn
    arm (generalized-alpha, second order) converges to this FMU as its internal step shrinks:
    9.3e-6, 2.2e-6, 5.2e-7 rad at 1, 0.5, 0.25 ms; its Richardson extrapolation from 0.5 and
    0.25 ms is 7e-8 rad from the FMU at 0.125 ms sub-steps, whose own error at the default
    0.5 ms is 1.0e-6 rad. Asserted: the default FMU within 2e-6 rad of Exudyn at 0.25 ms,
    and the two extrapolations within 3e-7 rad."""
    rows = [smooth_inputs(k) for k in range(3000)]
    outs = ["q[1]", "q[2]", "q[3]"]
    fmu = {}
    for max_step in (5e-4, 1.25e-4):
        d = open_fmu(native(), f"m{max_step}")
        d.setup({"max_step_s": max_step})
        fmu[max_step] = step_all(d, rows, outs)
    ex = {}
    for h_int in (5e-4, 2.5e-4):
        with SeaArmStepper(settings=StepperSettings(max_step_s=h_int)) as s:
            out = []
            for u in rows:
                s.set_inputs(u)
                s.step(H)
                out.append(s.outputs()[:3])
        ex[h_int] = np.array(out)
    q = fmu[1.25e-4]
    assert np.ptp(q[:, 0]) > 0.3 and np.ptp(q[:, 1]) > 0.5 and np.ptp(q[:, 2]) < 0.01
    assert np.abs(fmu[5e-4] - ex[2.5e-4]).max() < 2e-6
    richardson = (4 * ex[2.5e-4] - ex[5e-4]) / 3
    assert np.abs(richardson - q).max() < 3e-7


@pytest.mark.parametrize("params, words", [
    ({"stop_lower_rad[2]": 0.1}, ["stop_lower_rad[2]", "contain the rest pose"]),
    ({"sea_stiffness_nm_per_rad[4]": 0.0}, ["sea_stiffness_nm_per_rad[4]", "> 0"]),
    ({"friction_sign_velocity_rad_s": 0.0}, ["friction_sign_velocity_rad_s"]),
    ({"newton_tol": 0.0}, ["newton_tol"]),
])
def test_bad_parameters_are_named_at_initialization(native, open_fmu, params, words):
    d = open_fmu(native(), logging_on=True)
    with pytest.raises(FMICallException):
        d.setup(params)
    assert all(w in d.log_text() for w in words), d.log_text()


def test_smooth_updates_out_of_range_is_named(native, open_fmu):
    d = open_fmu(native(), logging_on=True)
    with pytest.raises(FMICallException):
        d.setup({"smooth_updates": 0})
    assert "smooth_updates" in d.log_text()


def test_a_non_finite_input_is_refused_with_its_name(native, open_fmu):
    d = open_fmu(native(), logging_on=True)
    d.setup()
    d.set({"tau_e[2]": float("inf")})
    with pytest.raises(FMICallException):
        d.step(0.0, H)
    assert "tau_e[2]" in d.log_text()


def test_an_unlocked_j0_is_refused_at_build():
    with pytest.raises(SeaArmParameterError, match="j0_locked"):
        arm_native.constants(SeaArmParams(j0_locked=False))


def test_passes_the_arm_contract(native):
    from cosim.contract import check_plant

    report = check_plant(native(), "arm", {}, sizes={"n": 3})
    assert report.passed, report.render()
