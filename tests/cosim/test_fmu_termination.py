"""An FMU asking to stop ends the run complete (FMI 2 Discard + fmi2Terminated, FMI 3
terminateSimulation with and without earlyReturn, ME terminateSimulation), keeping every row
up to the time it reached; compared with fmpy.simulate_fmu, which stops the same way."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy import simulate_fmu

import exocosim
from cosim.cli import main

VERSIONS = ["2.0", "3.0"]


def scenario(path, interface="auto", t_stop=0.0555, duration=1.0):
    return {"name": "stop", "duration": duration, "components": {
        "s": {"fmu": str(path), "interface": interface, "parameters": {"t_stop": t_stop}},
        "w": {"fmu": str(path), "interface": interface, "parameters": {"t_stop": 10.0}}},
        "connections": [], "record": ["s.x", "w.x", "s.alive"]}


@pytest.mark.parametrize("interface", ["co-simulation", "model-exchange"])
@pytest.mark.parametrize("version", VERSIONS)
def test_stop_inside_a_step_keeps_the_rows_before(c_fmu, version, interface):
    res = exocosim.simulate(scenario(c_fmu("stopper", version), interface), progress=False)
    assert res.complete and res.error is None
    assert res.reason == "terminated by s at t = 0.0555 s"
    # the stop lies inside the step 55 ms -> 56 ms: rows 0 .. 55 ms are whole
    assert len(res.signals) == 56 and res.stopped_at == pytest.approx(0.055)
    t = res.signals.index.to_numpy()
    np.testing.assert_allclose(res.signals["s.x"], 2.0 * t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.signals["w.x"], 2.0 * t, rtol=1e-9, atol=1e-12)
    ref = simulate_fmu(str(c_fmu("stopper", version)), stop_time=1.0, output_interval=0.001,
                       start_values={"t_stop": 0.0555}, early_return_allowed=True,
                       fmi_type="ModelExchange" if interface == "model-exchange"
                       else "CoSimulation")
    # fmpy records the grid, then one last row at the time the FMU stopped
    assert ref["time"][-1] == pytest.approx(0.0555)
    np.testing.assert_allclose(res.signals["s.x"].to_numpy(), ref["x"][:56], rtol=1e-9,
                               atol=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
def test_stop_at_the_end_of_a_step_finishes_that_tick(c_fmu, version):
    res = exocosim.simulate(scenario(c_fmu("stopper", version), t_stop=0.05), progress=False)
    assert res.complete and res.reason == "terminated by s at t = 0.05 s"
    # 'w' comes after 's' in the order and still steps in the last tick: row 50 ms is whole
    assert len(res.signals) == 51
    assert res.signals["w.x"].iloc[-1] == pytest.approx(0.1)
    ref = simulate_fmu(str(c_fmu("stopper", version)), stop_time=1.0, output_interval=0.001,
                       start_values={"t_stop": 0.05})
    assert len(ref) == 51 and ref["time"][-1] == pytest.approx(0.05)
    np.testing.assert_allclose(res.signals["s.x"].to_numpy(), ref["x"], rtol=1e-12)


def test_fmi3_early_return_gives_the_stop_time_and_the_outputs_there(c_fmu):
    from cosim.errors import Terminated
    from cosim.fmu import FMUComponent, FMUInfo

    info = FMUInfo.read(c_fmu("stopper", "3.0"))
    with FMUComponent("s", info) as comp:
        comp.instantiate()
        comp.set_value("t_stop", 0.0025)
        comp.connect_inputs([])
        comp.initialize()
        comp.step(0.0, 0.001)
        comp.step(0.001, 0.001)
        with pytest.raises(Terminated) as info_exc:
            comp.step(0.002, 0.001)
        assert info_exc.value.time == pytest.approx(0.0025)
        assert not info_exc.value.step_complete
        assert comp.y[comp.output_names.index("x")] == pytest.approx(0.005)


def test_fmi3_without_early_return_finishes_the_tick(c_fmu, monkeypatch):
    """An importer that does not allow early return: the FMU holds to the end of the step
    and sets terminateSimulation; the master finishes that tick and stops."""
    from cosim import fmi3

    def instantiate(fmu, interface, logging_on, on_log):  # noqa: ANN001, ANN202
        def logger(env, status, category, message):  # noqa: ANN001
            on_log(status, category, message)
        fmu.instantiate(loggingOn=logging_on, eventModeUsed=False, earlyReturnAllowed=False,
                        logMessage=logger)
        return logger

    monkeypatch.setattr(fmi3, "instantiate", instantiate)
    res = exocosim.simulate(scenario(c_fmu("stopper", "3.0")), progress=False)
    assert res.complete and res.reason == "terminated by s at t = 0.056 s"
    assert len(res.signals) == 57 and res.signals["w.x"].iloc[-1] == pytest.approx(0.112)


def test_cli_exits_0_with_the_reason_and_run_record(c_fmu, tmp_path, capsys):
    scn = tmp_path / "stop.yaml"
    scn.write_text(json.dumps(scenario(c_fmu("stopper", "2.0"))))
    code = main(["run", str(scn), "--out", str(tmp_path / "out"), "--no-progress"])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "terminated by s at t = 0.0555 s" in out.out
    folder = next((tmp_path / "out").iterdir())
    record = json.loads((folder / "run.json").read_text())
    assert record["complete"] is True and record["terminated"].startswith("terminated by s")
    assert record["stopped_at_s"] == pytest.approx(0.055)
    assert "| status | complete, terminated by s at t = 0.0555 s |" in (
        folder / "report.md").read_text()


def test_fmi3_early_return_without_stop_is_finished_by_stepping_on(c_fmu):
    """The bouncer returns early from fmi3DoStep at every bounce and at the kick; the master
    steps on from where it got, so the signals equal those of the same FMU without early
    returns (its integrator restarts at an event either way)."""
    path = str(c_fmu("bouncer", "3.0"))

    def run(early):
        return exocosim.simulate({"name": "b", "duration": 2.0, "components": {
            "ball": {"fmu": path, "parameters": {"early_at_events": early}}},
            "record": ["ball.h", "ball.v", "ball.bounces"]}, progress=False)

    plain, early = run(False), run(True)
    assert early.complete and early.reason is None
    assert plain.signals["ball.bounces"].iloc[-1] >= 3
    np.testing.assert_array_equal(early.signals.to_numpy(), plain.signals.to_numpy())
    ref = simulate_fmu(path, stop_time=2.0, output_interval=0.001, early_return_allowed=True,
                       start_values={"early_at_events": True})
    on_grid = np.isclose(ref["time"] / 0.001, np.round(ref["time"] / 0.001), atol=1e-6)
    assert on_grid.sum() < len(ref)  # fmpy records the early returns between grid points
    np.testing.assert_allclose(early.signals["ball.h"].to_numpy(), ref["h"][on_grid],
                               rtol=0, atol=1e-12)
