"""human FMU: Eq. (7) against an independent Python reimplementation on a recorded input, the
error integral against the exact integral at the 4 ms step of paper A, the band intention,
table interpolation against numpy.interp, impaired mode and bad parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.integrate as si
import scipy.signal as ss
from fmpy.fmi1 import FMICallException

H = 4e-3  # paper A steps the human at 250 Hz


@pytest.fixture(params=["2.0", "3.0"])
def human(request, signal_fmu):
    return signal_fmu("human", request.param)


def _table(tmp_path: Path, t: np.ndarray, values: np.ndarray, name="intent.csv") -> Path:
    path = tmp_path / name
    rows = ["time,fe,rud"] + [",".join(f"{x:.17g}" for x in (ti, *vi)) for ti, vi in
                              zip(t, values)]
    path.write_text("\n".join(rows) + "\n")
    return path


class TableIntention:
    """r1 from a table, as the FMU documents it, written independently with numpy."""

    def __init__(self, t: np.ndarray, v: np.ndarray):
        self.t, self.v = t, v
        seg = 0.5 * np.diff(t)[:, None] * (v[1:] + v[:-1])  # trapezoids: exact, v is linear
        self.cum = np.vstack([np.zeros(v.shape[1]), np.cumsum(seg, axis=0)])

    def value(self, x: float) -> np.ndarray:
        return np.array([np.interp(x, self.t, self.v[:, c]) for c in range(self.v.shape[1])])

    def slope(self, x: float) -> np.ndarray:
        if x < self.t[0] or x >= self.t[-1]:
            return np.zeros(self.v.shape[1])
        i = np.searchsorted(self.t, x, side="right") - 1
        return (self.v[i + 1] - self.v[i]) / (self.t[i + 1] - self.t[i])

    def antiderivative(self, x: float) -> np.ndarray:
        if x < self.t[0]:
            return (x - self.t[0]) * self.v[0]
        if x >= self.t[-1]:
            return self.cum[-1] + (x - self.t[-1]) * self.v[-1]
        i = np.searchsorted(self.t, x, side="right") - 1
        return self.cum[i] + 0.5 * (x - self.t[i]) * (self.v[i] + self.value(x))


def reference_human(intent: TableIntention, q: np.ndarray, qd: np.ndarray, h: float,
                    p: dict) -> tuple[np.ndarray, np.ndarray]:
    """tau and e_int after each step: Eq. (7)/(8) or impedance, saturated, with the timing
    of the FMU's documentation (state predicted with the known velocity over the step)."""
    e_int = np.zeros(q.shape[1])
    taus, ints = [], []
    for k in range(len(q)):
        t0, t1 = k * h, (k + 1) * h
        e_int = e_int + h * q[k] + 0.5 * h * h * qd[k] - (intent.antiderivative(t1)
                                                          - intent.antiderivative(t0))
        q1, r, rd = q[k] + h * qd[k], intent.value(t1), intent.slope(t1)
        if p.get("law", 0) == 0:
            tau = -(p["ki"] * e_int + p["kp"] * (q1 - r) + p["kd"] * (qd[k] - rd))  # Eq. (7)
        else:
            stiff = np.array([p[f"stiffness_nm_per_rad[{c}]"] for c in (1, 2)])
            damp = np.array([p[f"damping_nms_per_rad[{c}]"] for c in (1, 2)])
            tau = -(stiff * (q1 - r) + damp * (qd[k] - rd))
        taus.append(np.clip(tau, -p["tau_max_nm"], p["tau_max_nm"]))
        ints.append(e_int.copy())
    return np.array(taus), np.array(ints)


def _recorded_motion(steps: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A recorded wrist motion: smooth random q and an independent noisy velocity signal."""
    rng = np.random.default_rng(seed)
    b, a = ss.butter(2, 0.02)
    q = 0.4 * ss.lfilter(b, a, rng.standard_normal((steps, 2)), axis=0) / 0.1
    qd = np.gradient(q, H, axis=0) + 0.05 * rng.standard_normal((steps, 2))
    return q, qd


def _run(d, run_fmu, q, qd, h=H, outs=("tau", "r1", "r1d", "e_int")):
    names = [f"{o}[{c}]" for o in outs for c in (1, 2)]
    inputs = {"q[1]": q[:, 0], "q[2]": q[:, 1], "qd[1]": qd[:, 0], "qd[2]": qd[:, 1]}
    out = run_fmu(d, inputs, names, h, len(q))
    return {o: out[:, 2 * i:2 * i + 2] for i, o in enumerate(outs)}


GAINS_49C = {"kp": 1.0, "ki": 0.0625, "kd": 0.25, "tau_max_nm": 10.0}


@pytest.mark.parametrize("params", [
    GAINS_49C,                                                 # PID, Eq. (49c)
    {**GAINS_49C, "ki": 0.0},                                  # PD
    {**GAINS_49C, "kp": 4.0, "tau_max_nm": 0.3},               # saturated
    {"law": 1, "stiffness_nm_per_rad[1]": 2.0, "stiffness_nm_per_rad[2]": 3.5,
     "damping_nms_per_rad[1]": 0.1, "damping_nms_per_rad[2]": 0.4, "tau_max_nm": 10.0},
], ids=["pid", "pd", "saturated", "impedance"])
def test_law_matches_independent_reimplementation(human, open_fmu, run_fmu, tmp_path, params):
    rng = np.random.default_rng(1)
    t_tab = np.concatenate([[0.0], np.sort(rng.uniform(0.1, 7.9, 40)), [8.0]])
    v_tab = np.cumsum(0.05 * rng.standard_normal((len(t_tab), 2)), axis=0)
    intent = TableIntention(t_tab, v_tab)
    q, qd = _recorded_motion(2500)  # 10 s, past the end of the table
    d = open_fmu(human)
    d.setup({**params, "intention": 1, "table_file": str(_table(tmp_path, t_tab, v_tab))})
    out = _run(d, run_fmu, q, qd)
    tau, e_int = reference_human(intent, q, qd, H, {"law": 0, **params})
    np.testing.assert_allclose(out["e_int"], e_int, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["tau"], tau, rtol=0, atol=1e-12)
    if params["tau_max_nm"] < 1:
        assert np.any(np.abs(tau) == params["tau_max_nm"])


def test_error_integral_is_exact_at_4_ms(human, open_fmu, run_fmu):
    """e_I of Eq. (8) against the exact integral of q - r1 for a wrist moving as a known
    smooth function, stepped at 250 Hz. The FMU only sees q, qd at the step points."""
    T = 20.0
    w = 2 * np.pi * np.array([0.3, 0.23])

    def q_of(t):
        return 0.2 + 0.3 * np.sin(w * t[:, None] + 0.4)

    def q_int(t):  # exact antiderivative of q_of from 0
        return 0.2 * t[:, None] - 0.3 / w * (np.cos(w * t[:, None] + 0.4) - np.cos(0.4))

    steps = int(round(T / H))
    tk = np.arange(steps) * H
    q, qd = q_of(tk), 0.3 * w * np.cos(w * tk[:, None] + 0.4)
    d = open_fmu(human, name="coarse")
    d.setup({"seed": 3})
    e_int = _run(d, run_fmu, q, qd, outs=("e_int",))["e_int"]
    # r1 sampled densely by a second instance and integrated with Simpson's rule
    fine_h = H / 16
    f = open_fmu(human, name="fine")
    f.setup({"seed": 3})
    zeros = np.zeros((steps * 16, 2))
    r1 = np.vstack([f.get(["r1[1]", "r1[2]"]),
                    _run(f, run_fmu, zeros, zeros, h=fine_h, outs=("r1",))["r1"]])
    t_fine = np.arange(steps * 16 + 1) * fine_h
    r_int = si.cumulative_simpson(r1, x=t_fine, axis=0, initial=0.0)[16::16]
    exact = q_int(tk + H) - r_int
    err = np.max(np.abs(e_int - exact))
    # the only approximation is q(s) ~ q(t) + (s - t) qd(t) within a step: each step misses
    # q'' h^3 / 6, which sums to (h^2 / 6) (qd(T) - qd(0)); r1 is integrated exactly
    bound = H**2 / 6 * np.max(np.abs(qd - qd[0]))
    assert err <= 1.05 * bound + 1e-10
    assert err < 5e-6
    # a zero-order hold of q over the step (no use of qd) would be far off
    zoh = np.cumsum(H * q, axis=0) - r_int
    assert np.max(np.abs(zoh - exact)) > 100 * err


def test_band_intention(human, open_fmu, run_fmu):
    amp, off = [0.3, 0.15], [0.1, -0.2]
    d = open_fmu(human, name="a")
    d.setup({"seed": 5, "amplitude[1]": amp[0], "amplitude[2]": amp[1], "offset[1]": off[0],
             "offset[2]": off[1]})
    h = 0.02
    steps = 100000  # 2000 s for the spectral resolution of a 0.2 Hz wide band
    zeros = np.zeros((steps, 2))
    out = _run(d, run_fmu, zeros, zeros, h=h, outs=("r1", "r1d"))
    r1, r1d = out["r1"], out["r1d"]
    for c in range(2):
        assert np.max(np.abs(r1[:, c] - off[c])) <= amp[c] * (1 + 1e-12)
        assert np.max(np.abs(r1[:, c] - off[c])) > 0.5 * amp[c]
        f, p = ss.welch(r1[:, c] - off[c], fs=1 / h, nperseg=2**14)
        assert p[(f >= 0.2) & (f <= 0.4)].sum() / p.sum() > 0.99
        # r1d is the derivative of r1: five-point differences, error ~ h^4 r^(5) / 30 ~ 1e-7
        x = r1[:, c]
        fd = (x[:-4] - 8 * x[1:-3] + 8 * x[3:-1] - x[4:]) / (12 * h)
        np.testing.assert_allclose(r1d[2:-2, c], fd, rtol=0, atol=1e-6)
    assert abs(np.corrcoef(r1[:, 0], r1[:, 1])[0, 1]) < 0.2
    # seeds: the same gives the same intention, another a different one
    e = open_fmu(human, name="b")
    e.setup({"seed": 5, "amplitude[1]": amp[0], "amplitude[2]": amp[1], "offset[1]": off[0],
             "offset[2]": off[1]})
    g = open_fmu(human, name="c")
    g.setup({"seed": 6})
    z = np.zeros((500, 2))
    assert np.array_equal(_run(e, run_fmu, z, z, h=h, outs=("r1",))["r1"], r1[:500])
    assert np.mean(_run(g, run_fmu, z, z, h=h, outs=("r1",))["r1"] == r1[:500]) < 0.01


def test_intention_does_not_depend_on_the_step(human, open_fmu, run_fmu):
    fine = open_fmu(human, name="fine")
    fine.setup({})
    coarse = open_fmu(human, name="coarse")
    coarse.setup({})
    z1, z4 = np.zeros((4000, 2)), np.zeros((1000, 2))
    r_fine = _run(fine, run_fmu, z1, z1, h=1e-3, outs=("r1",))["r1"]
    r_coarse = _run(coarse, run_fmu, z4, z4, h=4e-3, outs=("r1",))["r1"]
    np.testing.assert_allclose(r_coarse, r_fine[3::4], rtol=0, atol=1e-13)


def test_table_interpolation_matches_numpy_interp(human, open_fmu, run_fmu, tmp_path):
    t_tab = np.array([0.5, 0.9, 1.0, 2.5, 3.0])
    v_tab = np.array([[0.1, -0.1], [0.3, 0.0], [0.2, 0.05], [-0.4, 0.5], [0.0, 0.2]])
    path = _table(tmp_path, t_tab, v_tab)
    h = 0.0037  # an odd step: times fall anywhere in the segments, before and after the table
    d = open_fmu(human)
    d.setup({"intention": 1, "table_file": str(path)})
    z = np.zeros((1000, 2))
    out = _run(d, run_fmu, z, z, h=h, outs=("r1", "r1d"))
    t = (np.arange(1000) + 1) * h
    intent = TableIntention(t_tab, v_tab)
    for c in range(2):
        np.testing.assert_allclose(out["r1"][:, c], np.interp(t, t_tab, v_tab[:, c]), rtol=0,
                                   atol=1e-14)
    np.testing.assert_allclose(out["r1d"], np.array([intent.slope(x) for x in t]), rtol=0,
                               atol=1e-12)


def test_table_from_the_fmu_resources(human, open_fmu):
    d = open_fmu(human)
    d.setup({"intention": 1, "table_file": "intention_example.csv"})
    d.step(0.0, 5.0)  # the example reaches 0.4 rad at 5 s on channel 1
    assert d.get(["r1[1]"])[0] == pytest.approx(0.4, abs=1e-9)


def test_impaired_mode(human, open_fmu, run_fmu, tmp_path):
    t_tab = np.array([0.0, 2.0, 4.0])
    v_tab = np.array([[0.0, 0.0], [0.8, -0.8], [0.0, 0.0]])
    path = _table(tmp_path, t_tab, v_tab)
    p = {**GAINS_49C, "ki": 0.0, "intention": 1, "table_file": str(path), "impaired": True,
         "impaired_damping_nms_per_rad[1]": 0.5, "range_lo[1]": -0.3, "range_hi[1]": 0.3,
         "range_lo[2]": -0.5, "range_hi[2]": 0.5, "range_stiffness_nm_per_rad": 20.0}
    steps = 1000
    q = np.column_stack([np.linspace(0, 0.6, steps), np.linspace(0, -0.2, steps)])
    qd = np.column_stack([np.full(steps, 0.15), np.full(steps, -0.05)])
    d = open_fmu(human)
    d.setup(p)
    out = _run(d, run_fmu, q, qd, outs=("tau", "r1", "r1d", "r_target", "r_target_d"))
    t1 = (np.arange(steps) + 1) * H
    intent = TableIntention(t_tab, v_tab)
    for c, (lo, hi, damp) in enumerate([(-0.3, 0.3, 0.5), (-0.5, 0.5, 0.0)]):
        raw = np.interp(t1, t_tab, v_tab[:, c])
        slope = np.array([intent.slope(x)[c] for x in t1])
        # r1 stays the healthy intention; the wearer tracks the clipped target
        np.testing.assert_allclose(out["r1"][:, c], raw, rtol=0, atol=1e-14)
        np.testing.assert_allclose(out["r1d"][:, c], slope, rtol=0, atol=1e-12)
        r1 = np.clip(raw, lo, hi)
        np.testing.assert_allclose(out["r_target"][:, c], r1, rtol=0, atol=1e-14)
        rd = slope * ((raw >= lo) & (raw <= hi))
        np.testing.assert_allclose(out["r_target_d"][:, c], rd, rtol=0, atol=1e-12)
        q1 = q[:, c] + H * qd[:, c]
        wall = np.where(q1 > hi, q1 - hi, np.where(q1 < lo, q1 - lo, 0.0))
        tau = -(p["kp"] * (q1 - r1) + p["kd"] * (qd[:, c] - rd)) - damp * qd[:, c] - 20.0 * wall
        np.testing.assert_allclose(out["tau"][:, c], np.clip(tau, -10, 10), rtol=0, atol=1e-12)
    assert np.any(q[:, 0] + H * qd[:, 0] > 0.3)  # the wall was reached on channel 1


def test_torque_at_initialization(human, open_fmu):
    d = open_fmu(human)
    d.setup({"q[1]": 0.2, "qd[1]": 0.1, "offset[1]": 0.0, "amplitude[1]": 0.0})
    tau, r1, e_int = d.get(["tau[1]"])[0], d.get(["r1[1]"])[0], d.get(["e_int[1]"])[0]
    assert (r1, e_int) == (0.0, 0.0)
    assert tau == pytest.approx(-(1.0 * 0.2 + 0.25 * 0.1), abs=1e-15)


@pytest.mark.parametrize("params,expected", [
    ({"amplitude[2]": -0.1}, "parameter amplitude[2] = -0.1 rad is out of range: it must be >= 0"),
    ({"intention": 1}, "parameter table_file is empty, but intention = 1"),
    ({"intention": 1, "table_file": "/no/such/intent.csv"}, "cannot open it"),
    ({"range_lo[1]": 0.5, "range_hi[1]": 0.1}, "range_hi[1] = 0.1 rad must be above range_lo[1]"),
    ({"tau_max_nm": 0.0}, "parameter tau_max_nm = 0 N.m is out of range: it must be > 0"),
    ({"kp": -1.0}, "parameter kp = -1 N.m/rad is out of range"),
    ({"f_lo_hz": 0.5, "f_hi_hz": 0.3}, "f_hi_hz = 0.3 Hz must not be below f_lo_hz = 0.5 Hz"),
    ({"law": 2}, "parameter law = 2 is out of range"),
    ({"n": 5}, "built for n = 2 channels"),
])
def test_bad_parameter_fails_initialization_with_message(human, open_fmu, params, expected):
    d = open_fmu(human)
    with pytest.raises(FMICallException):
        d.setup(params)
    assert expected in d.log_text()


@pytest.mark.parametrize("text,expected", [
    ("0,0.1,0.2\n1,0.2\n", "line 2: expected 3 columns"),
    ("0,0.1,0.2\n1,0.2,0.3\n1,0.2,0.3\n", "line 3: time 1 s does not increase"),
    ("# comment\nt,a,b\n0,0.1,0.2\n1,x,0.3\n", "line 4: field 2 is not a number"),
    ("# only a comment\n", "no data rows"),
])
def test_bad_table_fails_initialization_with_its_line(human, open_fmu, tmp_path, text,
                                                      expected):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    d = open_fmu(human)
    with pytest.raises(FMICallException):
        d.setup({"intention": 1, "table_file": str(path)})
    assert expected in d.log_text()
