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
def c_fmu(tmp_path_factory):
    """``c_fmu(name, version)``: path of a test C FMU of tests/cosim/c_fmus.py, built once per
    session into pytest's temporary folder."""
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("exocosim_test_c_fmus",
                                                  Path(__file__).parent / "c_fmus.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    build = module.build
    dest = tmp_path_factory.mktemp("c_fmus")
    built: dict[tuple[str, str], Path] = {}

    def get(name: str, version: str) -> Path:
        if (name, version) not in built:
            built[(name, version)] = build(name, version, dest)
        return built[(name, version)]

    return get
