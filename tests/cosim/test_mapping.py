"""A component's map: (cosim/mapping.py, cosim/mapped.py): contract ports onto an FMU's
variables, vectors onto scalars, gains and signs, units, parameters by contract names, and
inputs that several sources drive."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.api import plan_scenario, simulate
from cosim.contract import get_contract
from cosim.errors import ScenarioError
from cosim.fmu import FMUInfo
from cosim.mapping import MapError, resolve

K = 3.0


def gain_scenario(test_fmus, **extra):
    """src.y = t, src2.ramp = 10 t into the gain FMU (y = k u, w = k v) seen through a map."""
    scn = {"name": "m", "duration": 0.02, "components": {
        "src": {"fmu": str(test_fmus["source"])},
        "src2": {"fmu": str(test_fmus["source"]), "parameters": {"a": 10.0}},
        "g": {"fmu": str(test_fmus["gain"]), "parameters": {"k": K},
              "map": {"x": ["-v[2]", "u"], "out": {"name": ["w[2]", "y"], "gain": 2.0}}}},
        "connections": ["src.y -> g.x[1]", "src.ramp -> g.x[2]"],
        "record": ["g.out", "g.w", "g.y", "src.y", "src2.ramp"]}
    for key, value in extra.items():
        scn[key] = value
    return scn


def test_vector_port_onto_scalars_with_sign_and_gain(test_fmus):
    """x[1] -> -v[2], x[2] -> u, out = 2 (w[2], y): the closed form of the gain FMU."""
    df = simulate(gain_scenario(test_fmus)).signals
    t = df["src.y"].to_numpy()
    np.testing.assert_allclose(df["g.out[1]"], 2 * K * -t, rtol=1e-15)
    np.testing.assert_allclose(df["g.out[2]"], 2 * K * t, rtol=1e-15)
    np.testing.assert_allclose(df["g.w[2]"], K * -t, rtol=1e-15)   # the FMU's own name too
    np.testing.assert_allclose(df["g.y"], K * t, rtol=1e-15)
    assert np.all(df["g.w[1]"] == 0.0)                             # v[1] unmapped, held at 0


def test_sources_summed_by_sum_true(test_fmus):
    """A connection with sum: true adds its source to the input's other driver."""
    scn = gain_scenario(test_fmus)
    scn["connections"].append({"from": "src2.ramp", "to": "g.x[1]", "sum": True})
    plan = plan_scenario(scn)
    assert "src2.ramp -> g.x[1]#2" in plan.describe()
    df = simulate(plan).signals
    np.testing.assert_allclose(df["g.out[1]"], -2 * K * (df["src.y"] + df["src2.ramp"]),
                               rtol=1e-15)
    scn["connections"][-1] = "src2.ramp -> g.x[1]"                  # two plain drivers
    with pytest.raises(ScenarioError, match=r"input 'g.x\[1\]' is already driven by src.y; to "
                                            r"add this source to it, give the connection "
                                            r"'sum: true'"):
        plan_scenario(scn)


def test_sum_into_a_block_input(test_fmus, blocks_file):
    """Summing needs no map: a block's input driven by two sources (identity face)."""
    df = simulate({
        "name": "b", "duration": 0.01, "components": {
            "src": {"fmu": str(test_fmus["source"])},
            "src2": {"fmu": str(test_fmus["source"]), "parameters": {"a": 10.0}},
            "e": {"block": f"{blocks_file}:Echo", "period": "1 ms"}},
        "connections": ["src.y -> e.u", {"from": "src2.ramp", "to": "e.u", "sum": True}],
        "record": ["e.y", "src.y", "src2.ramp"]}).signals
    np.testing.assert_allclose(df["e.y"].to_numpy()[1:],                 # Echo: y = u + 1
                               (df["src.y"] + df["src2.ramp"]).to_numpy()[1:] + 1.0,
                               rtol=1e-15)


def test_an_event_sets_a_mapped_input(test_fmus):
    """An unconnected mapped input holds what an event set: x[2] -> u from t = 10 ms."""
    scn = gain_scenario(test_fmus, events=[{"at": "10 ms", "set": {"g.x[2]": 0.5}}])
    scn["connections"] = ["src.y -> g.x[1]"]
    df = simulate(scn).signals
    after = df.index > 0.0105
    np.testing.assert_allclose(df["g.out[2]"][after], 2 * K * 0.5, rtol=1e-15)
    assert np.all(df["g.out[2]"][df.index < 0.0105] == 0.0)


def test_map_errors_are_located(test_fmus, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(f"""name: bad
duration: 0.01
components:
  g:
    fmu: {test_fmus["gain"]}
    map:
      x: ["-v[3]", u]
      out: [w]
  h:
    fmu: {test_fmus["gain"]}
    contract: wrist
    map: {{qq: y}}
  b:
    block: {tmp_path}/none.py:X
    map: {{q: y}}
""")
    with pytest.raises(ScenarioError) as err:
        plan_scenario(path)
    text = str(err.value)
    assert f"{path}:7 [components.g.map.x]: 'v[3]' (mapped from x) is missing" in text
    assert "[components.h.map.qq]: map: 'qq' is not a port of contract 'wrist'; did you " \
           "mean q?" in text
    assert "[components.b.map]: map: and contract: apply to FMU components" in text


def test_a_map_onto_scalars_of_another_size_is_refused(test_fmus):
    scn = gain_scenario(test_fmus)
    scn["components"]["g"]["contract"] = "wrist"
    scn["components"]["g"]["map"] = {"q": ["w[1]", "w[2]", "y"]}
    with pytest.raises(ScenarioError, match=r"\[components.g.map.q\]: '\[w\[1\], w\[2\], y\]' "
                                            r"has 3 elements, the contract needs 2"):
        plan_scenario(scn)
    scn["components"]["g"]["map"] = {"q": ["u", "y"]}
    with pytest.raises(ScenarioError, match=r"'\[u, y\]' is input, the contract needs output"):
        plan_scenario(scn)


def test_units_and_signs_from_the_lab_fmu(lab_wrist):
    """The factors of the lab wrist's map: deg -> rad on outputs, N.m in, signs; a key that
    is not a port is an error; several ports onto one input are listed as a sum."""
    info = FMUInfo.read(lab_wrist)
    contract = get_contract("wrist")
    res = resolve(info.variables, {"q": ["-ulnar_deg", "flexion_deg"],
                                   "tau_human": ["-torque_ulnar", "torque_fe"],
                                   "tau_tremor": ["-torque_ulnar", "torque_fe"],
                                   "q0": ["-ulnar0_deg", "flexion0_deg"]}, contract)
    pm = res.portmap
    assert pm.outputs["q[1]"] == ("ulnar_deg", pytest.approx(-math.pi / 180, rel=1e-15))
    assert pm.outputs["q[2]"] == ("flexion_deg", pytest.approx(math.pi / 180, rel=1e-15))
    assert pm.inputs["tau_human[1]"] == ("torque_ulnar", -1.0)
    assert pm.inputs["tau_tremor[2]"] == ("torque_fe", 1.0)
    assert pm.parameters["q0[1]"] == ("ulnar0_deg", pytest.approx(-180 / math.pi, rel=1e-15))
    assert pm.variables["q[1]"].unit == "rad" and pm.variables["q0[2]"].unit == "rad"
    assert "torque_ulnar" not in pm.inputs            # driven through the map only
    assert "ulnar_deg" in pm.outputs                  # its own name stays readable
    assert pm.sums >= {"tau_human[1]", "tau_tremor[2]"}
    assert res.shared() == ["tau_human, tau_tremor all drive 'torque_ulnar', 'torque_fe': "
                            "they add"]
    assert [p.name for p, _ in res.missing] == ["tau_exo", "tau_dist", "qd", "theta", "thetad",
                                                "constraint_error", "qd0"]
    with pytest.raises(MapError, match="'qdd' is not a port of contract 'wrist'"):
        resolve(info.variables, {"qdd": "ulnar_rate"}, contract)


def test_parameters_by_contract_names_are_converted(lab_wrist):
    """q0 in rad (the contract's) reaches the lab FMU's ulnar0_deg in degrees, sign flipped."""
    plan = plan_scenario({
        "name": "p", "duration": 0.001, "components": {"plant": {
            "fmu": str(lab_wrist), "contract": "wrist",
            "map": {"q": ["-ulnar_deg", "flexion_deg"], "q0": ["-ulnar0_deg", "flexion0_deg"]},
            "parameters": {"q0": [0.1, "10 deg"]}}}})
    starts = plan.components["plant"].inner.start_values
    assert starts["ulnar0_deg"] == pytest.approx(-math.degrees(0.1), rel=1e-15)
    assert starts["flexion0_deg"] == pytest.approx(10.0, rel=1e-15)


def test_a_builtin_plants_contract_lets_its_torques_sum():
    """wrist_plant follows the wrist contract, whose torque inputs sum: a second source into
    tau_human needs no 'sum: true'; the plant is then seen through an identity map."""
    scn = {"name": "s", "duration": 0.004, "components": {
        "plant": {"fmu": "wrist_plant"}, "tremor": {"fmu": "tremor"},
        "tremor2": {"fmu": "tremor", "seed": 5}},
        "connections": ["tremor.tau -> plant.tau_human", "tremor2.tau -> plant.tau_human",
                        "tremor.disturbance -> plant.tau_dist",
                        "tremor2.disturbance -> plant.tau_tremor"]}
    plan = plan_scenario(scn)
    assert plan.components["plant"].kind == "mapped"
    assert "tremor2.tau[2] -> plant.tau_human[2]#2" in plan.describe()
    scn["components"]["plant"] = {"fmu": str(plan.components["plant"].fmu_info.path)}
    with pytest.raises(ScenarioError, match="already driven by tremor.tau"):
        plan_scenario(scn)                         # a file path follows no contract


def test_two_sources_summed_into_tau_human_move_the_wrist_as_the_plant_sums_them():
    """Oracle: the plant itself adds tau_human and tau_tremor (Eq. (1)); two tremors summed
    into tau_human by the master must move the wrist as one on each input does."""
    def run(second: str) -> np.ndarray:
        return simulate({
            "name": "s", "duration": 0.3, "components": {
                "plant": {"fmu": "wrist_plant"}, "tremor": {"fmu": "tremor"},
                "tremor2": {"fmu": "tremor", "seed": 5,
                            "parameters": {"amplitude_nm": 0.3}}},
            "connections": ["tremor.tau -> plant.tau_human", f"tremor2.tau -> {second}"],
            "record": ["plant.q"]}).signals.to_numpy()

    summed, apart = run("plant.tau_human"), run("plant.tau_tremor")
    assert np.ptp(summed) > 1e-3                    # the torques do move it
    np.testing.assert_allclose(summed, apart, rtol=0, atol=1e-12)
