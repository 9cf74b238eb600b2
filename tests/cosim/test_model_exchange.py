"""Model-exchange FMUs as components (cosim/me.py): integrated by CVode at the component's
period with state and time events; compared with fmpy.simulate_fmu on the same FMUs, with
closed forms (a damped oscillator, a bouncing ball's first impact) and with scipy."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

import exocosim
from cosim.errors import ScenarioError

VERSIONS = ["2.0", "3.0"]


def oscillator_exact(t, x0=0.1, k=40.0, c=0.8, m=1.0, force=0.0):
    """x'' = (F - k x - c x') / m from x0 at rest: the underdamped closed form."""
    w0, zeta = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    wd = w0 * np.sqrt(1 - zeta**2)
    xs = force / k
    a = x0 - xs
    return xs + a * np.exp(-zeta * w0 * t) * (np.cos(wd * t) + zeta * w0 / wd * np.sin(wd * t))


@pytest.mark.parametrize("version", VERSIONS)
def test_me_only_fmu_runs_and_matches_closed_form_and_fmpy(c_fmu, version):
    path = c_fmu("oscillator", version)
    res = exocosim.simulate({"name": "osc", "duration": 2.0, "components": {
        "osc": {"fmu": str(path), "tolerance": 1e-8}}, "record": ["osc.x"]}, progress=False)
    assert res.complete, res.error
    t = res.signals.index.to_numpy()
    x = res.signals["osc.x"].to_numpy()
    np.testing.assert_allclose(x, oscillator_exact(t), atol=2e-7)
    ref = simulate_fmu(str(path), stop_time=2.0, output_interval=0.001, relative_tolerance=1e-8)
    np.testing.assert_allclose(x, ref["x"], atol=2e-7)


@pytest.mark.parametrize("version", VERSIONS)
def test_me_inputs_are_held_over_the_period(c_fmu, blocks_file, version):
    """A force stepping every 4 ms (a block at 250 Hz) drives the ME FMU stepped at 4 ms:
    the inputs are constant over each step, as scipy integrates piece by piece."""
    path = c_fmu("oscillator", version)
    res = exocosim.simulate({"name": "osc", "duration": 0.5, "components": {
        "f": {"block": f"{blocks_file}:RadSource", "period": 0.004},
        "osc": {"fmu": str(path), "period": 0.004, "tolerance": 1e-9}},
        "connections": [{"from": "f.y[1]", "to": "osc.F", "units": "ignore"}],
        "record": ["osc.x", "f.y"]}, progress=False)
    assert res.complete, res.error
    sig = res.signals.iloc[::4]
    force = sig["f.y[1]"].to_numpy()  # f.y[1] = t, held: the value after the block's step
    x, state = [0.1], np.array([0.1, 0.0])
    for i in range(len(sig) - 1):
        sol = solve_ivp(lambda _t, s, f=force[i + 1]: [s[1], f - 40 * s[0] - 0.8 * s[1]],
                        (0, 0.004), state, rtol=1e-11, atol=1e-13)
        state = sol.y[:, -1]
        x.append(state[0])
    # CVode at rtol 1e-9: global error ~1e-7 (a force misaligned by one period: ~1e-4)
    np.testing.assert_allclose(sig["osc.x"].to_numpy(), x, atol=1e-6)


@pytest.mark.parametrize("version", VERSIONS)
def test_bouncing_ball_state_and_time_events_match_fmpy(c_fmu, version):
    path = c_fmu("bouncer", version)
    res = exocosim.simulate({"name": "ball", "duration": 3.0, "step": 0.01, "components": {
        "ball": {"fmu": str(path), "interface": "model-exchange", "tolerance": 1e-8}},
        "record": ["ball.h", "ball.v", "ball.bounces"]}, progress=False)
    assert res.complete, res.error
    df = res.signals
    ref = simulate_fmu(str(path), stop_time=3.0, output_interval=0.01, relative_tolerance=1e-8,
                       fmi_type="ModelExchange", record_events=False)
    np.testing.assert_array_equal(df["ball.bounces"].to_numpy(), ref["bounces"])
    np.testing.assert_allclose(df["ball.h"].to_numpy(), ref["h"], atol=1e-5)
    # first impact of a ball dropped from 1 m: t = sqrt(2 h / g); before it, free fall
    t_hit = np.sqrt(2 / 9.81)
    before = df.index.to_numpy() < t_hit
    np.testing.assert_allclose(df["ball.h"][before], 1 - 9.81 / 2 * df.index[before] ** 2,
                               atol=1e-7)
    assert df["ball.bounces"][df.index > t_hit + 0.01].iloc[0] == 1
    # the time event at t_kick = 1.5 s adds 4 m/s
    v = df["ball.v"]
    assert v.loc[1.5] - v.loc[1.49] == pytest.approx(4.0 - 9.81 * 0.01, abs=1e-4)
    assert str(df["ball.bounces"].dtype) == "int32"


@pytest.mark.parametrize("version", VERSIONS)
def test_bouncing_ball_cs_matches_fmpy_exactly(c_fmu, version):
    path = c_fmu("bouncer", version)
    res = exocosim.simulate({"name": "ball", "duration": 2.0, "components": {
        "ball": {"fmu": str(path)}}, "record": ["ball.h", "ball.bounces"]}, progress=False)
    ref = simulate_fmu(str(path), stop_time=2.0, output_interval=0.001,
                       fmi_type="CoSimulation")
    # fmpy steps by differences of grid points (1 ulp from 1 ms); the master by 1 ms
    np.testing.assert_allclose(res.signals["ball.h"].to_numpy(), ref["h"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(res.signals["ball.bounces"].to_numpy(), ref["bounces"])


def test_interface_choice_is_checked(c_fmu):
    with pytest.raises(ScenarioError, match="the FMU has no co-simulation interface; it has: "
                       "model-exchange"):
        exocosim.simulate({"name": "o", "duration": 0.1, "components": {
            "o": {"fmu": str(c_fmu("oscillator", "2.0")), "interface": "co-simulation"}}})
    with pytest.raises(ScenarioError, match="tolerance is the model-exchange integrator's"):
        exocosim.simulate({"name": "o", "duration": 0.1, "components": {
            "o": {"fmu": str(c_fmu("bouncer", "2.0")), "tolerance": 1e-6}}})


def test_plan_says_model_exchange(c_fmu):
    from cosim.api import plan_scenario

    plan = plan_scenario({"name": "o", "duration": 0.1, "components": {
        "o": {"fmu": str(c_fmu("oscillator", "3.0"))}}})
    assert plan.components["o"].kind == "me"
    assert "1. o (me, every 1 tick)" in plan.describe()
