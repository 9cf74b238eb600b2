"""FMI 3 arrays whose dimensions are structural parameters (the state-space test FMU): sized
after the scenario sets n, m, r; exposed as name[i] and name[i,j] in scenarios, records and
inspect; checked against a numpy loop of the same discretisation and fmpy.simulate_fmu."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

import exocosim
from cosim.cli import main
from cosim.errors import ScenarioError
from cosim.fmu_info import FMUInfo

A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]]
B = [[0.0, 0.5], [0.0, 0.0], [1.0, -1.0]]
C = [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]
D = [[0.0, 0.0], [0.25, 0.0]]
X0 = [0.5, -0.25, 0.125]


def oracle(u, h, n_steps):
    """x_{k+1} = x_k + h (A x_k + B u_k), y_k = C x_k + D u_k: one Euler step per doStep."""
    a, b, c, d = map(np.array, (A, B, C, D))
    x = np.array(X0)
    ys = [c @ x + d @ u(0)]
    for k in range(n_steps):
        uk = u(k * h)
        x = x + h * (a @ x + b @ uk)
        ys.append(c @ x + d @ u(k * h))  # y after the step with the held input
    return np.array(ys)


def test_structural_parameters_size_the_arrays(c_fmu, blocks_file):
    path = c_fmu("statespace", "3.0")
    res = exocosim.simulate({
        "name": "ss", "duration": 0.2, "components": {
            "src": {"block": f"{blocks_file}:Step2"},
            "ss": {"fmu": str(path), "parameters": {"n": 3, "m": 2, "r": 2, "A": A, "B": B,
                                                    "C": C, "D": D, "x0": X0}}},
        "connections": ["src.y -> ss.u"], "record": ["ss.y", "src.y"]},
        progress=False)
    assert res.complete, res.error
    assert [c for c in res.signals.columns if c.startswith("ss.")] == ["ss.y[1]", "ss.y[2]"]
    u = res.signals[["src.y[1]", "src.y[2]"]].to_numpy()
    # the block's output at row k + 1 is what the FMU was stepped with from t_k
    ref = oracle(lambda t: u[round(t / 0.001) + 1], 0.001, 200)
    got = res.signals[["ss.y[1]", "ss.y[2]"]].to_numpy()
    np.testing.assert_allclose(got[1:], ref[1:], rtol=1e-12, atol=1e-14)


def test_default_sizes_match_fmpy_simulate_fmu(c_fmu):
    path = c_fmu("statespace", "3.0")
    res = exocosim.simulate({"name": "ss", "duration": 0.05, "components": {
        "ss": {"fmu": str(path), "parameters": {"u": 1.0, "A": [[0, 1], [-9, -0.5]]}}},
        "record": ["ss.y"]}, progress=False)
    ref = simulate_fmu(str(path), stop_time=0.05, output_interval=0.001,
                       start_values={"u": [1.0], "A": [0, 1, -9, -0.5]}, output=["y"])
    np.testing.assert_allclose(res.signals["ss.y[1]"].to_numpy(),
                               np.stack(list(ref["y"]))[:, 0], rtol=1e-13)


def test_resized_matches_a_bare_fmpy_loop_in_configuration_mode(c_fmu):
    """fmpy.simulate_fmu sets structural parameters outside Configuration Mode, which a
    conforming FMU refuses (this one does); the reference is fmpy's low-level API."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    path = str(c_fmu("statespace", "3.0"))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(path),
                    modelIdentifier="statespace", instanceName="ref")
    fmu.instantiate()
    fmu.enterConfigurationMode()
    fmu.setUInt64([vr["n"], vr["m"], vr["r"]], [3, 2, 2])
    fmu.exitConfigurationMode()
    for name, value in (("A", A), ("B", B), ("C", C), ("D", D), ("x0", X0)):
        fmu.setFloat64([vr[name]], np.ravel(value).tolist())
    fmu.setFloat64([vr["u"]], [1.0, 2.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    ref = [fmu.getFloat64([vr["y"]], 2)]
    for k in range(50):
        fmu.doStep(k * 0.001, 0.001)
        ref.append(fmu.getFloat64([vr["y"]], 2))
    fmu.terminate()
    fmu.freeInstance()
    res = exocosim.simulate({"name": "ss", "duration": 0.05, "components": {
        "ss": {"fmu": path, "parameters": {"n": 3, "m": 2, "r": 2, "A": A, "B": B, "C": C,
                                           "D": D, "x0": X0, "u": [1.0, 2.0]}}},
        "record": ["ss.y"]}, progress=False)
    np.testing.assert_array_equal(res.signals.to_numpy(), np.array(ref))
    np.testing.assert_allclose(np.array(ref), oracle(lambda t: np.array([1.0, 2.0]), 0.001, 50),
                               rtol=1e-12)


def test_default_sizes_from_start_values_and_inspect(c_fmu, capsys):
    info = FMUInfo.read(c_fmu("statespace", "3.0"))
    assert [n for n in info.variables if n.startswith("A[")] == ["A[1,1]", "A[1,2]", "A[2,1]",
                                                                   "A[2,2]"]
    assert info.variables["A[2,1]"].start == -4.0
    assert main(["inspect", str(c_fmu("statespace", "3.0"))]) == 0
    out = capsys.readouterr().out
    assert "A[2,2]" in out and "array A[n,n] = 2x2" in out and "structuralParameter" in out
    bigger = info.resolve({"n": 4})
    assert "A[4,4]" in bigger.variables and "x[4]" in bigger.variables


def test_wrong_array_size_and_element_names_are_located(c_fmu):
    path = str(c_fmu("statespace", "3.0"))
    with pytest.raises(ScenarioError) as exc:
        exocosim.simulate({"name": "ss", "duration": 0.01, "components": {
            "ss": {"fmu": path, "parameters": {"n": 3, "A": [[1, 2], [3, 4]],
                                               "A[4,1]": 0.0}}}})
    text = str(exc.value)
    assert "[components.ss.parameters.A]: 'A' has 9 element(s), found 4 value(s)" in text
    assert "has no variable 'A[4,1]'" in text


def test_event_sets_one_element_of_a_tunable_array(c_fmu):
    path = str(c_fmu("statespace", "3.0"))
    res = exocosim.simulate({"name": "ss", "duration": 0.02, "components": {
        "ss": {"fmu": path, "parameters": {"u": 1.0}}},
        "events": [{"at": 0.01, "set": {"ss.D[1,1]": 2.0}}], "record": ["ss.y"]},
        progress=False)
    y = res.signals["ss.y[1]"].to_numpy()
    # D jumps from 0 to 2 at 10 ms: y jumps by 2 * u = 2 (x moves smoothly)
    assert y[11] - y[10] == pytest.approx(2.0, abs=0.02)
