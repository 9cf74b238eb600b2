"""human FMU for paper B's 3-joint wearer (J1, J2, J4; n = 3): the minimum-jerk reach
intention, the per-channel impedance law, the impaired target, the hold window of Fig. 9,
FMI 2 vs 3, fmpy.simulate_fmu and the master. The oracle is written here from the formulas
(PAPER_B.md 4.2 and the FMU's documentation): the profile as a numpy polynomial, integrals by
scipy's adaptive quadrature, a 1-DOF joint integrated in the test for the physics of the hold.
"""

from __future__ import annotations

import math
from pathlib import Path

import fmpy
import numpy as np
import pytest
import scipy.integrate as si
from fmpy.fmi1 import FMICallException
from numpy.polynomial import Polynomial

import exocosim
from cosim.block import Block, BlockParams, Output

N = 3
PEAKS = np.radians([25.0, 50.0, 100.0])  # PAPER_B.md 4.2: J1, J2, J4 from rest
#: the minimum-jerk shape of the normalized time s (PAPER_B.md 4.2, Flash & Hogan)
MIN_JERK = Polynomial([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
PARTS = ("tau", "r1", "r1d", "r_target", "r_target_d", "e_int", "q_hold")


@pytest.fixture(params=["2.0", "3.0"])
def human3(request, signal_fmu):
    return signal_fmu("human", request.param, n=N)


class ReachOracle:
    """r1 of the reach task: out in T/2 and back in T/2 along MIN_JERK, a pause at rest,
    `repeats` reaches from `start` (0: forever)."""

    def __init__(self, rest, peak, T=6.0, pause=0.0, start=0.0, repeats=0):
        self.rest, self.peak = np.asarray(rest, float), np.asarray(peak, float)
        self.T, self.pause, self.start, self.repeats = T, pause, start, repeats

    def _shape(self, t: float) -> tuple[float, float]:
        """(shape, d shape / dt) at t."""
        u = t - self.start
        period = self.T + self.pause
        k, w = divmod(u, period)
        if u <= 0 or (self.repeats and k >= self.repeats) or w >= self.T:
            return 0.0, 0.0
        half = self.T / 2
        if w < half:
            return MIN_JERK(w / half), MIN_JERK.deriv()(w / half) / half
        return MIN_JERK((self.T - w) / half), -MIN_JERK.deriv()((self.T - w) / half) / half

    def value(self, t: float) -> np.ndarray:
        return self.rest + (self.peak - self.rest) * self._shape(t)[0]

    def slope(self, t: float) -> np.ndarray:
        return (self.peak - self.rest) * self._shape(t)[1]

    def breaks(self) -> np.ndarray:
        period = self.T + self.pause
        k = np.arange(self.repeats or 200)
        return (self.start + k[:, None] * period + np.array([0, self.T / 2, self.T])).ravel()


class Deviated:
    """The impaired target from the documented formula: clip(c + a (g(t0 + (t - t0) / sigma)
    - c) + o, lo, hi), derivative 0 while clipped."""

    def __init__(self, g: ReachOracle, scale, offset, stretch, lo, hi):
        self.g, self.a, self.o, self.sigma = g, np.asarray(scale), np.asarray(offset), stretch
        self.lo, self.hi = np.asarray(lo), np.asarray(hi)

    def _tau(self, t: float) -> float:
        return self.g.start + (t - self.g.start) / self.sigma

    def raw(self, t: float) -> np.ndarray:
        return self.g.rest + self.a * (self.g.value(self._tau(t)) - self.g.rest) + self.o

    def value(self, t: float) -> np.ndarray:
        return np.clip(self.raw(t), self.lo, self.hi)

    def slope(self, t: float) -> np.ndarray:
        r = self.raw(t)
        inside = (r >= self.lo) & (r <= self.hi)
        return self.a * self.g.slope(self._tau(t)) / self.sigma * inside

    def breaks(self) -> np.ndarray:
        return self.g.start + (self.g.breaks() - self.g.start) * self.sigma


def integral(oracle, a: float, b: float, channels=range(N)) -> np.ndarray:
    """int_a^b of the oracle's value per channel (adaptive quadrature, split at the breaks)."""
    pts = [p for p in oracle.breaks() if a < p < b]
    return np.array([si.quad(lambda x, c=c: oracle.value(x)[c], a, b, points=pts or None,
                             epsabs=1e-15, epsrel=1e-15, limit=200)[0] for c in channels])


def names(part: str) -> list[str]:
    return [f"{part}[{c}]" for c in range(1, N + 1)]


def step_all(d, run_fmu, q, qd, h, t0=0.0, parts=PARTS) -> dict[str, np.ndarray]:
    inputs = {**{f"q[{c + 1}]": q[:, c] for c in range(N)},
              **{f"qd[{c + 1}]": qd[:, c] for c in range(N)}}
    out = run_fmu(d, inputs, [n for p in parts for n in names(p)], h, len(q), t0=t0)
    return {p: out[:, N * i:N * (i + 1)] for i, p in enumerate(parts)}


def motion(steps: int, h: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A recorded joint history: smooth q plus an independent noisy velocity signal."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[:, None] * h
    q = PEAKS * (0.5 + 0.4 * np.sin(2 * np.pi * np.array([0.11, 0.17, 0.13]) * t + 0.3))
    return q, 0.2 * rng.standard_normal((steps, N))


REACH = {"intention": 2, "reach_rest[1]": 0.05, "reach_duration_s": 2.5, "reach_pause_s": 0.7,
         "reach_repeats": 3, "reach_start_s": 1.3}


def reach_oracle() -> ReachOracle:
    return ReachOracle([0.05, 0.0, 0.0], PEAKS, T=2.5, pause=0.7, start=1.3, repeats=3)


@pytest.mark.parametrize("h", [0.0125, 0.0137], ids=["on_the_breaks", "odd_step"])
def test_reach_value_derivative_and_antiderivative(human3, open_fmu, run_fmu, h):
    """r1, r1d against the oracle at every step; the antiderivative through e_int, which with
    q = qd = 0 is -int_0^t r1: against adaptive quadrature. 1e-12 over 13 s: three reaches
    with pauses, rest before and after."""
    d = open_fmu(human3)
    d.setup(REACH)
    steps = int(round(13.0 / h))
    z = np.zeros((steps, N))
    out = step_all(d, run_fmu, z, z, h)
    oracle = reach_oracle()
    t1 = (np.arange(steps) + 1) * h
    np.testing.assert_allclose(out["r1"], [oracle.value(x) for x in t1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["r1d"], [oracle.slope(x) for x in t1], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out["r_target"], out["r1"])  # healthy: the same numbers
    area = np.cumsum([integral(oracle, x - h, x) for x in t1], axis=0)
    np.testing.assert_allclose(out["e_int"], -area, rtol=0, atol=1e-12)
    # the task itself: every reach gets to the peak, the profile is flat at both ends
    assert np.max(out["r1"], axis=0) == pytest.approx(PEAKS, abs=1e-4 if h > 0.013 else 1e-15)
    assert np.array_equal(out["r1"][t1 > 1.3 + 3 * 3.2], np.tile([0.05, 0, 0], (np.sum(
        t1 > 1.3 + 3 * 3.2), 1)))
    for edge in (1.3, 1.3 + 2.5, 1.3 + 3.2):  # start, end of the reach, start of the next
        near = np.abs(t1 - edge) < 0.04
        assert np.max(np.abs(out["r1d"][near])) < 60 * 0.04**2 * np.max(PEAKS) / 1.25**3


def test_reach_defaults_are_paper_b(signal_fmu, open_fmu):
    """Rest 0, peaks 25, 50, 100 deg at T/2 = 3 s, back at rest at T = 6 s, forever."""
    d = open_fmu(signal_fmu("human", "2.0", n=N))
    d.setup({"intention": 2})
    t = 0.0
    for t1, expected in [(3.0, PEAKS), (6.0, np.zeros(N)), (9.0, PEAKS), (601.5, PEAKS / 2)]:
        d.step(t, t1 - t)
        t = t1
        np.testing.assert_allclose(d.get(names("r1")), expected, rtol=0, atol=1e-13)


def test_table_intention_with_three_channels(human3, open_fmu, run_fmu, tmp_path):
    """The CSV intention for n = 3: r1 as numpy.interp; impaired, the scale works about the
    table's first row; the shipped example table has three columns."""
    t_tab = np.array([0.0, 0.7, 1.5, 2.2, 3.0])
    v_tab = np.array([[0.1, 0.2, 0.3], [0.3, 0.4, 1.0], [0.2, 0.9, 1.7], [0.0, 0.5, 0.9],
                      [0.1, 0.2, 0.3]])
    path = tmp_path / "reach.csv"
    path.write_text("t,j1,j2,j4\n" + "\n".join(",".join(f"{x:.17g}" for x in (t, *v))
                                                for t, v in zip(t_tab, v_tab)) + "\n")
    d = open_fmu(human3)
    d.setup({"intention": 1, "table_file": str(path), "impaired": True,
             "impaired_scale[2]": 0.5})
    h = 0.0071
    z = np.zeros((500, N))
    out = step_all(d, run_fmu, z, z, h, parts=("r1", "r_target"))
    t1 = (np.arange(500) + 1) * h
    r1 = np.column_stack([np.interp(t1, t_tab, v_tab[:, c]) for c in range(N)])
    np.testing.assert_allclose(out["r1"], r1, rtol=0, atol=1e-14)
    centre = v_tab[0]
    np.testing.assert_allclose(out["r_target"], centre + [1, 0.5, 1] * (r1 - centre), rtol=0,
                               atol=1e-14)
    e = open_fmu(human3, name="example")
    e.setup({"intention": 1, "table_file": "intention_example.csv"})
    e.step(0.0, 5.0)  # the example reaches 0.4 (1 - 0.2 (i - 1)) rad at 5 s
    np.testing.assert_allclose(e.get(names("r1")), [0.4, 0.32, 0.24], rtol=0, atol=1e-9)


@pytest.mark.parametrize("tau_max", [50.0, 0.8], ids=["free", "saturated"])
def test_impedance_torque_on_a_recorded_history(human3, open_fmu, run_fmu, tau_max):
    """tau = clip(-(K_i (q + h qd - r1) + D_i (qd - r1d)), tau_max) at t + h, per channel."""
    K, D = np.array([30.0, 20.0, 12.0]), np.array([1.5, 0.8, 0.4])
    p = {**REACH, "law": 1, "tau_max_nm": tau_max,
         **{f"stiffness_nm_per_rad[{c + 1}]": K[c] for c in range(N)},
         **{f"damping_nms_per_rad[{c + 1}]": D[c] for c in range(N)}}
    h = 4e-3
    q, qd = motion(3000, h)
    d = open_fmu(human3)
    d.setup(p)
    out = step_all(d, run_fmu, q, qd, h)
    oracle = reach_oracle()
    t1 = (np.arange(len(q)) + 1) * h
    r = np.array([oracle.value(x) for x in t1])
    rd = np.array([oracle.slope(x) for x in t1])
    tau = np.clip(-(K * (q + h * qd - r) + D * (qd - rd)), -tau_max, tau_max)
    np.testing.assert_allclose(out["tau"], tau, rtol=0, atol=1e-12)
    if tau_max < 1:
        assert np.mean(np.abs(out["tau"]) == tau_max) > 0.1


IMPAIRED = {"impaired": True, "impaired_scale[1]": 0.6, "impaired_scale[3]": 0.8,
            "impaired_offset[1]": 0.05, "impaired_offset[2]": -0.1,
            "impaired_time_stretch": 1.3, "impaired_damping_nms_per_rad[2]": 0.7,
            "range_lo[3]": 0.1, "range_hi[3]": 1.2, "range_stiffness_nm_per_rad": 25.0}


def impaired_target() -> Deviated:
    """The target of IMPAIRED on the reach of REACH."""
    return Deviated(reach_oracle(), [0.6, 1.0, 0.8], [0.05, -0.1, 0.0], 1.3,
                    [-2 * np.pi, -2 * np.pi, 0.1], [2 * np.pi, 2 * np.pi, 1.2])


def test_impaired_target_deviates_from_the_healthy_intention(human3, open_fmu, run_fmu):
    h = 4e-3
    p = {**REACH, **IMPAIRED, "law": 1, "stiffness_nm_per_rad[3]": 15.0, "tau_max_nm": 100.0}
    q, qd = motion(4000, h, seed=1)
    d = open_fmu(human3)
    d.setup(p)
    out = step_all(d, run_fmu, q, qd, h)
    healthy, target = reach_oracle(), impaired_target()
    t1 = (np.arange(len(q)) + 1) * h
    # r1 is the healthy intention, untouched by the impairment
    np.testing.assert_allclose(out["r1"], [healthy.value(x) for x in t1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["r1d"], [healthy.slope(x) for x in t1], rtol=0, atol=1e-12)
    r = np.array([target.value(x) for x in t1])
    rd = np.array([target.slope(x) for x in t1])
    np.testing.assert_allclose(out["r_target"], r, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["r_target_d"], rd, rtol=0, atol=1e-12)
    assert np.max(out["r_target"][:, 2]) == 1.2 and np.min(out["r_target"][:, 2]) == 0.1
    assert np.max(out["r_target"][:, 0]) == pytest.approx(0.05 + 0.05 + 0.6 * (PEAKS[0] - 0.05),
                                                          abs=1e-6)
    # the torque: impedance on the target, extra damping on J2, the range wall on J4
    K, D = np.array([1.0, 1.0, 15.0]), np.full(N, 0.25)
    q1 = q + h * qd
    wall = np.where(q1 > 1.2, q1 - 1.2, np.where(q1 < 0.1, q1 - 0.1, 0.0)) * [0, 0, 1]
    tau = -(K * (q1 - r) + D * (qd - rd)) - np.array([0, 0.7, 0]) * qd - 25.0 * wall
    np.testing.assert_allclose(out["tau"], tau, rtol=0, atol=1e-12)
    assert np.any(wall[:, 2] > 0)
    # the error integral on the unclipped channels integrates the deviated target exactly
    z = np.zeros((1500, N))
    e = open_fmu(human3, name="still")
    e.setup(p)
    e_int = step_all(e, run_fmu, z, z, 0.01, parts=("e_int",))["e_int"]
    t1 = (np.arange(1500) + 1) * 0.01
    area = np.cumsum([integral(target, x - 0.01, x, channels=(0, 1)) for x in t1], axis=0)
    np.testing.assert_allclose(e_int[:, :2], -area, rtol=0, atol=1e-12)


def test_impaired_band_intention_about_its_offset(signal_fmu, open_fmu, run_fmu):
    """Paper A's band intention, impaired: r_target(t) = c + a (r1(t / sigma) - c) + o with c
    the band's offset; r1(t / sigma) from a healthy instance stepped at h / sigma."""
    path = signal_fmu("human", "2.0", n=N)
    band = {"seed": 3, "offset[1]": 0.3, "offset[2]": -0.2, "amplitude[3]": 0.1}
    sick = open_fmu(path, name="impaired")
    sick.setup({**band, "impaired": True, "impaired_scale[1]": 0.5, "impaired_scale[2]": 1.5,
                "impaired_offset[3]": 0.1, "impaired_time_stretch": 2.0})
    well = open_fmu(path, name="healthy")
    well.setup(band)
    z = np.zeros((800, N))
    target = step_all(sick, run_fmu, z, z, 0.01, parts=("r_target", "r_target_d"))
    slow = step_all(well, run_fmu, z, z, 0.005, parts=("r1", "r1d"))
    c, a = np.array([0.3, -0.2, 0.0]), np.array([0.5, 1.5, 1.0])
    np.testing.assert_allclose(target["r_target"], c + a * (slow["r1"] - c) + [0, 0, 0.1],
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(target["r_target_d"], a * slow["r1d"] / 2.0, rtol=0, atol=1e-14)


def test_neutral_impairment_gives_the_healthy_numbers(signal_fmu, open_fmu, run_fmu):
    """impaired with scale 1, offset 0, stretch 1 and an open range: bit for bit healthy."""
    path = signal_fmu("human", "2.0", n=N)
    h = 4e-3
    q, qd = motion(1500, h, seed=2)
    outs = {}
    for impaired in (False, True):
        d = open_fmu(path, name=f"imp{impaired}")
        d.setup({**REACH, "law": 1, "impaired": impaired})
        outs[impaired] = step_all(d, run_fmu, q, qd, h)
    for part in PARTS:
        np.testing.assert_array_equal(outs[True][part], outs[False][part], err_msg=part)


HOLD = {"hold[3]": True, "hold_start_s": 2.003, "hold_end_s": 5.003}


@pytest.mark.parametrize("h,start,end,count,first,last", [
    (4e-3, 2.003, 5.003, 750, 2.004, 5.000),
    (2.0**-8, 2.0, 5.0, 768, 2.0, 5.0 - 2.0**-8),
], ids=["edges_inside_steps", "edges_on_the_grid"])
def test_hold_window_on_the_step_grid(human3, open_fmu, run_fmu, h, start, end, count, first,
                                      last):
    """J4 held over [start, end): the torque after a step follows the hold law iff the step
    ends in the window. Edges inside steps: the first held output is the first after the
    opening, with q_hold predicted at the opening; the last is the last before the close.
    Edges on the grid: held from the output at start on, normal again at end. J1, J2 keep
    the impedance law throughout; J4's e_int stops during the hold."""
    K, D = np.array([30.0, 20.0, 12.0]), np.array([1.5, 0.8, 0.4])
    p = {**REACH, "hold[3]": True, "hold_start_s": start, "hold_end_s": end, "law": 1,
         "tau_max_nm": 100.0, **{f"stiffness_nm_per_rad[{c + 1}]": K[c] for c in range(N)},
         **{f"damping_nms_per_rad[{c + 1}]": D[c] for c in range(N)}}
    steps = int(6.0 / h)
    q, qd = motion(steps, h, seed=3)
    d = open_fmu(human3)
    d.setup(p)
    out = step_all(d, run_fmu, q, qd, h)
    oracle = reach_oracle()
    t = np.arange(steps) * h
    t1 = t + h
    r = np.array([oracle.value(x) for x in t1])
    rd = np.array([oracle.slope(x) for x in t1])
    q1 = q + h * qd
    normal = -(K * (q1 - r) + D * (qd - rd))
    held = (t1 >= start) & (t1 < end)
    k0 = int(np.argmax(held))  # the step from t[k0] to t1[k0] opens the hold
    assert held.sum() == count and t1[held][0] == pytest.approx(first, abs=1e-12)
    assert t1[held][-1] == pytest.approx(last, abs=1e-12) and t[k0] < start <= t1[k0]
    q_hold = q[k0, 2] + (start - t[k0]) * qd[k0, 2]
    expected = normal.copy()
    expected[held, 2] = -200.0 * (q1[held, 2] - q_hold) - 5.0 * qd[held, 2]
    expected = np.clip(expected, -100.0, 100.0)  # the hold saturates as everything else
    np.testing.assert_allclose(out["tau"], expected, rtol=0, atol=1e-12)
    assert 0 < np.sum(np.abs(out["tau"][held, 2]) == 100.0) < 0.9 * held.sum()
    np.testing.assert_allclose(out["q_hold"][held, 2], q_hold, rtol=0, atol=1e-15)
    assert np.all(out["q_hold"][:k0, 2] == 0) and np.all(out["q_hold"][:, :2] == 0)
    # e_int: J4 frozen over the held steps, J1 still integrating
    assert np.all(np.diff(out["e_int"][held, 2]) == 0)
    assert np.all(np.diff(out["e_int"][held, 0]) != 0)
    assert out["e_int"][k0, 2] == out["e_int"][k0 - 1, 2] != out["e_int"][k0 - 2, 2]


def test_hold_from_the_start_time(signal_fmu, open_fmu):
    """A window open at initialization holds q(t0) from the first output on."""
    d = open_fmu(signal_fmu("human", "2.0", n=N))
    d.setup({"hold[2]": True, "hold_start_s": 0.0, "hold_end_s": 1.0, "q[2]": 0.4,
             "qd[2]": 0.1, "law": 1, "tau_max_nm": 50.0}, start=0.5)
    assert d.get(["q_hold[2]"])[0] == 0.4
    assert d.get(["tau[2]"])[0] == pytest.approx(-5.0 * 0.1, abs=1e-15)
    d.set({"q[2]": 0.45, "qd[2]": 0.0})
    d.step(0.5, 0.004)
    assert d.get(["tau[2]"])[0] == pytest.approx(-200.0 * 0.05, abs=1e-12)


def test_hold_holds_a_pushed_joint(signal_fmu, open_fmu):
    """Physics: three 1-DOF joints (inertias J) driven by the wearer alone, stepped at 1 ms
    (semi-implicit Euler). A 3 N.m push on J4 during its hold deflects it by 3 / 200 rad from
    q_hold, the position it had when the hold began; after release J4 tracks its reach
    again; J1 and J2 move exactly as without a hold."""
    J, h, push = np.array([0.3, 0.2, 0.1]), 1e-3, 3.0
    path = signal_fmu("human", "3.0", n=N)
    base = {"intention": 2, "law": 1, "tau_max_nm": 40.0,
            **{f"stiffness_nm_per_rad[{c + 1}]": 40.0 for c in range(N)},
            **{f"damping_nms_per_rad[{c + 1}]": 4.0 for c in range(N)}}
    runs = {}
    for hold in (False, True):
        d = open_fmu(path, name=f"hold{hold}")
        d.setup({**base, **({"hold[3]": True, "hold_start_s": 2.0, "hold_end_s": 5.0}
                            if hold else {})})
        q, qd = np.zeros(N), np.zeros(N)
        rec = np.empty((7000, 2 * N + 1))
        for k in range(7000):
            t = k * h
            d.set({**dict(zip(names("q"), q)), **dict(zip(names("qd"), qd))})
            d.step(t, h)
            tau = d.get(names("tau"))
            ext = np.array([0.0, 0.0, push if 3.0 <= t < 5.0 else 0.0])
            qd = qd + h * (tau + ext) / J
            q = q + h * qd
            rec[k] = [*q, *d.get(names("r1")), d.get(["q_hold[3]"])[0]]
        runs[hold] = rec
    held, free = runs[True], runs[False]
    t1 = (np.arange(7000) + 1) * h
    np.testing.assert_array_equal(held[:, :2], free[:, :2])
    q_hold = held[2500, 6]
    assert q_hold == pytest.approx(free[1998, 2], abs=2e-3)  # where J4 was at 2 s
    steady = (t1 > 4.0) & (t1 < 5.0)
    np.testing.assert_allclose(held[steady, 2] - q_hold, push / 200.0, rtol=0.01)
    before_push = (t1 > 2.6) & (t1 < 3.0)
    assert np.max(np.abs(held[before_push, 2] - q_hold)) < 1e-3
    assert np.ptp(held[steady, 2]) < 1e-4
    # during the hold the intention went on: J4 is far from r1, then tracks it again
    assert np.max(np.abs(held[steady, 2] - held[steady, 5])) > 0.3
    after = (t1 > 6.0) & (t1 < 7.0)
    np.testing.assert_allclose(held[after, 2], free[after, 2], rtol=0, atol=1e-3)


@pytest.mark.parametrize("params,expected", [
    ({"hold_start_s": 3.0, "hold_end_s": 2.0},
     "parameter hold_end_s = 2 s must not be below hold_start_s = 3 s"),
    ({"reach_duration_s": 0.0},
     "parameter reach_duration_s = 0 s is out of range: it must be > 0"),
    ({"reach_duration_s": -6.0}, "parameter reach_duration_s = -6 s is out of range"),
    ({"impaired_scale[2]": -0.5},
     "parameter impaired_scale[2] = -0.5 is out of range: it must be >= 0"),
    ({"impaired_time_stretch": 0.0}, "parameter impaired_time_stretch = 0 is out of range"),
    ({"reach_pause_s": -1.0}, "parameter reach_pause_s = -1 s is out of range"),
    ({"reach_repeats": -2}, "parameter reach_repeats = -2 is out of range"),
    ({"stiffness_nm_per_rad[3]": -1.0}, "parameter stiffness_nm_per_rad[3] = -1 N.m/rad"),
    ({"hold_stiffness_nm_per_rad": math.nan}, "parameter hold_stiffness_nm_per_rad = nan"),
    ({"intention": 3}, "parameter intention = 3 is out of range: it must be >= 0 and <= 2"),
    ({"n": 2}, "built for n = 3 channels"),
])
def test_bad_parameter_is_named(human3, open_fmu, params, expected):
    d = open_fmu(human3)
    with pytest.raises(FMICallException):
        d.setup(params)
    assert expected in d.log_text()


@pytest.mark.parametrize("params", [
    {"reach_start_s": -1e300}, {"reach_start_s": 1e300}, {"reach_duration_s": 1e300},
    {"reach_duration_s": 1e-300}, {"reach_pause_s": 1e300}, {"reach_repeats": 2**31 - 1},
    {"impaired": True, "impaired_time_stretch": 1e300},
    {"impaired": True, "impaired_time_stretch": 1e-300},
    {"impaired": True, "impaired_scale[1]": 1e300},
    {"hold[1]": True, "hold_start_s": -1e300, "hold_end_s": 1e300},
], ids=str)
def test_extreme_reach_values_stay_finite(signal_fmu, open_fmu, run_fmu, params):
    """Far times and durations: the repetition is found with fmod, never a runaway phase."""
    d = open_fmu(signal_fmu("human", "2.0", n=N))
    d.setup({"intention": 2, **params})
    q, qd = motion(25, 4e-3)
    out = step_all(d, run_fmu, q, qd, 4e-3)
    assert all(np.all(np.isfinite(v)) for v in out.values())
    assert np.all(np.abs(out["tau"]) <= 10.0)


EVERYTHING = {**REACH, **IMPAIRED, **HOLD, "law": 1, "seed": 4}


def test_fmi2_and_fmi3_builds_are_bit_identical(signal_fmu, open_fmu, run_fmu):
    h = 4e-3
    q, qd = motion(2500, h, seed=5)
    got = {}
    for version in ("2.0", "3.0"):
        d = open_fmu(signal_fmu("human", version, n=N), name=f"v{version}")
        d.setup(EVERYTHING)
        got[version] = step_all(d, run_fmu, q, qd, h)
    for part in PARTS:
        np.testing.assert_array_equal(got["2.0"][part], got["3.0"][part], err_msg=part)
        assert np.all(np.isfinite(got["2.0"][part]))
    assert np.ptp(got["2.0"]["q_hold"][:, 2]) > 0 and np.ptp(got["2.0"]["tau"]) > 1


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_simulate_fmu_with_input_tables(signal_fmu, open_fmu, run_fmu, version):
    """fmpy's own simulation loop with q, qd from an input table gives what stepping the FMU
    gives, and the torque of the oracle (impedance on the deviated target, hold on J4)."""
    path = signal_fmu("human", version, n=N)
    h, stop = 4e-3, 6.0
    steps = int(round(stop / h))
    # a piecewise-linear motion sampled on the step grid: fmpy's interpolation of it at the
    # communication points returns the samples (up to an ulp)
    q, qd = motion(steps + 1, h, seed=6)
    table = np.array(list(zip(np.arange(steps + 1) * h, *q.T, *qd.T)),
                     dtype=[("time", float)] + [(n, float) for n in names("q") + names("qd")])
    outputs = [n for p in ("tau", "r1", "r_target") for n in names(p)]
    res = fmpy.simulate_fmu(str(path), start_time=0.0, stop_time=stop, step_size=h,
                            output_interval=h, start_values=EVERYTHING, input=table,
                            output=outputs)
    d = open_fmu(path)
    d.setup(EVERYTHING)
    mine = step_all(d, run_fmu, q[:steps], qd[:steps], h, parts=("tau", "r1", "r_target"))
    for name in outputs:
        part, c = name.split("[")[0], int(name[-2]) - 1
        np.testing.assert_allclose(np.asarray(res[name])[1:], mine[part][:, c], rtol=0,
                                   atol=1e-9)
    # the oracle: impedance (defaults K = 1, D = 0.25) on the deviated target, J2's extra
    # damping, J4's range wall, and on J4 over the window the hold law instead of all that
    target = impaired_target()
    q, qd = q[:steps], qd[:steps]
    t1 = (np.arange(steps) + 1) * h
    r = np.array([target.value(x) for x in t1])
    rd = np.array([target.slope(x) for x in t1])
    q1 = q + h * qd
    wall = np.where(q1 > 1.2, q1 - 1.2, np.where(q1 < 0.1, q1 - 0.1, 0.0)) * [0, 0, 1]
    tau = -(q1 - r + 0.25 * (qd - rd)) - np.array([0, 0.7, 0]) * qd - 25.0 * wall
    held = (t1 >= 2.003) & (t1 < 5.003)
    k0 = int(np.argmax(held))
    q_hold = q[k0, 2] + (2.003 - k0 * h) * qd[k0, 2]
    tau[held, 2] = -200.0 * (q1[held, 2] - q_hold) - 5.0 * qd[held, 2]
    tau = np.clip(tau, -10.0, 10.0)
    np.testing.assert_allclose(mine["tau"], tau, rtol=0, atol=1e-12)
    assert np.any(wall[held, 2] > 0) and np.ptp(tau[:, 2]) > 1


class ArmMotion(Block):
    """q, qd of three joints as closed-form sines (the test's stand-in for the arm)."""

    class Params(BlockParams):
        amplitude_rad: float = 0.3

    period_s = 0.001

    @classmethod
    def ports(cls, p):
        return [Output("q", N, "rad"), Output("qd", N, "rad/s")]

    def setup(self) -> None:
        self.q, self.qd = self.outputs["q"], self.outputs["qd"]

    def step(self, t: float) -> None:
        self.q.v[:], self.qd.v[:] = arm_motion(t, self.p.amplitude_rad)


def arm_motion(t: float, amplitude: float) -> tuple[np.ndarray, np.ndarray]:
    w = 2 * np.pi * np.array([0.2, 0.3, 0.25])
    return amplitude * np.sin(w * t) + PEAKS / 2, amplitude * w * np.cos(w * t)


def test_in_the_master(tmp_path: Path):
    """A tiny scenario: the 3-joint wearer at 250 Hz (reach task, impedance, hold of J4)
    feeling a moving arm. Row k + 1 holds what the human output after its step from t_k with
    the arm's q(t_k), held for 4 ticks; checked against the oracle."""
    K = [30.0, 20.0, 12.0]
    result = exocosim.simulate({
        "name": "human_arm", "duration": 4.0, "step": 0.001, "components": {
            "arm": {"block": f"{__file__}:ArmMotion"},
            "human": {"fmu": "human", "period": 0.004, "parameters": {
                "n": N, "intention": 2, "law": 1, "stiffness_nm_per_rad": K,
                "damping_nms_per_rad": [1.0, 1.0, 1.0], "tau_max_nm": 100.0,
                "hold": [False, False, True], "hold_start_s": "2.001 s", "hold_end_s": "3.501 s"}}},
        "connections": ["arm.q -> human.q", "arm.qd -> human.qd"],
        "record": ["arm.q", "human.tau", "human.r1"]}, progress=False)
    sig = result.signals
    assert result.complete
    tau = sig[names("human.tau")].to_numpy()
    oracle = ReachOracle(np.zeros(N), PEAKS)
    expected = np.empty((4000, N))
    q_hold = None
    for j in range(1000):  # human steps from t_j = 4 ms j
        t, t1 = 0.004 * j, 0.004 * (j + 1)
        q, qd = arm_motion(t, 0.3)
        q1 = q + 0.004 * qd
        e = -(np.array(K) * (q1 - oracle.value(t1)) + (qd - oracle.slope(t1)))
        if 2.001 <= t1 < 3.501:
            q_hold = q[2] + (2.001 - t) * qd[2] if q_hold is None else q_hold
            e[2] = -200.0 * (q1[2] - q_hold) - 5.0 * qd[2]
        expected[4 * j:4 * j + 4] = e
    np.testing.assert_allclose(tau[1:], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sig[names("human.r1")].to_numpy()[4::4],
                               [oracle.value(0.004 * (j + 1)) for j in range(1000)], atol=1e-12,
                               rtol=0)
