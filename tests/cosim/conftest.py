"""Fixtures of the master's tests: small pythonfmu FMUs built once per session, and blocks."""

from __future__ import annotations

from pathlib import Path

import pytest

SRC = Path(__file__).parent / "fmu_src"


def _build(script: str, dest: Path) -> Path:
    from pythonfmu import FmuBuilder

    return FmuBuilder.build_FMU(SRC / script, dest=dest)


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> dict[str, Path]:
    """Paths of the test FMUs: source, gain, oscillator."""
    dest = tmp_path_factory.mktemp("test_fmus")
    return {
        "source": _build("exo_test_source.py", dest),
        "gain": _build("exo_test_gain.py", dest),
        "oscillator": _build("exo_test_oscillator.py", dest),
    }


@pytest.fixture(scope="session")
def blocks_file() -> str:
    """Path of the test blocks module, for 'file.py:Class' references in scenarios."""
    return str(Path(__file__).parent / "blocks_for_tests.py")


@pytest.fixture(scope="session")
def lab_wrist(tmp_path_factory) -> Path:
    """The "lab's own wrist" FMU (fmu_src/exo_test_lab_wrist.py): our Exudyn wrist with other
    names, degrees, ulnar deviation positive and one generalized torque input per axis."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("lab_plant", Path(__file__).parent
                                                  / "lab_plant.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build(tmp_path_factory.mktemp("lab_wrist"))
