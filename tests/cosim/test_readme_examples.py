"""Every YAML example in the README is a whole scenario that validates (issue 13, item 16):
all its problems would be reported at once, so one failing example fails with all of them.
A fragment that is not a scenario belongs in a ```text block.

Each example is saved as a file in a folder beside which ``scenarios/`` is the project's (so
``include: ../scenarios/...`` works as it does for a lab's folder next to the checkout),
holding the lab FMUs the examples name (``lab_wrist.fmu``: the test's lab wrist)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cosim.api import plan_scenario
from cosim.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
BLOCK = re.compile(r"^```yaml\n(.*?)^```", re.S | re.M)


def examples() -> list[tuple[int, str]]:
    text = README.read_text()
    return [(text[:m.start()].count("\n") + 1, m.group(1)) for m in BLOCK.finditer(text)]


def test_the_readme_has_yaml_examples():
    assert len(examples()) >= 2


@pytest.mark.parametrize("line, text", examples(), ids=lambda x: str(x)[:20])
def test_a_readme_yaml_example_validates(tmp_path, monkeypatch, lab_wrist, line, text):
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "lab_wrist.fmu").symlink_to(lab_wrist)
    p = lab / f"readme_line_{line}.yaml"
    p.write_text(text)
    monkeypatch.chdir(ROOT)
    try:
        plan = plan_scenario(p)
    except ScenarioError as exc:
        pytest.fail(f"README.md:{line}: the example does not validate:\n{exc}")
    assert plan.n_ticks > 0 and plan.components
