"""The master against fmpy.simulate_fmu, delays under Gauss-Seidel and Jacobi, instances,
rates, events, seeds, incomplete runs."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

import exocosim
from cosim.api import plan_scenario
from cosim.fmu import guard_pythonfmu_exit


def scenario(components, connections=(), **kw):
    return {"name": kw.pop("name", "t"), "duration": kw.pop("duration", 0.1),
            "step": kw.pop("step", 0.001), "components": components,
            "connections": list(connections), **kw}


def test_single_fmu_matches_simulate_fmu(test_fmus):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(test_fmus["oscillator"])
    md = read_model_description(path)
    # our own instance, freed below without unloading pythonfmu's library: simulate_fmu's
    # freeInstance unloads it, and objects it made then crash the garbage collector later
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    fmu.instantiate()
    guard_pythonfmu_exit(fmu.dll)
    try:
        ref = simulate_fmu(path, start_time=0.0, stop_time=1.0, step_size=1e-3,
                           output_interval=1e-3, fmi_type="CoSimulation", fmu_instance=fmu,
                           start_values={"c": 0.3, "s": 25.0}, output=["x", "v"])
    finally:
        fmu._functions["fmi2FreeInstance"](fmu.component)
    res = exocosim.simulate(scenario({"osc": {"fmu": path, "parameters": {"c": 0.3, "s": 25}}},
                                     duration=1.0, record=["osc.x", "osc.v"]))
    assert res.complete
    np.testing.assert_allclose(res.signals.index.to_numpy(), ref["time"], rtol=0, atol=1e-15)
    # fmpy steps by (next point - time), which differs from h by an ulp now and then; the
    # master passes the exact h = 1 ms. The oscillator is Euler, so values agree to rounding.
    np.testing.assert_allclose(res.signals["osc.x"].to_numpy(), ref["x"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(res.signals["osc.v"].to_numpy(), ref["v"], rtol=1e-11, atol=1e-14)


def chain(test_fmus, algorithm):
    return scenario({"src": {"fmu": str(test_fmus["source"])},
                     "g1": {"fmu": str(test_fmus["gain"])},
                     "g2": {"fmu": str(test_fmus["gain"]), "parameters": {"k": 2}}},
                    ["src.y -> g1.u", "g1.y -> g2.u"], master={"algorithm": algorithm},
                    record=["src.y", "g1.y", "g2.y"], duration=0.05)


def test_chain_delay_gauss_seidel(test_fmus):
    plan = plan_scenario(chain(test_fmus, "gauss-seidel"))
    assert plan.delays == {"src.y -> g1.u": 0, "g1.y -> g2.u": 0}
    df = exocosim.simulate(plan).signals
    t = df.index.to_numpy()
    np.testing.assert_allclose(df["g1.y"], t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(df["g2.y"], 2 * t, rtol=0, atol=1e-15)


def test_chain_delay_jacobi(test_fmus):
    plan = plan_scenario(chain(test_fmus, "jacobi"))
    assert plan.delays == {"src.y -> g1.u": 1, "g1.y -> g2.u": 1}
    df = exocosim.simulate(plan).signals
    t = df.index.to_numpy()
    h = 1e-3
    # one tick per connection: g1.y(t) = t - h, g2.y(t) = 2 (t - 2h), zero before
    np.testing.assert_allclose(df["g1.y"], np.maximum(t - h, 0), atol=1e-15)
    np.testing.assert_allclose(df["g2.y"], 2 * np.maximum(t - 2 * h, 0), atol=1e-15)


def test_feedback_edge_is_delayed_and_documented(test_fmus):
    # g1 -> g2 -> g1: the cycle is broken at g1 (declared first): g2.y -> g1.u has one tick
    plan = plan_scenario(scenario({"g1": {"fmu": str(test_fmus["gain"])},
                                   "g2": {"fmu": str(test_fmus["gain"])}},
                                  ["g1.y -> g2.u", "g2.y -> g1.u"]))
    assert plan.order == ["g1", "g2"]
    assert plan.delays == {"g1.y -> g2.u": 0, "g2.y -> g1.u": 1}
    assert "g2.y -> g1.u" in plan.describe()


def test_two_instances_are_independent(test_fmus):
    path = str(test_fmus["oscillator"])
    both = exocosim.simulate(scenario({"a": {"fmu": path, "parameters": {"x0": 1.0, "s": 10}},
                                       "b": {"fmu": path, "parameters": {"x0": -2.0, "s": 90}}},
                                      record=["a.x", "b.x"], duration=0.5)).signals
    alone = exocosim.simulate(scenario({"a": {"fmu": path, "parameters": {"x0": 1.0, "s": 10}}},
                                       record=["a.x"], duration=0.5)).signals
    np.testing.assert_array_equal(both["a.x"], alone["a.x"])
    assert both["b.x"].iloc[0] == -2.0
    assert not np.allclose(both["a.x"], both["b.x"])


def test_vector_ports_connect_element_wise(test_fmus, blocks_file):
    df = exocosim.simulate(scenario(
        {"src": {"block": f"{blocks_file}:RadSource"},
         "g": {"fmu": str(test_fmus["gain"]), "parameters": {"k": 3}}},
        ["src.y -> g.v"], record=["g.w"], duration=0.01)).signals
    # the block samples at t_k = k h; the FMU's outputs after its step are for t_k + h
    t_k = np.maximum(df.index.to_numpy() - 1e-3, 0)
    np.testing.assert_allclose(df["g.w[1]"], 3 * t_k, atol=1e-15)
    np.testing.assert_allclose(df["g.w[2]"], 6 * t_k, atol=1e-15)


def test_gain_offset_and_unit_conversion(blocks_file):
    df = exocosim.simulate(scenario(
        {"src": {"block": f"{blocks_file}:RadSource"},
         "deg": {"block": f"{blocks_file}:DegGain"}},
        [{"from": "src.y", "to": "deg.u", "gain": 2.0, "offset": 0.5}],
        record=["deg.y", "src.y"], duration=0.01)).signals
    np.testing.assert_allclose(df["deg.y[1]"].iloc[1:], 2 * np.degrees(df["src.y[1]"].iloc[1:])
                               + 0.5, rtol=1e-14)


def test_slow_block_is_held_and_time_is_integer(blocks_file):
    df = exocosim.simulate(scenario({"c": {"block": f"{blocks_file}:Counter",
                                           "period": "4 ms"}},
                                    record=["c.n", "c.t"], duration=0.1)).signals
    n = df["c.n"].to_numpy()
    # stepped at ticks 0, 4, 8, ...: row k + 1 holds the count after tick k
    k = np.arange(len(n) - 1)
    np.testing.assert_array_equal(n[1:], k // 4 + 1)
    np.testing.assert_array_equal(df["c.t"].to_numpy()[1:], (k // 4) * 4 * 1e-3)


def test_component_time_counts_a_slow_first_step_once(blocks_file):
    """Time per component is sampled every 8th tick and scaled; a one-off cost of the first
    step (0.1 s here) is counted once: the component's time lies within the run's wall time
    (scaled with the samples, it read 0.1 s x 100 / 13 = 0.77 s)."""
    res = exocosim.simulate(scenario({"s": {"block": f"{blocks_file}:SlowStart"}},
                                     record=["s.y"], duration=0.1), progress=False)
    busy = res.component_time_s["s"]
    assert 0.1 <= busy <= res.wall_time_s


def test_ticks_do_not_drift(blocks_file):
    n = 200_000
    df = exocosim.simulate(scenario({"c": {"block": f"{blocks_file}:Counter", "period": "1 ms"}},
                                    record=["c.t"], duration=n * 1e-3)).signals
    k = np.arange(n)
    assert np.array_equal(df["c.t"].to_numpy()[1:], k * 1e-3)
    assert df.index[-1] == n * 1e-3


def test_event_stops_counting_at_its_tick(blocks_file):
    df = exocosim.simulate(scenario({"c": {"block": f"{blocks_file}:Counter", "period": "1 ms"}},
                                    events=[{"at": "30 ms", "set": {"c.enabled": False}}],
                                    record=["c.n"], duration=0.1)).signals
    assert df["c.n"].iloc[-1] == 30


def test_event_sets_tunable_fmu_parameter(test_fmus):
    df = exocosim.simulate(scenario({"src": {"fmu": str(test_fmus["source"])}},
                                    events=[{"at": 0.05, "set": {"src.a": 3.0}}],
                                    record=["src.ramp"], duration=0.1)).signals
    assert df["src.ramp"].loc[0.05] == pytest.approx(0.05)
    assert df["src.ramp"].iloc[-1] == pytest.approx(0.3)


def test_event_on_an_unconnected_input_holds_until_the_next_event(blocks_file):
    """An event sets an unconnected block input: the block sees the new value from that tick
    on (the master gathers unconnected inputs from its own slots every step)."""
    df = exocosim.simulate(scenario({"c": {"block": f"{blocks_file}:Counter", "period": "1 ms"}},
                                    events=[{"at": "10 ms", "set": {"c.u": 3.0}},
                                            {"at": "20 ms", "set": {"c.u": -1.5}}],
                                    record=["c.seen"], duration=0.03)).signals
    seen = df["c.seen"].to_numpy()
    # row k + 1 holds what the block saw at tick k
    np.testing.assert_array_equal(seen[1:11], 7.0)
    np.testing.assert_array_equal(seen[11:21], 3.0)
    np.testing.assert_array_equal(seen[21:], -1.5)


def test_unconnected_input_keeps_start(blocks_file):
    plan = plan_scenario(scenario({"c": {"block": f"{blocks_file}:Counter"}}, duration=0.02))
    assert plan.unconnected == ["c.u"]
    df = exocosim.simulate(plan).signals
    assert (df["c.seen"].iloc[1:] == 7.0).all()


def test_same_seed_same_signals_and_seed_changes_them(blocks_file):
    s = scenario({"a": {"block": f"{blocks_file}:Noise"}, "b": {"block": f"{blocks_file}:Noise"}},
                 seed=5, duration=0.05)
    one = exocosim.simulate(s).signals
    two = exocosim.simulate(s).signals
    assert one.equals(two)
    assert not np.allclose(one["a.y"], one["b.y"])  # components get different streams
    other = exocosim.simulate({**s, "seed": 6}).signals
    assert not np.allclose(one["a.y"], other["a.y"])
    fixed = exocosim.simulate({**s, "components": {"a": {"block": f"{blocks_file}:Noise",
                                                         "seed": 123}}}).signals
    assert np.array_equal(fixed["a.y"].iloc[1:],
                          np.random.default_rng(123).standard_normal(50))


def test_fmu_error_mid_run_keeps_results(test_fmus):
    res = exocosim.simulate(scenario({"osc": {"fmu": str(test_fmus["oscillator"]),
                                              "parameters": {"fail_at": 0.05}}},
                                     record=["osc.x"], duration=0.1))
    assert not res.complete
    assert res.stopped_at == pytest.approx(0.05)
    assert len(res.signals) == 51
    assert "osc" in res.error and "fmi2DoStep" in res.error and "t = 0.05" in res.error
    assert res.error_kind == "FMUError"


def test_block_error_and_interrupt_keep_results(blocks_file):
    res = exocosim.simulate(scenario({"b": {"block": f"{blocks_file}:Boom"}}, duration=0.1))
    assert not res.complete and res.stopped_at == pytest.approx(0.05)
    assert "LinAlgError" in res.error and "'b'" in res.error
    res = exocosim.simulate(scenario({"i": {"block": f"{blocks_file}:Interrupter"}},
                                     duration=0.1))
    assert res.error_kind == "interrupted" and len(res.signals) == 21


def test_direct_feedthrough_loop_is_reported(blocks_file):
    plan = plan_scenario(scenario({"a": {"block": f"{blocks_file}:Echo"},
                                   "b": {"block": f"{blocks_file}:Echo"}},
                                  ["a.y -> b.u", "b.y -> a.u"]))
    assert plan.loops == [["a.u", "a.y", "b.u", "b.y"]]
    assert "direct-feedthrough loops" in plan.describe()
