"""The wrist_plant_native FMU (the reduced wrist in C, fmus/native_build.py) through fmpy and
through a plain-C importer: valid for FMI 2 and 3, no Python needed, the wrist_plant's ports,
the same numbers as its Python twin, RK4's order, static equilibria (a physical law), the
Exudyn plant over paper A's Fig. 3 torque history, located errors."""

from __future__ import annotations

import logging
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmus import c_drive, registry
from fmus.plant_table import read_table
from plant.wrist import StepperSettings, WristParams, WristStepper
from plant.wrist.native import NativeWrist
from plant.wrist.reduced import WristModel

PACKAGE = Path(__file__).resolve().parents[2] / "plant" / "wrist"
TABLE = read_table(PACKAGE)
INPUTS = [f"{n}[{i}]" for n, *_ in TABLE["INPUTS"] for i in (1, 2)]
OUTPUTS = ["q[1]", "q[2]", "qd[1]", "qd[2]", "theta[1]", "theta[2]", "thetad[1]",
           "thetad[2]", "constraint_error"]


@pytest.fixture(scope="module")
def native(tmp_path_factory: pytest.TempPathFactory):
    """native(fmi_version="2.0") -> Path of the built wrist_plant_native."""
    build_dir = tmp_path_factory.mktemp("native_fmus")
    cache: dict[str, Path] = {}

    def get(version: str = "2.0") -> Path:
        if version not in cache:
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(registry, "BUILD_DIR", build_dir)
                mp.setattr(registry, "_PROVIDERS", ("fmus.native_build",))
                mp.setattr(registry, "_loaded", False)
                mp.setattr(registry, "_REGISTRY", {})
                cache[version] = registry.builtin_path("wrist_plant_native", version)
        return cache[version]

    return get


def history(steps: int, seed: int = 1) -> np.ndarray:
    """Per-step inputs in the FMU's order: smooth actuator and wearer torques, tremor and a
    disturbance above 10 Hz (N.m)."""
    t = 1e-3 * np.arange(steps)
    rng = np.random.default_rng(seed)
    cols = [0.3 * np.sin(5 * t) + 0.05, 0.3 * np.sin(4.1 * t) - 0.1,
            0.05 * np.sin(2 * t) + 0.1, 0.05 + 0.0 * t, 0.02 * np.sin(31 * t),
            0.02 * np.cos(29 * t), 0.003 * np.sin(80 * t + rng.uniform()),
            0.003 * np.cos(70 * t)]
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_valid_with_its_sources_inside(native, version):
    path = native(version)
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    for f in ("wrist_native.c", "wrist_plant_native_kernels.c", "wrist_plant_native_kernels.h",
              "wrist_plant_native_consts.h", "wrist_plant_native_vars.h", "README.txt"):
        assert f"sources/{f}" in names
    md = fmpy.read_model_description(str(path))
    assert "no python" in md.description.lower()


def test_ports_units_and_parameters_are_the_wrist_plants(native):
    md = fmpy.read_model_description(str(native()))
    var = {v.name: v for v in md.modelVariables}
    for key, causality in (("INPUTS", "input"), ("OUTPUTS", "output")):
        for name, size, unit, _ in TABLE[key]:
            for elem in ([name] if size is None else [f"{name}[{i}]" for i in (1, 2)]):
                assert var[elem].causality == causality and var[elem].unit == unit
    p = WristParams()
    for name in ("gravity_z_mps2", "stiffness_fe_nm_per_rad", "rom_fe_max_rad",
                 "stop_stiffness_nm_per_rad", "torque_limit_nm"):
        assert var[name].causality == "parameter"
        assert float(var[name].start) == getattr(p, name)
        assert var[name].unit == WristParams.unit_of(name)
    assert var["q0[1]"].causality == var["max_step_s"].causality == "parameter"


def test_needs_no_python_and_runs_in_a_c_importer(native, open_fmu, tmp_path):
    """No Python symbol or library in the binary; a C program (fmus/c/fmi2_drive.c) loads it
    and produces the numbers fmpy gets, to the last bit."""
    path = native()
    folder = tmp_path / "x"
    with zipfile.ZipFile(path) as zf:
        zf.extractall(folder)
    lib = next((folder / "binaries").glob("*/wrist_plant_native.so"))
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(lib)], capture_output=True,
                               text=True, check=True).stdout
    assert "Py" not in undefined and "fmi2" not in undefined
    assert "python" not in subprocess.run(["ldd", str(lib)], capture_output=True,
                                          text=True).stdout.lower()
    rows = history(500)
    res = c_drive.drive(c_drive.compile_drive(tmp_path), path, INPUTS, OUTPUTS[:4], 1e-3, 500,
                        rows, {"q0[2]": 0.2}, every=100)
    d = open_fmu(path)
    d.setup({"q0[2]": 0.2})
    ref = []
    for k, u in enumerate(rows):
        d.set(dict(zip(INPUTS, u)))
        d.step(1e-3 * k, 1e-3)
        if (k + 1) % 100 == 0:
            ref.append(d.get(OUTPUTS[:4]))
    assert res.rows.shape == (5, 5) and res.cpu_us_per_step > 0
    np.testing.assert_array_equal(res.rows[:, 1:], np.array(ref))


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_equals_its_python_twin(native, open_fmu, version):
    """The FMU and NativeWrist (the same kernels under numba) over 2000 steps, with actuator
    torques beyond the limit (clipped), to 1e-12."""
    d = open_fmu(native(version))
    d.setup({"q0[1]": 0.1, "q0[2]": 0.3, "qd0[2]": -0.5})
    twin = NativeWrist(q0=(0.1, 0.3), qd0=(0.0, -0.5))
    rows = history(2000)
    rows[:, :2] *= 5.0                                   # up to 1.75 N.m: clipped at 1
    out = np.empty((2000, 9))
    for k, u in enumerate(rows):
        d.set(dict(zip(INPUTS, u)))
        d.step(1e-3 * k, 1e-3)
        out[k] = d.get(OUTPUTS)
        twin.step(u, 1e-3)
    np.testing.assert_allclose(out[-1], twin.outputs(), rtol=1e-12, atol=1e-14)
    assert np.all(out[:, 8] == 0.0)                      # the loops close by construction


def test_clips_the_actuator_torques_at_the_limit(native, open_fmu, run_fmu):
    rows = {"tau_exo[1]": np.full(300, 5.0), "tau_exo[2]": np.full(300, -7.0)}
    a, b = open_fmu(native(), "a"), open_fmu(native(), "b")
    a.setup({"torque_limit_nm": 0.5})
    b.setup({"torque_limit_nm": 0.5})
    out_a = run_fmu(a, rows, OUTPUTS, 1e-3, 300)
    out_b = run_fmu(b, {k: np.sign(v) * 0.5 for k, v in rows.items()}, OUTPUTS, 1e-3, 300)
    np.testing.assert_array_equal(out_a, out_b)


def test_one_long_step_equals_its_sub_steps(native, open_fmu, run_fmu):
    """Timing contract: doStep(t, 4 ms) = four doStep(1 ms) with the inputs held (4 RK4
    sub-steps of 1 ms either way), bit for bit; outputs after doStep(t, h) are at t + h."""
    u = {"tau_human[2]": np.full(40, 0.2), "tau_exo[1]": np.full(40, 0.1)}
    a, b = open_fmu(native(), "a"), open_fmu(native(), "b")
    a.setup()
    b.setup()
    long = run_fmu(a, {k: v[:10] for k, v in u.items()}, OUTPUTS, 4e-3, 10)
    short = run_fmu(b, u, OUTPUTS, 1e-3, 40)
    np.testing.assert_array_equal(long, short[3::4])


def test_rk4_is_fourth_order_in_its_sub_step(native, open_fmu, run_fmu):
    """Errors at sub-steps of 8, 4, 2 ms within 8 ms communication steps against 1/8 ms:
    the fitted slope is 4 (pathsim style)."""
    u = {"tau_human[1]": 0.3 * np.sin(0.05 * np.arange(100)),
         "tau_human[2]": 0.4 * np.cos(0.03 * np.arange(100))}

    def run(max_step: float) -> np.ndarray:
        d = open_fmu(native(), f"s{max_step}")
        d.setup({"max_step_s": max_step, "q0[2]": 0.5, "qd0[1]": 2.0})
        return run_fmu(d, u, OUTPUTS[:2], 8e-3, 100)

    ref = run(1.25e-4)
    steps = np.array([8e-3, 4e-3, 2e-3])
    errors = np.array([np.abs(run(s) - ref).max() for s in steps])
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert 3.6 < slope < 4.4, (errors, slope)


@pytest.mark.parametrize("tau", [(0.0, 0.0), (0.05, 1.5), (-0.4, -2.0)])
def test_settles_at_the_static_equilibrium(native, tau):
    """With constant wearer torques the damped wrist comes to rest where h(q, 0) = tau
    (gravity, passive stiffness and, for the larger torques, the range-of-motion stops):
    WristModel.equilibrium solves that by Newton, independently of any integrator."""
    q_eq = WristModel(backend="python").equilibrium(tau_q=tau, q_guess=(0.0, 0.3))
    sig = np.zeros(2, dtype=[("time", float), ("tau_human[1]", float), ("tau_human[2]", float)])
    sig["time"] = [0.0, 1.0]
    sig["tau_human[1]"], sig["tau_human[2]"] = tau
    res = fmpy.simulate_fmu(str(native()), stop_time=60.0, step_size=1e-3,
                            output_interval=1.0, input=sig, output=["q[1]", "q[2]"])
    np.testing.assert_allclose([res["q[1]"][-1], res["q[2]"][-1]], q_eq, atol=1e-7)
    beyond = q_eq[1] > WristParams().rom_fe_max_rad or q_eq[1] < WristParams().rom_fe_min_rad
    assert beyond == (abs(tau[1]) >= 1.5)              # the large torques do reach a stop


@pytest.mark.parametrize("params, words", [
    ({"stiffness_coupling_nm_per_rad": 3.0}, ["stiffness", "positive semi-definite"]),
    ({"rom_fe_min_rad": 1.5}, ["rom_fe_min_rad", "below rom_fe_max_rad"]),
    ({"torque_limit_nm": 0.0}, ["torque_limit_nm", "> 0"]),
    ({"rom_rud_max_rad": 1.4}, ["rom_rud_max_rad", "cannot close"]),
    ({"max_step_s": -1e-3}, ["max_step_s"]),
])
def test_bad_parameters_are_named_at_initialization(native, open_fmu, params, words):
    d = open_fmu(native(), logging_on=True)
    with pytest.raises(FMICallException):
        d.setup(params)
    text = d.log_text()
    assert all(w in text for w in words), text


def test_a_non_finite_input_is_refused_with_its_name(native, open_fmu):
    d = open_fmu(native(), logging_on=True)
    d.setup()
    d.set({"tau_tremor[2]": float("nan")})
    with pytest.raises(FMICallException):
        d.step(0.0, 1e-3)
    assert "tau_tremor[2]" in d.log_text()


def test_instances_are_independent(native, open_fmu, run_fmu):
    u = {"tau_human[2]": np.full(200, 0.1)}
    a, b, c = (open_fmu(native(), n) for n in "abc")
    a.setup({"gravity_z_mps2": -9.81})
    b.setup({"gravity_z_mps2": 0.0})
    c.setup({"gravity_z_mps2": -9.81})
    out_a, out_b = [], []
    for k in range(200):                                 # a and b interleaved
        out_a.append(run_fmu(a, {n: v[k:k + 1] for n, v in u.items()}, OUTPUTS, 1e-3, 1,
                             t0=1e-3 * k))
        out_b.append(run_fmu(b, {n: v[k:k + 1] for n, v in u.items()}, OUTPUTS, 1e-3, 1,
                             t0=1e-3 * k))
    np.testing.assert_array_equal(np.concatenate(out_a), run_fmu(c, u, OUTPUTS, 1e-3, 200))
    assert np.abs(np.concatenate(out_a) - np.concatenate(out_b)).max() > 1e-3


def fig3_torque_history(seconds: float) -> np.ndarray:
    """The torques on the plant in paper A's Fig. 3c-d scenario (scenarios/paper_a/
    fig3_svr.yaml: model-based PD wearer and exoskeleton, SVR planner), per 1 ms step:
    tau_exo (controller.tau) and tau_human (human_u1.u2)."""
    import exocosim

    logging.getLogger("cosim").setLevel(logging.ERROR)
    scenario = Path(__file__).resolve().parents[2] / "scenarios" / "paper_a" / "fig3_svr.yaml"
    res = exocosim.simulate(scenario, [f"duration={seconds}s", "plant.fmu=wrist_plant_native",
                                       "record=[controller.tau, human_u1.u2]"], progress=False)
    assert res.complete, res.error
    df = res.signals
    cols = ["controller.tau[1]", "controller.tau[2]", "human_u1.u2[1]", "human_u1.u2[2]"]
    return df[cols].to_numpy()[:-1]


@pytest.mark.slow
def test_matches_the_exudyn_wrist_over_the_fig3_torque_history(native, open_fmu):
    """10 s of Fig. 3's torques, replayed open loop into this FMU (RK4 at its default 1 ms
    sub-step) and into the Exudyn closed-chain plant at 0.1 ms internal steps (Newton rtol
    1e-10): within 1e-5 rad (the issue's bound). Measured: 2.4e-8 rad, which is the Exudyn
    reference's own error (it falls to 6e-9 at 0.05 ms, second order), while RK4 at 1 ms is
    7e-11 rad from itself at 0.25 ms."""
    torques = fig3_torque_history(10.0)
    n = len(torques)
    assert n == 10000 and np.abs(torques).max() > 0.05
    d = open_fmu(native())
    d.setup()
    ex = WristStepper(settings=StepperSettings(max_step_s=1e-4, newton_rel_tol=1e-10))
    q_fmu, q_ex = np.empty((n, 2)), np.empty((n, 2))
    try:
        for k, (e1, e2, h1, h2) in enumerate(torques):
            u = [e1, e2, h1, h2, 0.0, 0.0, 0.0, 0.0]
            d.set(dict(zip(INPUTS, u)))
            d.step(1e-3 * k, 1e-3)
            q_fmu[k] = d.get(["q[1]", "q[2]"])
            ex.set_inputs(u)
            ex.advance_to(1e-3 * (k + 1))
            q_ex[k] = ex.state()[0]
    finally:
        ex.close()
    assert np.ptp(q_ex, axis=0).min() > 0.1                # the wrist moves in both axes
    err = np.abs(q_fmu - q_ex).max()
    assert err < 1e-5
    assert err < 1e-7                                       # the level measured (see above)


def test_passes_the_wrist_contract(native):
    """check-plant's contract check (ports, units, signs, a short step response)."""
    from cosim.contract import check_plant

    report = check_plant(native(), "wrist", {})
    assert report.passed, report.render()
