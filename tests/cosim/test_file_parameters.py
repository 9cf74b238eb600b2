"""File parameters of blocks (cosim.block.file_path) are taken relative to the scenario file
that sets them: an included scenario's own folder, not the including one's."""

from __future__ import annotations

from pathlib import Path

import pytest

import exocosim
from cosim.errors import ScenarioError

BLOCKS = Path(__file__).parent / "blocks_for_tests.py"


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.fixture
def layout(tmp_path):
    write(tmp_path / "lib" / "data" / "n.txt", "4.5")
    write(tmp_path / "other" / "data" / "n.txt", "-2.0")
    base = write(tmp_path / "lib" / "base.yaml", f"""name: base
duration: 0.003 s
components:
  r: {{block: "{BLOCKS}:FileReader", period: 1 ms, parameters: {{source: data/n.txt}}}}
""")
    user = write(tmp_path / "user" / "mine.yaml", "include: ../lib/base.yaml\nname: mine\n")
    return tmp_path, base, user


def test_relative_to_the_file_that_sets_it(layout):
    root, base, user = layout
    for scenario in (base, user):
        assert exocosim.simulate(scenario).signals["r.x"].iloc[-1] == 4.5
    # set in the including file: relative to that one
    over = write(root / "other" / "over.yaml", "include: ../lib/base.yaml\nname: over\n"
                 "components: {r: {parameters: {source: data/n.txt}}}\n")
    assert exocosim.simulate(over).signals["r.x"].iloc[-1] == -2.0


def test_a_missing_file_is_located_with_the_folder_looked_in(layout):
    root, _, _ = layout
    bad = write(root / "user" / "bad.yaml", "include: ../lib/base.yaml\nname: bad\n"
                "components: {r: {parameters: {source: data/none.txt}}}\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml:3 .*number file 'data/none\.txt' not "
                                            r"found \(looked for .*user/data/none\.txt\)"):
        exocosim.plan_scenario(bad)
