"""The scenario loader within limits: alias bombs, file size, merge keys, tags, complex keys,
``--set`` forms, durations, event times, run names; and a property-based fuzz test that finds
no traceback (issue 13, items 11-13)."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim import yaml_reader
from cosim.api import plan_scenario
from cosim.errors import ScenarioError
from cosim.scenario import load_scenario

BLOCK = "controllers.ekf.EKFKinematics"


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def problems(source, overrides=None) -> list:
    with pytest.raises(ScenarioError) as exc:
        plan_scenario(source, overrides)
    return exc.value.problems


def bomb(depth: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, depth + 1):
        refs = ", ".join([f"*a{i - 1}"] * 10)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + f"\nname: bomb\nduration: 1\ncomponents: {{c: {{block: {BLOCK}}}}}\n"


def test_an_alias_bomb_is_refused_with_its_line(tmp_path):
    # depth 9 is 10^10 values once expanded; the loader stops at the limit
    p = write(tmp_path, bomb(9))
    (pr,) = problems(p)
    assert pr.file == str(p) and pr.line is not None
    assert "alias bomb" in pr.message and f"{yaml_reader.MAX_VALUES:,}" in pr.message


def test_aliases_within_the_limit_still_expand(tmp_path):
    p = write(tmp_path, bomb(2) + "description: ok\n")
    data, _ = yaml_reader.read_file(p)
    assert len(data["a2"]) == 10 and all(len(x) == 10 for x in data["a2"])
    assert data["a2"][3][4] == ["x"] * 10


def test_a_recursive_alias_is_refused(tmp_path):
    p = write(tmp_path, "name: r\nduration: 1\nx: &x [*x]\n"
              f"components: {{c: {{block: {BLOCK}}}}}\n")
    with pytest.raises(ScenarioError, match="nested deeper than 64 levels"):
        load_scenario(p)


def test_a_file_over_the_size_limit_is_refused_before_parsing(tmp_path, monkeypatch):
    p = tmp_path / "big.yaml"
    events = "".join(f"  - {{at: {i} ms, set: {{c.x: {i}}}}}\n" for i in range(120_000))
    p.write_text(f"name: big\nduration: 1\ncomponents: {{c: {{block: {BLOCK}}}}}\n"
                 f"events:\n{events}")
    assert p.stat().st_size > yaml_reader.MAX_FILE_BYTES
    (pr,) = problems(p)
    assert pr.file == str(p) and "limited to 4.0 MiB" in pr.message
    assert "EXOCOSIM_MAX_SCENARIO_MB" in pr.message
    monkeypatch.setenv("EXOCOSIM_MAX_SCENARIO_MB", "0.001")
    small = write(tmp_path, f"name: s\nduration: 1\ncomponents: {{c: {{block: {BLOCK}}}}}\n"
                  + "# padding\n" * 200)
    (pr,) = problems(small)
    assert "limited to 1.0 KiB" in pr.message


def test_merge_keys_merge_and_keep_their_lines(tmp_path):
    p = write(tmp_path, f"""\
        defaults: &ekf
          block: {BLOCK}
          parameters: {{n_q: 2}}
        name: merged
        duration: 1
        components:
          a: {{<<: *ekf}}
          b:
            <<: *ekf
            parameters: {{n_q: 3}}
        """.replace("defaults:", "x_defaults:"))
    data, where = yaml_reader.read_file(p)
    assert data["components"]["a"] == {"block": BLOCK, "parameters": {"n_q": 2}}
    assert data["components"]["b"]["parameters"] == {"n_q": 3}
    assert data["components"]["b"]["block"] == BLOCK
    # a merged key is located at its anchor, a key written here at its own line
    assert where[("components", "a", "block")] == (str(p), 2)
    assert where[("components", "b", "parameters")] == (str(p), 10)
    # the scenario itself then says what is wrong with the extra top-level key
    (pr,) = problems(p)
    assert pr.line == 1 and "unknown field 'x_defaults'" in pr.message


def test_earlier_merged_mapping_wins(tmp_path):
    p = write(tmp_path, "a: &a {k: 1, i: 1}\nb: &b {k: 2, j: 2}\nc: {<<: [*a, *b]}\n")
    data, _ = yaml_reader.read_file(p)
    assert data["c"] == {"k": 1, "i": 1, "j": 2}


@pytest.mark.parametrize("text, message", [
    ("name: !!python/object:os.system x\n", "YAML tag 'tag:yaml.org,2002:python/object"),
    ("name: !custom x\n", "YAML tag '!custom' is not allowed"),
    ("? [a, b]\n: 1\n", "a key must be a name or a number, found a list"),
    ("? {a: 1}\n: 1\n", "found a mapping"),
    ("x: {<<: 5}\n", "a merge key '<<' takes a mapping"),
    ("x: !!int abc\n", "cannot read value 'abc'"),
    ("a: 1\na: 2\n", "duplicate key 'a'"),
])
def test_what_yaml_allows_beyond_plain_data_is_located(tmp_path, text, message):
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    (pr,) = [x for x in exc.value.problems if message in x.message]
    assert pr.file == str(p) and pr.line is not None


@pytest.mark.parametrize("item, message", [
    ("=", "no NAME before '='"),
    ("=5", "no NAME before '='"),
    ("a..b=1", "no empty parts"),
    (".x=1", "no empty parts"),
    ("c.=1", "no empty parts"),
    ("c.n_q=", "no value after 'c.n_q='"),
    ("nothing", "expected NAME=VALUE"),
    ("c.n_q=!!python/name:os.system", "is not allowed"),
    ("c.n_q=&a [*a]", "nested deeper"),
    ("c.n_q=[1, 2", "YAML syntax error"),
    ("nobody.x=1", "no component 'nobody'"),
])
def test_set_forms_get_located_messages(tmp_path, item, message):
    p = write(tmp_path, f"name: s\nduration: 1\ncomponents: {{c: {{block: {BLOCK}}}}}\n")
    (pr,) = problems(p, [item])
    assert pr.file == "--set" and message in pr.message


def test_a_duration_in_radians_and_an_event_before_the_start(tmp_path):
    p = write(tmp_path, f"""\
        name: s
        duration: 1 rad
        components: {{c: {{block: {BLOCK}}}}}
        events:
          - {{at: -1 s, set: {{c.freeze_gain: true}}}}
        """)
    duration, event = problems(p)
    assert (duration.line, duration.field) == (2, "duration")
    assert "expected a duration" in duration.message and "'1 rad'" in duration.message
    assert "units" not in duration.message.replace("(units s", "")  # no connection advice
    assert (event.line, event.field) == (5, "events.0.at")
    assert "0 s or later" in event.message and "multiple" not in event.message


@pytest.mark.parametrize("name", ["../../x", "/tmp/abs", "a/b", "..", ".hidden", "-x", ""])
def test_a_run_name_cannot_leave_the_results_folder(tmp_path, name):
    p = write(tmp_path, f"name: '{name}'\nduration: 1\ncomponents: {{c: {{block: {BLOCK}}}}}\n")
    (pr,) = problems(p)
    assert pr.field == "name" and "one file name" in pr.message


def test_an_include_diamond_is_refused(tmp_path):
    write(tmp_path, "description: leaf\n", "l0.yaml")
    for i in range(1, 8):
        write(tmp_path, f"include: [l{i - 1}.yaml, l{i - 1}.yaml]\n", f"l{i}.yaml")
    p = write(tmp_path, f"include: l7.yaml\nname: d\nduration: 1\n"
              f"components: {{c: {{block: {BLOCK}}}}}\n")
    with pytest.raises(ScenarioError, match="more than 64 files"):
        load_scenario(p)


# -- fuzz ------------------------------------------------------------------------------------
VALID = {"name": "fuzz", "duration": "0.01 s", "step": "1 ms", "seed": 3,
         "components": {"c": {"block": BLOCK, "period": "4 ms",
                              "parameters": {"n_q": 2}}},
         "connections": [], "events": [{"at": "4 ms", "set": {"c.y": [0.1, 0.2]}}],
         "record": ["c.q_hat"], "metrics": [{"kind": "rms", "a": "c.q_hat"}]}

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from(["4 ms", "1 rad", "-1 s", "2 Hz", "c.q_hat", "a -> b",
                                     "c.x -> c.y", BLOCK, "x:Y", "../x.fmu", "nan", "1e400"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6) | scalars.filter(
        lambda v: isinstance(v, (str, int, bool))), inner, max_size=4)), max_leaves=12)
paths = st.lists(st.sampled_from(["name", "duration", "step", "seed", "components", "c",
                                  "block", "period", "parameters", "n_q", "connections",
                                  "events", 0, "at", "set", "record", "metrics", "kind", "a",
                                  "master", "order", "include", "report"]), min_size=1,
                 max_size=4)

YAML_CHARS = "ab:-[]{},&*!|>'\"#?<%@`\n \t0123.e+~=\\"


def _mutate(data, path, value):
    target = data
    for key in path[:-1]:
        if isinstance(target, dict) and key in target:
            target = target[key]
        elif isinstance(target, list) and isinstance(key, int) and key < len(target):
            target = target[key]
        else:
            break
    if isinstance(target, dict):
        target[path[-1]] = value
    elif isinstance(target, list) and target:
        target[0] = value


def _loads_or_refuses(tmp_path: Path, text: str, overrides=None) -> None:
    p = tmp_path / "fuzz.yaml"
    p.write_text(text)
    try:
        plan_scenario(p, overrides)
    except ScenarioError as exc:
        assert exc.problems and all(pr.message for pr in exc.problems)


#: EXOCOSIM_FUZZ_EXAMPLES=5000 for a longer search
FUZZ = settings(max_examples=int(os.environ.get("EXOCOSIM_FUZZ_EXAMPLES", 150)), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(text=st.text(alphabet=YAML_CHARS, max_size=120))
def test_fuzz_random_text_gives_no_traceback(tmp_path, text):
    _loads_or_refuses(tmp_path, text)


@FUZZ
@given(edits=st.lists(st.tuples(paths, values), max_size=3), aliases=st.booleans())
def test_fuzz_mutated_scenarios_give_no_traceback(tmp_path, edits, aliases):
    import copy

    data = copy.deepcopy(VALID)
    for path, value in edits:
        _mutate(data, path, value)
    try:
        text = yaml.safe_dump(data) if not aliases else yaml.dump(data, Dumper=yaml.SafeDumper,
                                                                  default_flow_style=True)
    except (yaml.YAMLError, TypeError, ValueError):
        return
    _loads_or_refuses(tmp_path, text)


@FUZZ
@given(item=st.text(alphabet="ab.c_=[]{}:!&* 0123-,n\\'\"", max_size=20))
def test_fuzz_set_strings_give_no_traceback(tmp_path, item):
    _loads_or_refuses(tmp_path, yaml.safe_dump(VALID), [item])
