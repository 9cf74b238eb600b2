"""Faults that end the process, through the command line: a segfault, abort or exit inside an
FMU, SIGKILL, SIGTERM, Ctrl-C landing inside a pythonfmu FMU, a C FMU that hangs, timeouts
(issue 13, items 5-7). Each checks the exit code, the message and what was kept on disk."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import exocosim


def start(tmp_path: Path, scn: dict, *args: str) -> tuple[subprocess.Popen, Path]:
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(scn))
    folder = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(p), "--no-progress",
                             "--folder", str(folder), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    return proc, folder


def wait_rows(folder: Path, rows: int, proc: subprocess.Popen, timeout_s: float = 120) -> None:
    """Until the run's log holds ``rows`` rows (its first chunks are flushed)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        log = folder / "signals.0.log"
        header = folder / "signals.log.json"
        if log.exists() and header.exists():
            width = len(json.loads(header.read_text())["groups"][0]["columns"]) + 1
            if log.stat().st_size // (8 * width) >= rows:
                return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the run did not get going")


def finish(proc: subprocess.Popen, timeout_s: float = 120) -> tuple[int, str]:
    out, err = proc.communicate(timeout=timeout_s)
    return proc.returncode, err


def slow(faulty: dict, spin_s: float = 0.002) -> dict:
    """A component that takes ``spin_s`` of C time per step (so a run lasts)."""
    return {"fmu": str(faulty["c"]), "parameters": {"mode": faulty["modes"]["spin"],
                                                   "at_s": 0.0, "spin_s": spin_s}}


def c_fmu(faulty: dict, mode: str, at_s: float) -> dict:
    return {"fmu": str(faulty["c"]), "parameters": {"mode": faulty["modes"][mode],
                                                   "at_s": at_s}}


def scenario(components: dict, duration: float = 3.0, **kw) -> dict:
    return {"name": "p", "duration": duration, "components": components, **kw}


def assert_rows_right(df, n_min: int) -> None:
    """At least ``n_min`` rows, on the tick grid, with y = u + t of the faulty FMU (u = 0)."""
    assert len(df) >= n_min
    t = df.index.to_numpy()
    np.testing.assert_allclose(t, np.arange(len(t)) * 1e-3, atol=1e-12)
    np.testing.assert_allclose(df["s.y"], t, atol=1e-12)


def mine(pid: int) -> list[str]:
    return [n for n in os.listdir(tempfile.gettempdir()) if n.startswith(f"exocosim-{pid}-")]


@pytest.mark.parametrize("mode, code", [("segfault", -signal.SIGSEGV),
                                        ("abort", -signal.SIGABRT), ("exit", 7)])
def test_a_crash_inside_an_fmu_keeps_the_streamed_rows(tmp_path, faulty, mode, code):
    proc, folder = start(tmp_path, scenario({"s": slow(faulty), "f": c_fmu(faulty, mode, 1.0)},
                                            record=["s.y"]))
    rc, err = finish(proc)
    assert rc == code
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "running" and rec["pid"] == proc.pid  # it never finished
    df = exocosim.load(folder)
    # chunks hold about 0.5 s of wall time (at most 8192 rows): most of the 1000 rows remain
    assert_rows_right(df, 500)
    assert df.attrs["run"]["recovered"]["until_s"][0] <= 1.0
    if mode != "exit":  # a signal: the fault handler wrote the stack into the folder
        crash = (folder / "crash.txt").read_text()
        assert "Fatal Python error" in crash and "in step" in crash and "cosim/master.py" in crash
    assert mine(proc.pid)  # its temporary folder is left behind ...
    exocosim.simulate(scenario({"s": slow(faulty, 0.0)}, duration=0.01))
    assert not mine(proc.pid)  # ... and removed by the next run


def test_os_exit_inside_a_pythonfmu_fmu_keeps_the_rows(tmp_path, faulty):
    proc, folder = start(tmp_path, scenario(
        {"s": slow(faulty), "f": {"fmu": str(faulty["py"]),
                                  "parameters": {"mode": 4, "at_s": 1.0}}}, record=["s.y"]))
    rc, _ = finish(proc)
    assert rc == 5
    assert_rows_right(exocosim.load(folder), 500)


def test_sigkill_keeps_all_but_the_last_chunk(tmp_path, faulty):
    proc, folder = start(tmp_path, scenario({"s": slow(faulty)}, duration=30.0))
    wait_rows(folder, 300, proc)
    time.sleep(1.0)
    proc.kill()
    proc.wait()
    df = exocosim.load(folder)
    assert_rows_right(df, 300)
    assert df.attrs["run"]["status"] == "running"


@pytest.mark.parametrize("sig, code, words", [
    (signal.SIGTERM, 143, "terminated by SIGTERM"),
    (signal.SIGINT, 130, "interrupted by the user (SIGINT)"),
])
def test_sigterm_and_ctrl_c_inside_a_pythonfmu_fmu_stop_at_the_tick(tmp_path, faulty, sig,
                                                                      code, words):
    # the 'plant' spends its steps in Python: the signal lands inside the FMU's code
    plant = {"fmu": str(faulty["py"]), "parameters": {"mode": 5, "at_s": 0.0, "spin_s": 0.002}}
    proc, folder = start(tmp_path, scenario({"s": slow(faulty, 0.0), "plant": plant},
                                            duration=60.0, record=["s.y", "plant.y"]))
    wait_rows(folder, 200, proc)
    proc.send_signal(sig)
    rc, err = finish(proc)
    assert rc == code, err
    assert words in err and "Discard" not in err and "Fatal" not in err
    rec = json.loads((folder / "run.json").read_text())
    assert rec["status"] == "incomplete" and not rec["complete"]
    assert rec["error"].startswith(words)
    df = exocosim.load(folder)
    assert df.index[-1] == pytest.approx(rec["stopped_at_s"])
    assert_rows_right(df, 200)
    np.testing.assert_allclose(df["plant.y"].iloc[1:], df.index[1:], atol=1e-12)
    assert (folder / "report.md").exists() and not mine(proc.pid)


def test_ctrl_c_with_a_hung_c_fmu_ends_the_run_naming_the_call(tmp_path, faulty):
    proc, folder = start(tmp_path, scenario({"s": slow(faulty), "f": c_fmu(faulty, "hang", 0.5)},
                                            record=["s.y"]), "--grace", "1s")
    wait_rows(folder, 200, proc)  # chunks of about 0.5 s: the second one ends near row 266
    time.sleep(2.0)  # the FMU hangs from t = 0.5 s, about 0.6 s of wall time later
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    rc, err = finish(proc, timeout_s=60)
    assert rc == 130 and time.monotonic() - t0 < 20
    assert ("interrupted by the user (SIGINT), but component 'f' did not return from fmi2DoStep "
            "in its step from t = 0.5 s within 1 s") in err
    rec = json.loads((folder / "run.json").read_text())
    assert rec["error_kind"] == "interrupted" and rec["stopped_at_s"] == pytest.approx(0.5)
    df = exocosim.load(folder)  # every row up to the hang, flushed by the watchdog
    assert len(df) == 501
    assert_rows_right(df, 501)


def test_step_timeout_ends_a_hung_call(tmp_path, faulty):
    proc, folder = start(tmp_path, scenario({"s": slow(faulty, 0.0),
                                             "f": c_fmu(faulty, "hang", 0.25)},
                                            record=["s.y"]), "--step-timeout", "1.5 s")
    rc, err = finish(proc)
    assert rc == 1
    assert ("step timeout: component 'f' did not return from fmi2DoStep in its step from "
            "t = 0.25 s within 1.5 s") in err
    df = exocosim.load(folder)
    assert len(df) == 251 and df.attrs["run"]["error_kind"] == "hang"


def test_wall_clock_timeout_stops_the_run_and_keeps_it(tmp_path, faulty):
    proc, folder = start(tmp_path, scenario({"s": slow(faulty)}, duration=600.0),
                         "--timeout", "2s")
    rc, err = finish(proc)
    assert rc == 1 and "stopped by the wall-clock timeout of 2 s at t = " in err
    rec = json.loads((folder / "run.json").read_text())
    assert rec["error_kind"] == "timeout" and 0.1 < rec["stopped_at_s"] < 600
    assert_rows_right(exocosim.load(folder), 100)


def test_ctrl_c_with_a_hung_isolated_fmu_ends_the_child(tmp_path, faulty):
    f = {**c_fmu(faulty, "hang", 0.2), "isolate": True}
    proc, folder = start(tmp_path, scenario({"s": slow(faulty), "f": f}, record=["s.y"]),
                         "--grace", "2s")
    wait_rows(folder, 16, proc)
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    rc, err = finish(proc)
    assert rc == 130
    assert ("interrupted by the user (SIGINT): component 'f' (isolated) did not return from "
            "its step from t = 0.2 s within 1 s; its process was ended") in err
    assert len(exocosim.load(folder)) == 201


@pytest.mark.slow
@pytest.mark.parametrize("mode, text", [
    (1, "RuntimeError('raised on purpose at t = 0.05 s')"),
    (7, "ValueError('bad value %s %s %s %s %s %n at t = 0.05 s (100%)')"),
])
def test_a_pythonfmu_fmu_that_raises_with_logging_on_never_crashes(tmp_path, faulty, mode,
                                                                    text):
    """Item 15. Two faults made this a segfault, one every time and one now and then: fmpy's
    logger proxy formatted pythonfmu's already formatted text again ('%s' in an exception's
    text read arguments that were not there), and fmi2Terminate was called on the Fatal
    instance, whose Python object pythonfmu had released (a use after free: it crashed when the
    memory had been reused, e.g. after the report was written)."""
    f = {"fmu": str(faulty["py"]), "logging": True, "parameters": {"mode": mode, "at_s": 0.05}}
    g = {"fmu": str(faulty["py"]), "logging": True}
    for i in range(3):
        (tmp_path / str(i)).mkdir()
        proc, folder = start(tmp_path / str(i), scenario({"f": f, "g": g}, duration=0.1,
                                                         connections=["f.y -> g.u"]))
        rc, err = finish(proc)
        assert rc == 1, err
        assert "component 'f': fmi2DoStep returned Fatal at t = 0.05 s" in err
        assert text in err and "WARNING cosim.fmu: f [Fatal]" in err
        assert len(exocosim.load(folder)) == 51
