"""The plan only describes (validate runs no block code beyond Params and ports()), tunability
is checked at validate for blocks and FMUs alike, and a plan builds and runs repeatedly."""

from __future__ import annotations

import dataclasses
import importlib
import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

import exocosim
from cosim.api import plan_scenario
from cosim.block import OldStyleBlockError
from cosim.errors import ScenarioError

HERE = Path(__file__).parent


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def problems(path: Path, overrides=None) -> list:
    with pytest.raises(ScenarioError) as exc:
        plan_scenario(path, overrides)
    return exc.value.problems


def counter_module(blocks_file):
    """The module object the scenario's 'blocks_for_tests.py:...' loads (one per process)."""
    from cosim.classpath import resolve_class

    return importlib.import_module(resolve_class(f"{blocks_file}:SetupCounter").__module__)


def test_validate_constructs_no_block_and_build_constructs_each_once(tmp_path, blocks_file):
    mod = counter_module(blocks_file)
    p = write(tmp_path, f"""\
        name: t
        duration: 0.01
        components:
          a: {{block: "{blocks_file}:SetupCounter", parameters: {{gain: 2.0}}}}
          b: {{block: "{blocks_file}:SetupCounter"}}
        connections: [a.y -> b.u]
        """)
    before = mod.SetupCounter.setups
    plan = plan_scenario(p)
    assert mod.SetupCounter.setups == before                 # ports(), no setup()
    assert plan.components["a"].input_names == ["u[1]", "u[2]"]
    assert plan.components["a"].variables["u[1]"].unit == "rad"
    assert plan.components["a"].variables["gain"].variability == "tunable"
    assert plan.components["a"].variables["n"].variability == "fixed"
    one = exocosim.simulate(plan).signals
    assert mod.SetupCounter.setups == before + 2              # Master.build: each block once
    two = exocosim.simulate(plan).signals                     # the same plan, built again
    assert one.equals(two)


def test_a_plan_is_frozen(test_fmus):
    plan = plan_scenario({"name": "t", "duration": 0.01,
                          "components": {"g": {"fmu": str(test_fmus["gain"])}}})
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.n_ticks = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.components["g"].period_ticks = 2


def test_event_on_a_fixed_block_parameter_is_refused_at_validate(tmp_path):
    # the issue's example: planner.m fixes the window's size
    p = write(tmp_path, """\
        name: t
        duration: 1
        components:
          planner: {block: planners.svr.SVRPlanner}
        events:
          - at: 0.1
            set: {planner.m: 10, planner.mode: impedance}
          - {at: 0.2, set: {planner.update: maybe}}
        """)
    prs = problems(p)
    assert [(pr.line, pr.field) for pr in prs] == [(7, "events.0.set.planner.m"),
                                                  (8, "events.1.set.planner.update")]
    assert ("'planner.m' is a fixed parameter and cannot change during a run"
            in prs[0].message and "tunable in 'planner': update, mode" in prs[0].message)
    assert "SVRPlanner parameter 'update'" in prs[1].message and "boolean" in prs[1].message


def test_event_values_are_validated_with_the_earlier_events_applied(tmp_path):
    # R and R_inv exclude each other (a model validator across fields of the Params)
    p = write(tmp_path, """\
        name: t
        duration: 1
        components:
          c: {block: controllers.adaptive.AdaptiveController, parameters: {R: 0.1}}
        events:
          - {at: 0.2, set: {c.K1: [[1.0, 2.0], [0.0, 1.0]]}}
          - {at: 0.3, set: {c.R_inv: 0.5}}
          - {at: 0.1, set: {c.K1: 2.0, c.Gamma_scaling: nominal}}
        """)
    prs = problems(p)
    assert [pr.field for pr in prs] == ["events.0.set.c.K1", "events.1.set.c.R_inv"]
    assert "K1: must be symmetric" in prs[0].message
    assert "give either R (the gain of u_b = -R xi) or R_inv, not both" in prs[1].message


def test_event_on_a_fixed_fmu_parameter_is_refused_at_validate(tmp_path, test_fmus):
    p = write(tmp_path, f"""\
        name: t
        duration: 1
        components:
          f: {{fmu: sensor_filter}}
          g: {{fmu: {test_fmus['gain']}}}
        events:
          - {{at: 0.1, set: {{f.cutoff_hz: 3.0, g.k: 2.0}}}}
        """)
    (pr,) = problems(p)
    assert pr.field == "events.0.set.f.cutoff_hz" and pr.line == 7
    assert "'f.cutoff_hz' is a fixed parameter" in pr.message
    assert "tunable in 'f': none" in pr.message


def test_an_old_style_block_is_refused_with_what_to_change(tmp_path, blocks_file):
    p = write(tmp_path, f"""\
        name: t
        duration: 0.1
        components:
          o: {{block: "{blocks_file}:OldStyle"}}
        """)
    (pr,) = problems(p)
    assert pr.field == "components.o.block" and pr.line == 4
    assert "OldStyle has no ports()" in pr.message
    assert "classmethod ports(cls, p)" in pr.message and "self.inputs['x']" in pr.message
    from cosim.classpath import resolve_class

    with pytest.raises(OldStyleBlockError, match="has no ports"):
        resolve_class(f"{blocks_file}:OldStyle")()


def test_declare_in_setup_of_a_block_with_ports_fails_loudly():
    from cosim.block import Block, Output

    class Half(Block):
        @classmethod
        def ports(cls, p):
            return [Output("y")]

        def setup(self):
            self.u = self.declare_input("u", 1)

    with pytest.raises(OldStyleBlockError, match="Half calls declare_input: declare the ports"):
        Half()


def test_bad_port_records_are_located(tmp_path):
    from cosim.block import Block, Input, PortSpec

    class Twice(Block):
        @classmethod
        def ports(cls, p):
            return [Input("u"), Input("u")]

    class Plain(Block):
        @classmethod
        def ports(cls, p):
            return [PortSpec("u")]

    with pytest.raises(ValueError, match="Twice: port 'u' declared twice"):
        Twice()
    with pytest.raises(TypeError, match="must return Input"):
        Plain()


def test_parameters_that_do_not_fit_the_period_are_found_at_validate(tmp_path):
    p = write(tmp_path, """\
        name: t
        duration: 1
        components:
          b: {block: controllers.bmflc.BMFLCBlock, period: 4 ms,
              parameters: {f_low_hz: 100, f_high_hz: 130, mu_lms: 0.001}}
        """)
    (pr,) = problems(p)
    assert pr.field == "components.b.parameters"
    assert "at or above the Nyquist frequency 125 Hz" in pr.message


def test_run_record_names_the_backends(tmp_path):
    scn = {"name": "t", "duration": 0.02,
           "components": {"planner": {"block": "planners.svr.SVRPlanner",
                                      "parameters": {"m": 2, "mu": 2, "backend": "numpy"}},
                          "ekf": {"block": "controllers.ekf.EKFKinematics"}}}
    run = exocosim.run(scn, out=tmp_path, report=False)
    record = json.loads((run.folder / "run.json").read_text())
    assert record["backends"]["planner"] == "numpy"
    assert record["backends"]["ekf"] in ("numba", "numpy")
    assert np.isfinite(run.result.signals.to_numpy()).all()


def test_strongly_connected_matches_scipy():
    # oracle: scipy's connected_components(connection="strong") on random graphs
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from cosim.graph import strongly_connected

    rng = np.random.default_rng(3)
    for trial in range(200):
        n = int(rng.integers(1, 30))
        m = int(rng.integers(0, 3 * n))
        src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
        edges: dict[str, list[str]] = {f"v{i}": [] for i in range(n)}
        for a, b in zip(src, dst):
            edges[f"v{a}"].append(f"v{b}")
        g = coo_matrix((np.ones(m), (src, dst)), shape=(n, n))
        _, labels = connected_components(g, directed=True, connection="strong")
        want = sorted(sorted(f"v{i}" for i in np.flatnonzero(labels == lab))
                      for lab in np.unique(labels))
        assert sorted(sorted(c) for c in strongly_connected(edges)) == want, trial


def test_the_readme_block_example_works():
    text = (HERE.parents[1] / "README.md").read_text()
    guide = text[text.index("## Writing a block"):]
    start = guide.index("```python") + len("```python")
    code = guide[start:guide.index("```", start)]
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    Gain = ns["Gain"]
    assert Gain.Params.tunable_fields() == ("k",)
    assert [(s.name, s.size, s.unit) for s in Gain.declared_ports(Gain.Params(n=3))] == [
        ("u", 3, "rad"), ("y", 3, "rad")]
    g = Gain({"k": 2.0})
    g.u.v[:] = [1.0, -2.0]
    g.step(0.0)
    np.testing.assert_array_equal(g.y.v, [2.0, -4.0])
    g.set_parameter("k", 3.0)
    g.step(0.004)
    np.testing.assert_array_equal(g.y.v, [3.0, -6.0])


def test_a_value_replaced_by_set_is_located_at_set(tmp_path):
    p = write(tmp_path, """\
        name: t
        duration: 1
        components:
          planner: {block: planners.svr.SVRPlanner}
        events:
          - {at: 0.5, set: {planner.update: false}}
        """)
    (pr,) = problems(p, ["events=[{at: 0.1, set: {planner.m: 10}}]"])
    assert (pr.file, pr.line, pr.field) == ("--set", None, "events.0.set.planner.m")
