"""The plan as its users see it (cosim.api.plan_scenario on dict scenarios of test blocks):
execution order along the data flow, loop reports only for real loops, the plan's text,
``units: ignore`` connections, and located messages for orders, periods and names. Each test
here kills a mutant of cosim/plan.py that the other tests let live (tools/mutation.py)."""

from __future__ import annotations

import numpy as np
import pytest

import exocosim
from cosim.api import plan_scenario
from cosim.errors import ScenarioError


def scn(blocks_file, components, connections=(), **kw):
    return {"name": "p", "duration": kw.pop("duration", 0.01), "step": 0.001,
            "components": {n: {"block": f"{blocks_file}:{c}", **extra}
                           for n, (c, extra) in components.items()},
            "connections": list(connections), **kw}


def messages(scenario) -> str:
    with pytest.raises(ScenarioError) as exc:
        plan_scenario(scenario)
    return "\n".join(p.message for p in exc.value.problems)


def test_order_follows_the_data_flow_and_keeps_declaration_order_otherwise(blocks_file):
    # c needs a; b is independent and declared before c: a, b, c (not a, c, b)
    plan = plan_scenario(scn(blocks_file, {"a": ("Echo", {}), "b": ("Echo", {}),
                                           "c": ("Echo", {})}, ["a.y -> c.u"]))
    assert plan.order == ["a", "b", "c"]
    # declared against the flow: sorted along it
    plan = plan_scenario(scn(blocks_file, {"z": ("Echo", {}), "y": ("Echo", {}),
                                           "x": ("Echo", {})}, ["x.y -> y.u", "y.y -> z.u"]))
    assert plan.order == ["x", "y", "z"]
    assert plan.delays == {"x.y -> y.u": 0, "y.y -> z.u": 0}


def test_a_feedthrough_chain_is_not_a_loop(blocks_file):
    plan = plan_scenario(scn(blocks_file, {"a": ("Echo", {}), "b": ("Echo", {})},
                             ["a.y -> b.u"]))
    assert plan.loops == []
    # vector ports: the summary names each port once, not each element
    loop = plan_scenario(scn(blocks_file, {"a": ("DegGain", {}), "b": ("DegGain", {})},
                             ["a.y -> b.u", "b.y -> a.u"]))
    assert len(loop.loops) == 1 and len(loop.loops[0]) == 8
    assert "a.{u,y} <-> b.{u,y}" in loop.describe()


def test_describe_lists_step_order_and_periods(blocks_file):
    plan = plan_scenario(scn(blocks_file, {"src": ("RadSource", {}),
                                           "c": ("Counter", {"period": "4 ms"})}))
    lines = plan.describe().splitlines()
    assert lines[0] == "base step h = 1 ms, 10 ticks, algorithm = gauss-seidel"
    assert "  1. src (block, every 1 tick)" in lines
    assert "  2. c (block, every 4 ticks)" in lines
    assert "unconnected inputs (hold their start values): c.u" in lines


def test_units_ignore_passes_the_number_with_its_gain(blocks_file):
    # rad source into a deg input: converted by default, taken as it is with units: ignore
    df = exocosim.simulate(scn(blocks_file, {"src": ("RadSource", {}), "g": ("DegGain", {})},
                               [{"from": "src.y", "to": "g.u", "units": "ignore",
                                 "gain": 2.0}], record=["g.y", "src.y"])).signals
    np.testing.assert_allclose(df["g.y[2]"].to_numpy()[1:], 2.0 * df["src.y[2]"].to_numpy()[1:],
                               rtol=1e-15)


def test_master_order_must_list_every_component_once(blocks_file):
    base = {"a": ("Echo", {}), "b": ("Echo", {})}
    for order, found in ((["a"], "missing: ['b'], unknown: none"),
                         (["a", "b", "c"], "missing: none, unknown: ['c']"),
                         (["a", "b", "a"], "master.order must list every component once")):
        assert found in messages(scn(blocks_file, base, master={"order": order}))
    plan = plan_scenario(scn(blocks_file, base, ["a.y -> b.u"], master={"order": ["b", "a"]}))
    assert plan.order == ["b", "a"] and plan.delays == {"a.y -> b.u": 1}


def test_a_zero_period_and_an_event_at_zero(blocks_file):
    text = messages(scn(blocks_file, {"c": ("Counter", {"period": 0})}))
    assert "period of 'c' must be at least one base step (0.001 s)" in text
    # an event at t = 0 is on the grid: tick 0
    plan = plan_scenario(scn(blocks_file, {"c": ("Counter", {})},
                             events=[{"at": 0, "set": {"c.enabled": False}}]))
    assert [e.tick for e in plan.events] == [0]


def test_an_unknown_variable_without_a_close_name_lists_the_names(blocks_file):
    text = messages(scn(blocks_file, {"a": ("Echo", {}), "b": ("Echo", {})}, ["a.zzz -> b.u"]))
    assert "component 'a' has no variable 'zzz'; it has: u, y" in text
