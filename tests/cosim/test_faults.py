"""Faults inside a run, with FMUs and blocks that fail on purpose: NaN and inf (item 3), log
lines attributed to their own FMU (4), components that cannot be built (13), and components
isolated in a child process that crash, exit or hang (6)."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import exocosim
from cosim.errors import ExocosimError


def scenario(components, connections=(), **kw):
    return {"name": kw.pop("name", "f"), "duration": kw.pop("duration", 0.05),
            "components": components, "connections": list(connections), **kw}


def c_fmu(faulty, mode="none", at_s=0.02, **extra):
    return {"fmu": str(faulty["c"]),
            "parameters": {"mode": faulty["modes"][mode], "at_s": at_s}, **extra}


# -- NaN and inf -----------------------------------------------------------------------------
@pytest.mark.parametrize("mode, word", [("nan", "nan"), ("inf", "inf")])
def test_a_non_finite_output_stops_the_run_naming_component_variable_and_time(
        faulty, mode, word):
    res = exocosim.simulate(scenario({"f": c_fmu(faulty, mode), "g": c_fmu(faulty)},
                                     ["f.y -> g.u"], record=["f.y", "g.y"]))
    assert not res.complete and res.error_kind == "NonFiniteError"
    assert f"non-finite output f.y = {word}" in res.error
    assert "component 'f' from t = 0.02 s" in res.error and "allow_nonfinite" in res.error
    # the tick that made it is kept (row t = 0.021 s), nothing after it
    df = res.signals
    assert df.index[-1] == pytest.approx(0.021) and res.stopped_at == pytest.approx(0.021)
    assert not np.isfinite(df["f.y"].iloc[-1]) and np.isfinite(df["f.y"].iloc[:-1]).all()
    # before the fault, y = u + t (the FMU's law): the rows kept are right
    t = df.index.to_numpy()[:-1]
    np.testing.assert_allclose(df["f.y"].iloc[:-1], t, atol=1e-15)


def test_a_consumer_that_fails_on_nan_is_not_blamed_first(faulty):
    # f's NaN reaches the pythonfmu 'plant', which refuses it (returns False -> Discard)
    res = exocosim.simulate(scenario(
        {"f": c_fmu(faulty, "nan"),
         "plant": {"fmu": str(faulty["py"]), "parameters": {"mode": 6}}},
        ["f.y -> plant.u"]))
    assert res.error_kind == "NonFiniteError"
    assert res.error.startswith("non-finite output f.y = nan after the step of component 'f'")
    assert "then component 'plant': fmi2DoStep returned Discard" in res.error


def test_allow_nonfinite_lets_a_component_output_nan(faulty):
    res = exocosim.simulate(scenario({"f": c_fmu(faulty, "nan", allow_nonfinite=True)},
                                     record=["f.y", "f.count"]))
    assert res.complete
    y = res.signals["f.y"]
    assert y.loc[:0.02].notna().all() and y.loc[0.021:].isna().all()
    # its other outputs are not checked either, a downstream component still is
    res = exocosim.simulate(scenario({"f": c_fmu(faulty, "nan", allow_nonfinite=True),
                                      "g": c_fmu(faulty)}, ["f.y -> g.u"]))
    assert res.error_kind == "NonFiniteError" and "g.y = nan" in res.error


def test_a_block_that_outputs_nan_is_named(tmp_path):
    (tmp_path / "b.py").write_text(
        "from cosim.block import Block, Output\n"
        "class Bad(Block):\n"
        "    period_s = 0.001\n"
        "    @classmethod\n"
        "    def ports(cls, p):\n"
        "        return [Output('y', 2, 'rad')]\n"
        "    def step(self, t):\n"
        "        self.outputs['y'].v[1] = float('nan') if t >= 0.01 else t\n")
    res = exocosim.simulate(scenario({"b": {"block": f"{tmp_path / 'b.py'}:Bad"}}))
    assert "non-finite output b.y[2] = nan" in res.error and "t = 0.01 s" in res.error


# -- logs ------------------------------------------------------------------------------------
def test_an_fmu_log_line_goes_to_the_fmu_that_wrote_it(faulty, caplog):
    caplog.set_level(logging.WARNING, logger="cosim.fmu")
    res = exocosim.simulate(scenario({"f": c_fmu(faulty, "error"), "g": c_fmu(faulty),
                                      "h": c_fmu(faulty)}, ["f.y -> g.u", "g.y -> h.u"]))
    assert res.error.startswith("component 'f': fmi2DoStep returned Error at t = 0.02 s")
    # the FMU's own message (it starts with its instance name) is in f's error
    assert "[Error] logStatusError: f: failing on purpose in mode 1" in res.error
    lines = [r.getMessage() for r in caplog.records if "failing on purpose" in r.getMessage()]
    assert lines and all(line.startswith("f [Error]") for line in lines)


def test_a_pythonfmu_exception_with_logging_on_is_reported_by_its_fmu(faulty, caplog):
    caplog.set_level(logging.WARNING, logger="cosim.fmu")
    res = exocosim.simulate(scenario(
        {"f": {"fmu": str(faulty["py"]), "logging": True,
               "parameters": {"mode": 1, "at_s": 0.02}},
         "g": {"fmu": str(faulty["py"]), "logging": True}}, ["f.y -> g.u"]))
    assert "component 'f': fmi2DoStep returned Fatal at t = 0.02 s" in res.error
    assert "raised on purpose" in res.error
    fatal = [r.getMessage() for r in caplog.records if "[Fatal]" in r.getMessage()]
    assert fatal and all(m.startswith("f [Fatal]") for m in fatal)


# -- components that cannot be built -----------------------------------------------------------
def run_cli(tmp_path, components, *extra):
    import yaml

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(scenario(components)))
    return subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(p), "--no-progress",
                           "--out", str(tmp_path / "r"), *extra], capture_output=True,
                          text=True, timeout=300)


def test_an_fmu_whose_binary_does_not_load_gets_a_message(tmp_path, faulty):
    r = run_cli(tmp_path, {"x": {"fmu": str(faulty["corrupt"])}})
    assert r.returncode == 1 and "Traceback" not in r.stderr  # the scenario was fine
    assert (f"component 'x' (FMU {faulty['corrupt']}) could not be instantiated: its binary "
            "does not load") in r.stderr
    assert "binaries/linux64/faulty.so: wrong ELF class" in r.stderr
    assert "exocosim-" not in r.stderr  # no temporary path in the message
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())


def test_an_fmu_without_a_binary_for_this_platform_is_found_at_validate(tmp_path, faulty):
    r = run_cli(tmp_path, {"x": {"fmu": str(faulty["foreign"])}})
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "[components.x.fmu]" in r.stderr and "no binary for this platform (linux64)" in (
        r.stderr) and "binaries for: win64" in r.stderr


@pytest.mark.parametrize("exc", ["AttributeError('no attribute k')",
                                 "NotImplementedError('later')"])
def test_a_block_whose_setup_raises_gets_a_message(tmp_path, exc):
    (tmp_path / "b.py").write_text(
        "from cosim.block import Block, Output\n"
        "class B(Block):\n"
        "    @classmethod\n"
        "    def ports(cls, p):\n"
        "        return [Output('y')]\n"
        "    def setup(self):\n"
        f"        raise {exc}\n")
    r = run_cli(tmp_path, {"b": {"block": f"{tmp_path / 'b.py'}:B"}})
    assert r.returncode == 1 and "Traceback" not in r.stderr  # a component failed
    name = exc.split("(")[0]
    assert f"block 'b' (B): setup failed: {name}" in r.stderr


def test_a_block_file_with_a_syntax_error_is_located(tmp_path):
    (tmp_path / "b.py").write_text("class B(:\n    pass\n")
    r = run_cli(tmp_path, {"b": {"block": f"{tmp_path / 'b.py'}:B"}})
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert f"{tmp_path / 'b.py'}:1: syntax error in block file" in r.stderr


# -- isolate: true -------------------------------------------------------------------------------
def test_an_isolated_fmu_gives_the_same_signals(faulty, test_fmus):
    comps = {"f": c_fmu(faulty), "osc": {"fmu": str(test_fmus["oscillator"]),
                                        "parameters": {"s": 30}}}
    cons = ["osc.x -> f.u"]
    plain = exocosim.simulate(scenario(comps, cons, duration=0.2)).signals
    iso = exocosim.simulate(scenario({k: {**v, "isolate": True} for k, v in comps.items()},
                                     cons, duration=0.2, record=list(plain.columns))).signals
    pd.testing.assert_frame_equal(plain, iso)


def test_an_isolated_block_from_a_file_runs_in_the_child(blocks_file):
    comps = {"c": {"block": f"{blocks_file}:Counter", "period": "2 ms"}}
    plain = exocosim.simulate(scenario(comps, duration=0.02, record=["c.n", "c.t"])).signals
    iso = exocosim.simulate(scenario({"c": {**comps["c"], "isolate": True}}, duration=0.02,
                                     record=["c.n", "c.t"])).signals
    pd.testing.assert_frame_equal(plain, iso)


@pytest.mark.parametrize("mode, words", [
    ("segfault", ["killed by SIGSEGV", "Fatal Python error: Segmentation fault", "fmu.py"]),
    ("abort", ["killed by SIGABRT"]),
    ("exit", ["exited with status 7"]),
    ("error", ["fmi2DoStep returned Error at t = 0.02 s", "failing on purpose"]),
])
def test_an_isolated_fmu_that_crashes_ends_its_run_not_the_master(tmp_path, faulty, mode,
                                                                   words):
    run = exocosim.run(scenario({"f": c_fmu(faulty, mode, isolate=True), "g": c_fmu(faulty)},
                                ["f.y -> g.u"]), out=tmp_path, progress=False)
    res = run.result
    assert not res.complete and res.stopped_at == pytest.approx(0.02)
    assert "component 'f'" in res.error
    for w in words:
        assert w in res.error
    df = exocosim.load(run.folder)
    assert len(df) == 21 and df.attrs["run"]["status"] == "incomplete"
    # g.y = f.y + t = 2 t on the rows kept (f runs first in the tick)
    np.testing.assert_allclose(df["g.y"], 2 * df.index.to_numpy(), atol=1e-15)


def test_an_isolated_fmu_that_hangs_is_ended_at_the_step_timeout(tmp_path, faulty):
    run = exocosim.run(scenario({"f": c_fmu(faulty, "hang", isolate=True)}), out=tmp_path,
                       progress=False, step_timeout_s=1.0)
    res = run.result
    assert res.error_kind == "timeout" and res.stopped_at == pytest.approx(0.02)
    assert res.error == ("component 'f' (isolated) did not return from its step from "
                         "t = 0.02 s within 1 s; its process was ended")
    assert len(exocosim.load(run.folder)) == 21


def test_isolated_errors_are_exocosim_errors():
    from cosim.isolate import IsolatedComponentError

    assert issubclass(IsolatedComponentError, ExocosimError)


def test_a_pythonfmu_plant_does_not_shadow_the_process_modules(tmp_path):
    """The plant FMUs ship a copy of pythonfmu in their resources, which pythonfmu puts first
    on sys.path: afterwards the process imported that copy (without binaries), and a pythonfmu
    FMU built in the same process had none (found when a test ran the wrist plant before the
    test FMUs were built). The installed pythonfmu stays, the FMU's folder goes last."""
    root = Path(__file__).resolve().parents[2]
    code = ("import sys, exocosim, site; r = exocosim.simulate({'name': 'p', 'duration': 0.002, "
            "'components': {'plant': {'fmu': 'wrist_plant'}}}); import pythonfmu; "
            "print(r.complete, pythonfmu.__file__.startswith(tuple(site.getsitepackages())), "
            "[p for p in sys.path if '/exocosim-' in p] == sys.path[-1:])")
    r = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "True", "True"]
