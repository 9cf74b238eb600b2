"""Fixtures of the master's tests: small pythonfmu FMUs built once per session, and blocks."""

from __future__ import annotations

from pathlib import Path

import pytest

SRC = Path(__file__).parent / "fmu_src"


def _module(name: str, file: str):  # noqa: ANN202 - a test helper module
    """The module in this folder's ``file``, imported once (the tests are not a package)."""
    import importlib.util
    import sys

    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).parent / file)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses look their module up
        spec.loader.exec_module(module)
    return sys.modules[name]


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
def c_fmu(tmp_path_factory):
    """``c_fmu(name, version)``: path of a test C FMU of tests/cosim/c_fmus.py, built once per
    session into pytest's temporary folder."""
    build = _module("exocosim_test_c_fmus", "c_fmus.py").build
    dest = tmp_path_factory.mktemp("c_fmus")
    built: dict[tuple[str, str], Path] = {}

    def get(name: str, version: str) -> Path:
        if (name, version) not in built:
            built[(name, version)] = build(name, version, dest)
        return built[(name, version)]

    return get


@pytest.fixture(scope="session")
def lab_wrist(tmp_path_factory) -> Path:
    """The "lab's own wrist" FMU (fmu_src/exo_test_lab_wrist.py): our Exudyn wrist with other
    names, degrees, ulnar deviation positive and one generalized torque input per axis."""
    return _module("exocosim_test_lab_plant", "lab_plant.py").build(
        tmp_path_factory.mktemp("lab_wrist"))
