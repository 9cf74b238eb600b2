"""The recording: streamed to the run folder in chunks (bounded memory), at a lower rate per
signal on request, the size said at validate, the output checked before running, and write
errors (a full disk, a file size limit) keeping what was written (issue 13, items 5, 9, 10)."""

from __future__ import annotations

import json
import resource
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest
import yaml

import exocosim
from cosim import recorder
from cosim.api import plan_scenario
from cosim.cli import main
from cosim.errors import ScenarioError
from cosim.results import OutputError, estimate


def osc_scenario(test_fmus, duration=0.5, **kw):
    return {"name": "rec", "duration": duration,
            "components": {"osc": {"fmu": str(test_fmus["oscillator"]),
                                   "parameters": {"s": 30}},
                           "g": {"fmu": str(test_fmus["gain"]), "parameters": {"k": 2}}},
            "connections": ["osc.x -> g.u"], **kw}


def test_a_streamed_run_equals_the_run_in_memory(tmp_path, test_fmus, monkeypatch):
    monkeypatch.setattr(recorder, "FIRST_ROWS", 7)  # many small chunks, one partial at the end
    monkeypatch.setattr(recorder, "CHUNK_ROWS", 13)
    scn = osc_scenario(test_fmus)
    mem = exocosim.simulate(scn).signals
    run = exocosim.run(scn, out=tmp_path, progress=False)
    disk = exocosim.load(run.folder)
    pd.testing.assert_frame_equal(disk, mem, check_freq=False)
    assert disk.attrs["units"] == mem.attrs["units"] and len(disk) == 501
    assert not list(run.folder.glob("signals*.log*"))  # converted, then removed


def test_record_every_decimates_exactly(tmp_path, test_fmus):
    full = exocosim.simulate(osc_scenario(test_fmus)).signals
    res = exocosim.simulate(osc_scenario(test_fmus, record={"every": "10 ms",
                                                            "signals": ["osc.x", "g.y"]}))
    df = res.signals
    assert len(df) == 51 and df.attrs["every_s"] == {"osc.x": 0.01, "g.y": 0.01}
    np.testing.assert_array_equal(df.index.to_numpy(), np.arange(51) * 10 * 1e-3)
    pd.testing.assert_frame_equal(df, full.iloc[::10][["osc.x", "g.y"]], check_freq=False)


def test_signals_at_two_rates_join_on_time_and_stream(tmp_path, test_fmus):
    scn = osc_scenario(test_fmus, record=["osc.x", {"signal": "g.y", "every": "25 ms"}])
    plan = plan_scenario(scn)
    assert plan.record_every == {"g.y": 25}
    run = exocosim.run(scn, out=tmp_path, progress=False)
    assert sorted(p.name for p in run.folder.glob("*.parquet")) == [
        "signals.parquet", "signals_25ms.parquet"]
    df = exocosim.load(run.folder)
    full = exocosim.simulate(osc_scenario(test_fmus)).signals
    np.testing.assert_array_equal(df["osc.x"], full["osc.x"])
    slow = df["g.y"].dropna()
    np.testing.assert_array_equal(slow.index.to_numpy(), np.arange(21) * 25 * 1e-3)  # t = k h
    np.testing.assert_array_equal(slow, full["g.y"].iloc[::25])
    rec = json.loads((run.folder / "run.json").read_text())
    assert rec["record_every_s"] == {"osc.x": 0.001, "g.y": 0.025}


def test_record_every_off_the_grid_is_located(tmp_path, test_fmus):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(osc_scenario(test_fmus, record={
        "every": "2.5 ms", "signals": ["osc.x", {"signal": "g.y", "every": "0 s"}]})))
    with pytest.raises(ScenarioError) as exc:
        plan_scenario(p)
    every, zero = exc.value.problems
    assert every.field == "record.every" and "not an integer multiple" in every.message
    assert zero.field == "record.signals.1.every" and "at least one base step" in zero.message


def test_validate_says_how_much_a_run_writes(tmp_path, test_fmus, capsys):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(osc_scenario(test_fmus, duration="1e6 s")))
    assert main(["validate", str(p)]) == 0
    out = capsys.readouterr().out
    # every output: osc.x, osc.v, g.y, g.w[1], g.w[2]; with time, 10^9 + 1 rows of 6 values
    assert "records 5 signals (1000000001 rows every 1 ms): about 44.7 GiB on disk" in out
    assert estimate(plan_scenario(p)) == (10**9 + 1) * 6 * 8
    p.write_text(yaml.safe_dump(osc_scenario(test_fmus, duration="1e6 s", record={
        "every": "1 s", "signals": ["osc.x"]})))
    assert main(["validate", str(p)]) == 0
    assert "records 1 signal (1000001 rows every 1000 ms): about 15.3 MiB" in (
        capsys.readouterr().out)


def test_a_run_larger_than_the_free_space_is_refused_before_it_starts(tmp_path, test_fmus,
                                                                      capsys):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(osc_scenario(test_fmus, duration="1e9 s")))
    assert main(["run", str(p), "--out", str(tmp_path / "r"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"--out {tmp_path / 'r'}: the run will write about 43.7 TiB" in err
    assert "record: {every: 10 ms" in err and not (tmp_path / "r").exists()


def test_memory_stays_bounded_on_a_long_run(tmp_path, test_fmus):
    # 100 000 ticks streamed: the recorder never holds more than one chunk per group
    scn = osc_scenario(test_fmus, duration=100.0)
    from cosim.master import Master
    from cosim.signal_log import LogSink

    plan = plan_scenario(scn)
    with Master(plan) as m:
        res = m.run(progress=False, recorder=LogSink(tmp_path))
        assert all(b.nbytes <= recorder.CHUNK_BYTES for b in m.recorder.bufs)
        assert m.recorder.bufs[0].shape[0] <= recorder.CHUNK_ROWS
    assert res.complete and res._signals is None  # nothing kept in memory
    rows = (tmp_path / "signals.0.log").stat().st_size // (6 * 8)
    assert rows == 100_001


def test_out_that_is_a_file_is_refused_before_anything_runs(tmp_path, test_fmus, capsys):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(osc_scenario(test_fmus)))
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["run", str(p), "--out", str(f), "--no-progress"]) == 2
    assert f"--out {f} is a file; give a folder" in capsys.readouterr().err
    assert main(["run", str(p), "--out", str(f / "sub"), "--no-progress"]) == 2
    assert f"--out {f / 'sub'} lies under the file {f}" in capsys.readouterr().err
    with pytest.raises(OutputError):
        exocosim.run(p, out=f)


def _run_limited(tmp_path, scn, limit_bytes):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(scn))

    def limit():  # in the child: files larger than limit_bytes cannot be written (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(p), "--no-progress",
                           "--folder", str(tmp_path / "run")], preexec_fn=limit,
                          capture_output=True, text=True, timeout=300)


def c_scenario(faulty, duration):
    """Two small C FMUs (they unpack within a small file size limit): y = u + t."""
    return {"name": "rec", "duration": duration,
            "components": {"a": {"fmu": str(faulty["c"])}, "b": {"fmu": str(faulty["c"])}},
            "connections": ["a.y -> b.u"]}


def test_a_write_error_mid_run_keeps_what_was_written(tmp_path, faulty):
    # the log may grow to 64 KiB: 1638 rows of 5 values (t, a.y, a.count, b.y, b.count); the
    # run has 20001
    r = _run_limited(tmp_path, c_scenario(faulty, 20.0), 64 * 1024)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "writing the signals failed: File too large (signals.0.log in" in r.stderr
    folder = tmp_path / "run"
    rec = json.loads((folder / "run.json").read_text())
    assert not rec["complete"] and rec["error_kind"] == "RecordError"
    df = exocosim.load(folder)
    assert 0 < len(df) <= 64 * 1024 // 40
    kept = rec["error"].split("; the ")[-1]
    assert kept.startswith(f"{len(df)} rows up to t = {df.index[-1]:.6g} s are kept")
    full = exocosim.simulate(c_scenario(faulty, 20.0)).signals
    np.testing.assert_array_equal(df.to_numpy(), full.iloc[:len(df)].to_numpy())


def _unshare_works() -> bool:
    if not shutil.which("unshare"):
        return False
    r = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=1m t /mnt"],
                       capture_output=True)
    return r.returncode == 0


@pytest.mark.skipif(not _unshare_works(), reason="needs unshare to mount a small tmpfs")
def test_a_full_disk_mid_run_keeps_what_was_written(tmp_path, faulty):
    # a 1 MiB file system of its own; the check before the run sees room for the run
    # (3 s: 117 KiB), then another writer fills the disk once the first rows are written
    spin = {"fmu": str(faulty["c"]), "parameters": {"mode": faulty["modes"]["spin"],
                                                   "at_s": 0.0, "spin_s": 0.001}}
    scn = {**c_scenario(faulty, 3.0), "components": {"a": spin, "b": {"fmu": str(faulty["c"])}}}
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(scn))
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    script = textwrap.dedent(f"""\
        mount -t tmpfs -o size=1m tmpfs {mnt} || exit 9
        (while [ ! -s {mnt}/run/signals.0.log ]; do sleep 0.05; done
         dd if=/dev/zero of={mnt}/filler bs=1k count=4000 2>/dev/null) &
        {sys.executable} -m cosim.cli run {p} --no-progress --folder {mnt}/run 2>&1
        echo "rc=$?"
        wait
        {sys.executable} -c "import exocosim, json; df = exocosim.load('{mnt}/run'); \
print('LOADED', len(df), df.attrs['run']['status'], df.index[-1])"
        """)
    r = subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True,
                       timeout=300)
    out = r.stdout
    assert "rc=1" in out, out + r.stderr
    assert "writing the signals failed: No space left on device" in out
    assert "are kept there" in out
    rows, status, last = out.split("LOADED ")[1].split()[:3]
    assert 0 < int(rows) < 3001 and status == "incomplete"
    # the rows on disk are whole and right: b.y = a.y + t = 2 t
    assert float(last) == pytest.approx((int(rows) - 1) * 1e-3)
