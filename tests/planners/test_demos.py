"""Demonstration files (CSV and Parquet, long and one-per-file), located errors, phase
resampling, the minimum-jerk task and the synthetic healthy subjects (PAPER_B.md §4.2)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from planners.demos import (
    Demonstration,
    DemonstrationError,
    ReachTask,
    from_signals,
    healthy_demonstrations,
    min_jerk_reach,
    read_demonstrations,
    resample,
    stack_phase,
    write_demonstrations,
)

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def demos():
    return healthy_demonstrations(2, 2, seed=4)


def assert_same(a: list[Demonstration], b: list[Demonstration]) -> None:
    assert [d.name for d in a] == [d.name for d in b]
    for x, y in zip(a, b):
        for key in ("t", "q", "qd", "tau_o"):
            np.testing.assert_array_equal(getattr(x, key), getattr(y, key))


@pytest.mark.parametrize("target", ["all.csv", "all.parquet", "folder_csv", "folder_parquet"])
def test_write_then_read_gives_the_same_numbers(demos, tmp_path, target):
    fmt = "parquet" if target.endswith("parquet") else "csv"
    written = write_demonstrations(demos, tmp_path / target, fmt=fmt)
    assert len(written) == (1 if "." in target else len(demos))
    back = read_demonstrations(tmp_path / target)
    assert_same(demos, back)


def test_long_file_layout_is_the_documented_one(demos, tmp_path):
    write_demonstrations(demos[:1], tmp_path / "one.csv")
    header = (tmp_path / "one.csv").read_text().splitlines()[0]
    assert header == ("demo,t,q[1],q[2],q[3],qd[1],qd[2],qd[3],"
                      "tau_o[1],tau_o[2],tau_o[3]")


def test_a_lab_file_without_qd_and_tau_gets_central_difference_velocities(tmp_path):
    t = np.arange(0, 2.0001, 0.004)
    q = np.column_stack([np.sin(t), 0.5 * t ** 2])
    pd.DataFrame({"t": t, "q[1]": q[:, 0], "q[2]": q[:, 1]}).to_csv(tmp_path / "lab.csv",
                                                                     index=False)
    (d,) = read_demonstrations([tmp_path / "lab.csv"])
    assert d.name == "lab" and d.tau_o is None and d.n == 2
    np.testing.assert_allclose(d.qd[1:-1], np.column_stack([np.cos(t), t])[1:-1], atol=3e-6)


def write_csv(tmp_path, text):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("t,q[1],qd[l]\n0,0,0\n", r"unknown column\(s\) 'qd\[l\]'"),
    ("time,q[1]\n0,0\n", "column 't' .* missing"),
    ("t,qd[1]\n0,0\n1,0\n", r"no joint angle columns"),
    ("t,q[1],q[3]\n0,0,0\n1,0,0\n", r"missing: q\[2\]"),
    ("t,q[1],q[2],qd[1]\n0,0,0,0\n1,0,0,0\n", r"qd columns .* missing: qd\[2\]"),
    ("t,q[1]\n0,0\n0.1,0\n0.1,0\n", r"row 3 has t = 0.1 after t = 0.1 at row 2"),
    ("t,q[1],qd[1]\n0,0,0\n0.1,abc,0\n", r"column 'q\[1\]' row 2 holds 'abc'"),
    ("demo,t,q[1],qd[1]\na,0,0,0\na,1,0,0\nb,0,0,0\nb,1,0,inf\n",
     r"demonstration 'b': non-finite value inf in column 'qd' at row 2"),
])
def test_bad_files_get_located_messages(tmp_path, text, message):
    with pytest.raises(DemonstrationError, match=message) as info:
        read_demonstrations(write_csv(tmp_path, text))
    assert "bad.csv" in str(info.value)


def test_other_bad_sources(tmp_path, demos):
    with pytest.raises(DemonstrationError, match="no .csv or .parquet"):
        read_demonstrations(tmp_path)
    with pytest.raises(DemonstrationError, match="unknown file type '.txt'"):
        read_demonstrations(tmp_path / "x.txt")
    with pytest.raises(DemonstrationError, match="not found"):
        read_demonstrations(tmp_path / "x.csv")
    (tmp_path / "broken.parquet").write_bytes(b"not parquet")
    with pytest.raises(DemonstrationError, match="cannot be read as parquet"):
        read_demonstrations(tmp_path / "broken.parquet")
    one = Demonstration(demos[0].t, demos[0].q[:, :2], demos[0].qd[:, :2], name="two")
    write_demonstrations([demos[0], one], tmp_path / "mixed")
    with pytest.raises(DemonstrationError, match="different joint counts"):
        read_demonstrations(tmp_path / "mixed")
    with pytest.raises(DemonstrationError, match=r"qd has shape \(3, 3\), expected \(4, 3\)"):
        Demonstration(np.arange(4.0), np.zeros((4, 3)), np.zeros((3, 3)), name="x")


def test_resample_to_phase(demos):
    d = demos[0]
    p = resample(d, 200)
    assert p.q.shape == (200, 3) and p.z[0] == 0 and p.z[-1] == 1
    # at the grid points that coincide with samples the values are the samples
    T = d.duration_s
    z_s = (d.t - d.t[0]) / T
    for zi in (0, 50, 199):
        j = int(np.argmin(np.abs(z_s - p.z[zi])))
        if abs(z_s[j] - p.z[zi]) < 1e-12:
            np.testing.assert_allclose(p.q[zi], d.q[j], rtol=0, atol=1e-15)
    # linear interpolation is exact for a linear signal; dq/dz = qd * T
    t = np.linspace(0, 3, 31)
    lin = Demonstration(t, np.column_stack([2 * t, -t]), np.tile([2.0, -1.0], (31, 1)))
    pl = resample(lin, 7)
    np.testing.assert_allclose(pl.q, np.column_stack([6 * pl.z, -3 * pl.z]), atol=1e-14)
    np.testing.assert_allclose(pl.dq_dz, np.tile([6.0, -3.0], (7, 1)), atol=1e-14)
    with pytest.raises(DemonstrationError, match="another phase grid"):
        stack_phase([resample(d, 200), resample(d, 100)])


def test_min_jerk_reach_peaks_rest_and_derivatives():
    T, peaks = 6.0, np.array([25.0, 50.0, 100.0]) * DEG
    t = np.linspace(-0.5, 6.5, 7001)
    q, qd, qdd = min_jerk_reach(t, T, peaks)
    np.testing.assert_allclose(q[np.argmin(np.abs(t - 3.0))], peaks, rtol=1e-12)
    assert np.all(q[t <= 0] == 0) and np.all(q[t >= T] == 0)
    h = t[1] - t[0]
    np.testing.assert_allclose(qd[1:-1], (q[2:] - q[:-2]) / (2 * h), atol=2e-6)
    # the jerk jumps at 0, T/2 and T: central differences of qd are O(h) there only
    smooth = np.min(np.abs(t[1:-1, None] - [0.0, 3.0, 6.0]), axis=1) > 1.5 * h
    np.testing.assert_allclose(qdd[1:-1][smooth], ((qd[2:] - qd[:-2]) / (2 * h))[smooth],
                               atol=2e-6)
    np.testing.assert_allclose(qdd[np.abs(t - 3.0) < 1e-9], 0.0, atol=1e-12)
    # minimum jerk: peak speed 1.875 A / (T/2)
    np.testing.assert_allclose(np.abs(qd).max(0), 1.875 * peaks / 3.0, rtol=1e-6)


def test_healthy_demonstrations_are_seeded():
    a, b = healthy_demonstrations(2, 3, seed=9), healthy_demonstrations(2, 3, seed=9)
    assert_same(a, b)
    c = healthy_demonstrations(2, 3, seed=10)
    assert not np.array_equal(a[0].q, c[0].q)
    assert [d.name for d in a] == ["s1_r1", "s1_r2", "s1_r3", "s2_r1", "s2_r2", "s2_r3"]
    more = healthy_demonstrations(3, 5, seed=9)               # extends, never reshuffles
    assert_same(a[:3], more[:3])
    assert_same(a[3:], more[5:8])


def test_healthy_demonstrations_follow_the_stated_variability():
    task = ReachTask()
    many = healthy_demonstrations(400, 1, seed=2, task=task)
    start = np.array([d.q[0] for d in many]) / DEG                      # subject offsets
    np.testing.assert_allclose(start.std(0), 3.0, rtol=0.12)
    np.testing.assert_allclose(start.mean(0), 0.0, atol=0.5)
    durations = np.array([d.duration_s for d in many])
    assert abs(durations.mean() - 6.0) < 0.08 and abs(durations.std() - 0.5) < 0.06
    mid = np.array([d.q[d.t.size // 2] - d.q[0] for d in many]) / DEG      # peak above start
    np.testing.assert_allclose(mid.mean(0), [25, 50, 100], rtol=0.02)
    # amplitude sd 0.08 (subject) and 0.03 (repetition), smooth noise variance 1 deg^2 there
    sd = np.sqrt((np.array([25, 50, 100]) * math.hypot(0.08, 0.03)) ** 2 + 1.0)
    np.testing.assert_allclose(mid.std(0), sd, rtol=0.12)
    # the passive-mode torque stand-in: I q'' + c q' + G sin q plus 0.05 N.m white noise
    d = many[0]
    tau = (np.asarray(task.inertia_kg_m2) * np.gradient(d.qd, d.t, axis=0)
           + np.asarray(task.damping_nms_rad) * d.qd + np.asarray(task.gravity_nm) * np.sin(d.q))
    resid = (d.tau_o - tau)[5:-5]
    np.testing.assert_allclose(resid.std(0), 0.05, rtol=0.1)


def test_smooth_noise_has_one_degree_rms():
    quiet = ReachTask(amplitude_sd=0, offset_sd_deg=0, duration_sd_s=0, repetition_sd=0)
    reps = healthy_demonstrations(1, 300, seed=3, task=quiet)
    q0, _, _ = min_jerk_reach(reps[0].t, reps[0].duration_s, np.array([25, 50, 100]) * DEG)
    ms = np.mean([np.mean((d.q - q0) ** 2) for d in reps]) / DEG ** 2
    assert abs(ms - 1.0) < 0.1
    assert np.abs(reps[0].q[[0, -1]] - q0[[0, -1]]).max() < 1e-12      # zero at both ends


def test_task_checks_its_sizes():
    with pytest.raises(ValueError, match="gravity_nm needs one value per joint"):
        ReachTask(peaks_deg=[10.0, 20.0], inertia_kg_m2=[1, 1], damping_nms_rad=[1, 1])
    with pytest.raises(ValueError, match="extra"):
        ReachTask(peak_deg=[1.0])


def test_from_signals_of_a_run(demos):
    d = demos[0]
    cols = {f"plant.{b}[{i + 1}]": a[:, i] for b, a in (("q", d.q), ("qd", d.qd),
                                                        ("tau_o", d.tau_o)) for i in range(3)}
    signals = pd.DataFrame(cols, index=d.t + 2.0)          # recorded from t = 2 s on
    signals["human.r1[1]"] = 0.0
    back = from_signals(signals, start_s=2.0, name="rep1")
    np.testing.assert_allclose(back.t, d.t, atol=1e-12)
    np.testing.assert_array_equal(back.q, d.q)
    np.testing.assert_array_equal(back.tau_o, d.tau_o)
    cut = from_signals(signals, start_s=3.0, stop_s=4.0)
    assert cut.t[0] == 0 and cut.duration_s == pytest.approx(1.0, abs=0.005)
    with pytest.raises(DemonstrationError, match=r"columns robot.q\[1\]"):
        from_signals(signals, "robot")
