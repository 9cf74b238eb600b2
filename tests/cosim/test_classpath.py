"""One syntax for a class named by a string (cosim.classpath): a scenario's ``block:`` and a
controller's ``model:`` accept the same spellings and fail with the same messages."""

from __future__ import annotations

import pytest

from cosim.block import Block
from cosim.classpath import ClassPathError, resolve_class, split
from plant.wrist.reduced import WristModel


def test_both_spellings_name_the_same_class():
    assert resolve_class("plant.wrist.reduced.WristModel") is WristModel
    assert resolve_class("plant.wrist.reduced:WristModel") is WristModel
    assert split("controllers.ekf.EKFKinematics") == ("controllers.ekf", "EKFKinematics")
    assert split("mylab.blocks:Gain") == ("mylab.blocks", "Gain")
    assert split("../lab/gain.py:Gain") == ("../lab/gain.py", "Gain")


@pytest.mark.parametrize("spec, match", [
    ("os.path.join", r"must point into this project's packages .* write 'os.path:join'"),
    ("os.system('x')", "is not a class path"),
    ("WristModel", "is not a class path"),
    ("plant.wrist.reduced:", "is not a class path"),
    ("plant.nothing.X", r"cannot import module 'plant.nothing'"),
    ("plant.wrist.reduced.WristModle", r"has no class 'WristModle'; did you mean WristModel"),
    ("plant.wrist.reduced.PARAMETER_NAMES", "is a tuple, not a class"),
    ("plant.wrist.reduced.math", "is a module, not a class"),
])
def test_bad_class_paths_say_what_is_wrong(spec, match):
    with pytest.raises(ClassPathError, match=match):
        resolve_class(spec)


def test_a_file_relative_to_a_folder_loads_once_and_its_errors_are_located(tmp_path):
    (tmp_path / "mine.py").write_text(
        "from cosim.block import Block\nclass Mine(Block):\n    pass\nclass Other:\n    pass\n")
    cls = resolve_class("mine.py:Mine", base=Block, base_dir=tmp_path)
    assert cls.__name__ == "Mine"
    assert resolve_class("mine.py:Mine", base=Block, base_dir=tmp_path) is cls  # one module
    with pytest.raises(ClassPathError, match="is not a subclass of cosim.block.Block"):
        resolve_class("mine.py:Other", base=Block, base_dir=tmp_path)
    with pytest.raises(ClassPathError, match=r"not a subclass of cosim.block.Block \(it is a "
                                             r"function\)"):
        resolve_class("os.path:join", base=Block)
    with pytest.raises(ClassPathError, match=r"has no class 'Mien'; did you mean Mine"):
        resolve_class("mine.py:Mien", base=Block, base_dir=tmp_path)
    with pytest.raises(ClassPathError, match=r"module file '.*nothere.py' not found"):
        resolve_class("nothere.py:X", base_dir=tmp_path)
    (tmp_path / "broken.py").write_text("def f(:\n")
    with pytest.raises(ClassPathError, match=r"broken.py:1: syntax error in block file"):
        resolve_class("broken.py:X", base_dir=tmp_path)
    (tmp_path / "raises.py").write_text("raise RuntimeError('at import')\n")
    with pytest.raises(ClassPathError, match=r"raised RuntimeError: at import"):
        resolve_class("raises.py:X", base_dir=tmp_path)
