"""Native plant FMUs built for a lab's own arm (build parameters, fmus/native_build.py and
``registry.builtin_path(params=...)``): the FMU equals its Python twin with the same params and
differs from the default build, the cache keeps geometries apart, the description names the
non-default constants, and bad build parameters are named with where they came from."""

from __future__ import annotations

import math
from pathlib import Path

import fmpy
import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import BuildParameterError
from cosim.yaml_reader import read_parameter_file
from fmus import registry
from plant.sea_arm.native import NativeSeaArm
from plant.sea_arm.params import SeaArmParams
from plant.wrist.native import NativeWrist
from plant.wrist.params import WristParams

H = 1e-3
#: a taller, heavier wearer than the SeaArmParams defaults
ARM = {"upper_arm_length_m": 0.34, "forearm_mass_kg": 2.4, "forearm_com_m": 0.2}
#: a heavier hand cuff's inertia
HAND = {"hand_inertia_xx_kgm2": 0.0009, "hand_inertia_zz_kgm2": 0.0016}
ARM_INS = [f"{p}[{i}]" for p in ("u", "tau_e", "tau_dist") for i in (1, 2, 3)]
ARM_OUTS = [f"{p}[{i}]" for p in ("q", "qd", "theta", "thetad", "tau_o") for i in (1, 2, 3)]
WRIST_INS = [f"{p}[{i}]" for p in ("tau_exo", "tau_human", "tau_tremor", "tau_dist")
             for i in (1, 2)]
WRIST_OUTS = ["q[1]", "q[2]", "qd[1]", "qd[2]", "theta[1]", "theta[2]", "thetad[1]",
              "thetad[2]", "constraint_error"]


@pytest.fixture
def fresh_registry(tmp_path_factory: pytest.TempPathFactory, monkeypatch):
    """A registry with the native and signal builders that builds into a temporary folder."""
    monkeypatch.setattr(registry, "BUILD_DIR", tmp_path_factory.getbasetemp() / "native_params")
    monkeypatch.setattr(registry, "_PROVIDERS", ("fmus.native_build", "fmus.signal_build"))
    monkeypatch.setattr(registry, "_loaded", False)
    monkeypatch.setattr(registry, "_REGISTRY", {})
    return registry


def arm_rows(steps: int) -> list[list[float]]:
    rows = []
    for k in range(steps):
        t = k * H
        rows.append([2 + 6 * math.sin(1.1 * t), 3 + 8 * math.sin(0.7 * t),
                     1 + 3 * math.sin(1.3 * t), 0.5 * math.sin(2 * t), 0.3 * math.cos(1.5 * t),
                     0.2 * math.sin(3 * t), 0.0, 0.0, 0.0])
    return rows


def run(d, ins, outs, rows) -> np.ndarray:
    out = np.empty((len(rows), len(outs)))
    for k, u in enumerate(rows):
        d.set(dict(zip(ins, u)))
        d.step(k * H, H)
        out[k] = d.get(outs)
    return out


def test_sea_arm_of_other_geometry_equals_its_twin_and_not_the_default(fresh_registry,
                                                                       open_fmu):
    own = fresh_registry.builtin_path("sea_arm_plant_native", params=ARM)
    default = fresh_registry.builtin_path("sea_arm_plant_native")
    assert own != default
    rows = arm_rows(1000)
    d_own, d_def = open_fmu(own, "own"), open_fmu(default, "default")
    for d in (d_own, d_def):
        d.setup({"q0[2]": 0.4, "qd0[1]": 0.2})
    twin = NativeSeaArm(SeaArmParams().replace(**ARM), q0=[0.0, 0.4, 0.0], qd0=[0.2, 0.0, 0.0])
    for u in rows:
        twin.step(u, H)
    out, out_def = run(d_own, ARM_INS, ARM_OUTS, rows), run(d_def, ARM_INS, ARM_OUTS, rows)
    np.testing.assert_allclose(out[-1], twin.outputs(), rtol=1e-10, atol=1e-10)
    assert np.max(np.abs(out[-1, :3] - out_def[-1, :3])) > 1e-2      # the arm is another


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_wrist_of_other_hand_inertia_equals_its_twin_and_not_the_default(fresh_registry,
                                                                        open_fmu, version):
    own = fresh_registry.builtin_path("wrist_plant_native", version, params=HAND)
    default = fresh_registry.builtin_path("wrist_plant_native", version)
    rng = np.random.default_rng(3)
    rows = rng.normal(0.0, 0.2, (1500, 8))
    d_own, d_def = open_fmu(own, "own"), open_fmu(default, "default")
    for d in (d_own, d_def):
        d.setup({"q0[1]": 0.1, "q0[2]": 0.3})
    twin = NativeWrist(WristParams().replace(**HAND), q0=(0.1, 0.3))
    for u in rows:
        twin.step(u, H)
    out, out_def = run(d_own, WRIST_INS, WRIST_OUTS, rows), run(d_def, WRIST_INS, WRIST_OUTS,
                                                                rows)
    np.testing.assert_allclose(out[-1], twin.outputs(), rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(out[:, :2] - out_def[:, :2])) > 1e-3


def test_the_cache_keeps_geometries_apart(fresh_registry):
    r = fresh_registry
    a = r.builtin_path("wrist_plant_native", params={"hand_mass_kg": 0.5})
    b = r.builtin_path("wrist_plant_native", params={"hand_mass_kg": 0.55})
    again = r.builtin_path("wrist_plant_native", params={"hand_mass_kg": 0.5})
    default = r.builtin_path("wrist_plant_native")
    same_as_default = r.builtin_path("wrist_plant_native",
                                     params={"hand_mass_kg": WristParams().hand_mass_kg})
    assert len({a, b, default}) == 3 and again == a and same_as_default == default


def test_the_description_names_the_build_constants_and_start_values(fresh_registry):
    path = fresh_registry.builtin_path("sea_arm_plant_native", "3.0", params={
        **ARM, "sea_stiffness_nm_per_rad[4]": 800.0})
    md = fmpy.read_model_description(str(path))
    assert "upper_arm_length_m = 0.34 (default 0.2817)" in md.description
    assert "forearm_mass_kg = 2.4 (default 1.628)" in md.description
    assert "start values from the build parameters: sea_stiffness_nm_per_rad[4] = 800.0" \
        in md.description
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["sea_stiffness_nm_per_rad[4]"]) == 800.0      # a runtime parameter:
    assert float(start["sea_stiffness_nm_per_rad[1]"]) == 1000.0     # its start value
    default = fmpy.read_model_description(
        str(fresh_registry.builtin_path("sea_arm_plant_native", "3.0"))).description
    assert "Build constants: the SeaArmParams defaults." in default


@pytest.mark.parametrize("name, params, words", [
    ("sea_arm_plant_native", {"upper_arm_lenght_m": 0.3},
     ["unknown parameter 'upper_arm_lenght_m'", "did you mean upper_arm_length_m"]),
    ("wrist_plant_native", {"hand_mas_kg": 0.3}, ["did you mean hand_mass_kg"]),
    ("sea_arm_plant_native", {"upper_arm_length_m": -0.3},
     ["SeaArmParams.upper_arm_length_m", "> 0 m", "-0.3"]),
    ("wrist_plant_native", {"hand_inertia_zz_kgm2": 0.01}, ["triangle inequality"]),
    ("sea_arm_plant_native", {"active_joints": 12}, ["'active_joints' is structural"]),
    ("sea_arm_plant_native", {"j0_locked": False}, ["J0 must be locked"]),
    ("tremor", {"x": 1.0}, ["'tremor' takes no build parameters", "wrist_plant_native"]),
])
def test_bad_build_parameters_are_named(fresh_registry, name, params, words):
    with pytest.raises(BuildParameterError) as info:
        fresh_registry.builtin_path(name, params=params, where="lab.yaml")
    for w in words:
        assert w in str(info.value)
    if name != "tremor":
        assert str(info.value).startswith("lab.yaml: ")


def test_build_fmus_params_and_out_on_the_command_line(fresh_registry, tmp_path, capsys):
    (tmp_path / "arm.yaml").write_text("upper_arm_length_m: 0.34\nforearm_mass_kg: 2.4\n"
                                       "forearm_com_m: 2e-1\n")
    out = tmp_path / "our_arm.fmu"
    assert main(["build-fmus", "sea_arm_plant_native", "--params", str(tmp_path / "arm.yaml"),
                 "--out", str(out)]) == 0
    assert out.exists()
    assert out.read_bytes() == fresh_registry.builtin_path("sea_arm_plant_native",
                                                           params=ARM).read_bytes()
    (tmp_path / "bad.yaml").write_text("- 1\n")
    assert main(["build-fmus", "wrist_plant_native", "--params",
                 str(tmp_path / "bad.yaml")]) == 2
    assert "expected a mapping" in capsys.readouterr().err
    assert main(["build-fmus", "--params", str(tmp_path / "arm.yaml")]) == 2
    assert "name exactly one" in capsys.readouterr().err


def test_read_params_reads_numbers_yaml_leaves_as_text(tmp_path: Path):
    (tmp_path / "p.yaml").write_text("hand_mass_kg: 5e-1\nname_like: abc\n")
    assert read_parameter_file(tmp_path / "p.yaml") == {"hand_mass_kg": 0.5, "name_like": "abc"}
