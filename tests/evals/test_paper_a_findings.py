"""Paper A's findings, held two-sided on shortened runs of its scenarios (scenarios/paper_a/).

Each test runs real scenarios end to end (Exudyn plant FMU, C FMUs, Python blocks) and checks
the claim the paper's text makes (quoted in each test), on both sides where the claim has two:
a deviation that is claimed must appear *and* stay bounded, an improvement must be there *and*
not be bought with something the paper does not report (saturation, divergence, worse
tracking). Where a claim did not reproduce, the cause was fixed (issue 15; README, "Where the
simulation departs"), not the threshold. Runs are cached per module: each scenario runs once.
The numbers are printed (``pytest -s``) for the notes.
"""

from __future__ import annotations

import logging
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, group_delay

import exocosim
from cosim import metrics

S = Path(__file__).resolve().parents[2] / "scenarios" / "paper_a"
pytestmark = pytest.mark.slow
DT = 1e-3
#: the range of motion (plant/contracts/wrist.yaml; RUD, FE) and the soft-stop margin past it
ROM = np.array([[-30.0, 20.0], [-70.0, 80.0]]) * np.pi / 180
STOP_MARGIN_RAD = 0.1
#: Figs. 6-7 shortened: the update stops at 15 s of 30 s
STOP_S, SHORT = 15.0, "duration=30s"
STOP_EVENT = f"events=[{{at: {STOP_S} s, set: {{planner.update: false}}}}]"
#: the paper's planner after the stop: the frozen SVR everywhere (no fallback), r2 still kept
#: in the range of motion (unbounded, it reached 6 rad in RUD and the run diverged: issue 16)
PAPER = "planner.kernel_floor=0"
#: the default scenarios, shortened (name -> overrides)
RUNS = {
    "fig3_impedance": ("duration=20s",), "fig3_svr": ("duration=20s",),
    "fig5_pd": ("duration=120s",), "fig5_pid": ("duration=120s",),
    "fig6_m25": (SHORT, STOP_EVENT), "fig6_m50": (SHORT, STOP_EVENT),
    "fig6_m100": (SHORT, STOP_EVENT), "fig7_online": (SHORT,),
    "fig8_disturbed": ("duration=15s",), "fig9_bmflc": ("duration=15s",),
    "fig10_iir5": ("duration=15s",),
}


@cache
def run(name: str, *extra: str):
    logging.getLogger("cosim").setLevel(logging.ERROR)
    res = exocosim.simulate(S / f"{name}.yaml", [*RUNS[name], *extra], progress=False)
    assert res.complete, res.error
    return res.signals


def window(df, start, stop=None):
    sel = df.index >= start
    if stop is not None:
        sel &= df.index < stop
    return df[sel]


def col(df, a, i):
    return df[f"{a}[{i}]"].to_numpy()


def rmse(df, a, b):
    return np.array([metrics.rmse(col(df, a, i), col(df, b, i)) for i in (1, 2)])


def rms(df, a):
    return np.array([metrics.rms(col(df, a, i)) for i in (1, 2)])


def lag(df, a, b):
    return np.array([metrics.lag(col(df, a, i), col(df, b, i), DT) for i in (1, 2)])


def offset(df, a, b):
    return np.abs([np.mean(col(df, a, i) - col(df, b, i)) for i in (1, 2)])


def band_db(df, a, band=(3.0, 6.0)):
    return np.array([metrics.band_power_db(col(df, a, i), DT, band) for i in (1, 2)])


# -- Figs. 3-4: no disturbance ---------------------------------------------------------------
def test_fig3_svr_closely_approximates_r1_where_impedance_only_deviates():
    """"While the impedance term can prevent the planned reference r2 from drifting away from
    q, r2 noticeably deviates from r1 ... When the SVR model is activated, r2 can closely
    approximate the synthetic movement intention r1"."""
    imp = window(run("fig3_impedance"), 5.0)
    svr = window(run("fig3_svr"), 5.0)
    e_imp, e_svr = rmse(imp, "planner.r", "human.r1"), rmse(svr, "planner.r", "human.r1")
    amp = np.std(np.vstack([col(svr, "human.r1", i) for i in (1, 2)]), axis=1)
    print(f"RMSE(r2 - r1): impedance only {e_imp}, SVR {e_svr}; r1 std {amp}")
    assert np.all(e_svr < 0.5 * e_imp)                 # SVR better ...
    assert np.all(e_svr < 0.1 * amp)                   # ... and close: within 10 % of r1's size
    assert np.all(e_imp > 0.1 * amp)                   # impedance only: "noticeably deviates"
    assert np.all(rmse(imp, "planner.r", "plant.q") < e_imp)   # and r2 stays near q


def test_fig4_r2_is_not_a_delayed_copy_of_q():
    """"It is important to show that r2 is not a random walk result, i.e., r2 being simply a
    delayed version of q ... the trajectory of r2 is ahead of q". Here r2 and q coincide to
    a fraction of a milliradian (the exoskeleton tracks r2 closely): r2 is not behind q by
    even one planner period (the 250 Hz planner's zero-order hold, read at 1 kHz, lags its
    source by about half a period: measured 2.0 and 2.1 ms), and it follows r1 far better than
    q delayed by 20 ms would. (It is not measurably ahead of q either; README.)"""
    svr = window(run("fig3_svr"), 5.0)
    behind = lag(svr, "planner.r", "plant.q")
    e_r2 = rmse(svr, "planner.r", "human.r1")
    delayed = [metrics.rmse(col(svr, "plant.q", i)[:-20], col(svr, "human.r1", i)[20:])
               for i in (1, 2)]                       # q delayed by 20 ms, against r1
    print(f"lag of r2 behind q {behind} s; RMSE(r2 - r1) {e_r2}, RMSE(q - r1) "
          f"{rmse(svr, 'plant.q', 'human.r1')}, q delayed 20 ms {delayed}")
    assert np.all(np.abs(behind) < 4e-3)               # not delayed by one planner period
    assert np.all(e_r2 < 0.5 * np.array(delayed))      # unlike a delayed copy of q


# -- Fig. 5: the wearer's PD and PID ---------------------------------------------------------
def test_fig5_pd_leaves_an_offset_that_the_pid_eliminates():
    """"a PD controller u1 cannot compensate ... which results in steady-state tracking errors
    ... r2 significantly deviated from r1 ... with u1 designed as a PID controller, the
    steady-state deviation of r2 from r1 is eliminated". The PID's integral has a time constant
    of about (c_P + K) / c_I ~ 20 s (Eq. (7), (49c): c_I = 0.0625 N.m/(rad.s) on the integral
    of the position error, Eq. (8)), so the steady state is read over 80-120 s."""
    pd_ = window(run("fig5_pd"), 80.0)
    pid = window(run("fig5_pid"), 80.0)
    early = window(run("fig5_pid"), 15.0, 30.0)
    off_pd, off_pid = offset(pd_, "planner.r", "human.r1"), offset(pid, "planner.r", "human.r1")
    print(f"mean |r2 - r1| 80-120 s: PD {off_pd}, PID {off_pid}; PID 15-30 s "
          f"{offset(early, 'planner.r', 'human.r1')}")
    # FE carries gravity and the 30 % stiffness error of the known model: the PD's offset
    assert off_pd[1] > 0.01
    assert off_pid[1] < 0.1 * off_pd[1] and off_pid[1] < 0.003      # eliminated
    assert np.all(off_pid < 0.003)                                   # RUD too


@pytest.mark.parametrize("mode", ["impedance", "svr"])
def test_fig5_delta_is_the_wearers_torque_per_inertia(mode):
    """M2 = M0 (the controller cancels all of the known dynamics, share 1): by Eq. (16b), (18)
    the exoskeleton's subsystem is the whole wrist, lambda = u1 and Eq. (24)-(25) give
    delta = M0^-1 (u1 + v), the wearer's torque as an acceleration. With the exact known model,
    no adaptation (v = 0) and the impedance planner, delta of controller step k (output at
    k + 1) equals M(q_k)^-1 u1_k to 2 %. With the SVR term the identity is lost to the
    sampling: the planner's gamma then oscillates near 24 Hz (98 % of its power above 10 Hz,
    u1 follows), which delta's 4 ms differences of Eq. (26) do not resolve - a departure the
    README records (the SVR closes a delayed acceleration loop: gamma_j is fitted to
    q_ddot_(j-1))."""
    from scipy.signal import welch

    from plant.wrist import WristModel

    logging.getLogger("cosim").setLevel(logging.ERROR)
    res = exocosim.simulate(S / "fig5_pid.yaml", [
        "duration=12s", "controller.model_params={}", "controller.adapt=false",
        f"planner.mode={mode}", "record=[plant.q, human.tau, controller.delta, planner.rdd]"],
        progress=False)
    assert res.complete, res.error
    df = res.signals                                  # row k + 1 holds the values of tick k
    model = WristModel()
    k = np.arange(4001, len(df) - 8, 4)                # controller samples from 4 s on
    q = np.column_stack([col(df, "plant.q", i) for i in (1, 2)])
    u1 = np.column_stack([col(df, "human.tau", i) for i in (1, 2)])
    delta = np.column_stack([col(df, "controller.delta", i) for i in (1, 2)])
    pred = np.array([np.linalg.solve(model.M(q[j]), u1[j]) for j in k])
    err = np.sqrt(np.mean((delta[k + 4] - pred) ** 2, axis=0) / np.mean(pred ** 2, axis=0))
    g = col(df, "planner.rdd", 1)[4000:]
    f, P = welch(g - g.mean(), fs=1000.0, nperseg=2048)
    high = P[f > 10.0].sum() / P.sum()
    print(f"{mode}: relative RMS of delta - M^-1 u1 {err}; gamma's power above 10 Hz {high:.3f}"
          f" (peak {f[np.argmax(P)]:.1f} Hz)")
    if mode == "impedance":
        assert np.all(err < 0.03) and high < 0.01
    else:
        assert np.all(err > 0.3) and high > 0.9


# -- Figs. 6-7: stopping the update ----------------------------------------------------------
def test_fig6_similar_for_m_25_50_100_before_the_stop():
    """"The results in Fig. 6 show similar performances from these three cases before
    t = 40 s, where all r2 trajectories accurately approximate r1"."""
    e = {m: rmse(window(run(f"fig6_m{m}"), 5.0, STOP_S), "planner.r", "human.r1")
         for m in (25, 50, 100)}
    print(f"RMSE(r2 - r1) before the stop: {e}")
    stack = np.array(list(e.values()))
    assert np.all(stack < 0.06)                                     # all accurate
    assert np.all(stack.max(axis=0) < 2.0 * stack.min(axis=0))      # and similar


@pytest.mark.parametrize("m", [25, 50, 100])
def test_fig6_7_after_the_stop_r2_deviates_delta_rises_and_both_stay_bounded(m):
    """"all r2 trajectories start to deviate from r1 after Theta and b stop updating ... The
    corresponding estimated interaction loads delta also significantly rise" - the paper's
    planner (the frozen SVR everywhere). What stays bounded: r2 is kept in the joint's range,
    so q stays within its soft stops (the tight bound on RMSE(r2 - r1) is the default
    planner's, next test: the paper's frozen SVR swings r2 across the range)."""
    stop = run(f"fig6_m{m}", PAPER)
    online = window(run("fig7_online"), STOP_S + 1.0)
    before, after = window(stop, 5.0, STOP_S), window(stop, STOP_S + 1.0)
    e_before, e_after = (rmse(w, "planner.r", "human.r1") for w in (before, after))
    d_before, d_after, d_online = (rms(w, "controller.delta") for w in (before, after, online))
    print(f"m = {m}, paper: RMSE(r2 - r1) before {e_before} after {e_after}; RMS delta before "
          f"{d_before} after {d_after} online {d_online}")
    assert np.all(e_after > 1.5 * e_before)                        # deviates
    assert np.all(d_after > 2.0 * d_online) and np.all(d_after > 2.0 * d_before)
    assert np.all(np.isfinite(d_after))
    p = stop[[c for c in stop.columns if c.startswith("controller.p_hat")]].to_numpy()
    known = p[0] != 0.0
    ratio = p[:, known] / p[0, known]                 # the projection holds them (issue 15:
    assert np.all((ratio >= 0.25 - 1e-12) & (ratio <= 4.0 + 1e-12))   # K_rud went 2 -> 282)
    for i in (1, 2):
        r2, q = col(after, "planner.r", i), col(after, "plant.q", i)
        lo, hi = ROM[i - 1]
        assert lo - 1e-12 <= r2.min() and r2.max() <= hi + 1e-12
        assert lo - STOP_MARGIN_RAD <= q.min() and q.max() <= hi + STOP_MARGIN_RAD


@pytest.mark.parametrize("m", [25, 50, 100])
def test_fig6_default_fallback_keeps_following_the_wearer_after_the_stop(m):
    """The default planner after the stop (issue 15): far from the frozen window the SVR term
    fades out for a critically damped follower of q, so r2 stays near r1 (within 0.1 rad),
    q in its range, nothing saturates, and the fallback is what acts."""
    after = window(run(f"fig6_m{m}"), STOP_S + 1.0)
    e = rmse(after, "planner.r", "human.r1")
    fb = float(np.mean(after["planner.fallback"]))
    cmd = np.abs(np.column_stack([col(after, "controller.tau_cmd", i) for i in (1, 2)]))
    print(f"m = {m}, default: RMSE(r2 - r1) after the stop {e}, mean fallback weight {fb:.3f}, "
          f"peak command {cmd.max(axis=0)}")
    assert np.all(e < 0.1) and fb > 0.5 and cmd.max() < 1.0
    for i in (1, 2):
        q = col(after, "plant.q", i)
        assert ROM[i - 1][0] <= q.min() and q.max() <= ROM[i - 1][1]


# -- Figs. 8-10: disturbances, filters, BMFLC ------------------------------------------------
def _lag_reads_a_delay() -> bool:
    """Whether metrics.lag reads a 0.16 s delay of a 0.2-0.4 Hz signal on a 10 s window within
    10 % (the estimator before issue 16's fix read such delays low by up to half)."""
    t = np.arange(0, 10.5, DT)
    x = np.sin(2 * np.pi * 0.23 * t) + 0.7 * np.sin(2 * np.pi * 0.37 * t + 1.0)
    d = 160
    return abs(metrics.lag(x[:-d], x[d:], DT) - d * DT) < 0.1 * d * DT   # x[:-d] lags


@pytest.mark.xfail(not _lag_reads_a_delay(), strict=False,
                   reason="needs the unbiased lag estimator of issue 16 (cosim/metrics.py on "
                          "h-tests); measured with it: filter lag 0.141, 0.159 s")
def test_fig8_the_iir_filter_delays_q_bar_and_r2():
    """"We also observe a significant delay of q and r2 from r1, which is mainly caused by the
    IIR filter ... the trajectories of planned reference r2 based on the low-pass filtered
    states are much smoother compared to those of q"."""
    f8 = window(run("fig8_disturbed"), 5.0)
    f7 = window(run("fig7_online"), 5.0, 15.0)
    b, a = butter(3, 2.0, fs=1000.0)
    gd = group_delay((b, a), w=[0.3], fs=1000.0)[1][0] * DT         # at r1's 0.2-0.4 Hz
    filt = lag(f8, "lowpass.y", "ekf.q_hat")
    r8, r7 = lag(f8, "planner.r", "human.r1"), lag(f7, "planner.r", "human.r1")
    hf_r, hf_q = band_db(f8, "planner.r", (3.0, 30.0)), band_db(f8, "plant.q", (3.0, 30.0))
    print(f"IIR-3 group delay {gd:.3f} s; lag q_bar behind q_hat {filt}; r2 behind r1: "
          f"Fig. 8 {r8}, no filter {r7}; 3-30 Hz power r2 {hf_r} dB, q {hf_q} dB")
    assert np.all(np.abs(filt - gd) < 0.3 * gd)                     # the filter's delay
    assert np.all(r8 - r7 > 0.5 * gd)                               # "mainly caused by"
    assert np.all(hf_r < hf_q - 10.0)                               # r2 much smoother


def test_fig9_bmflc_reduces_the_tremor_without_hurting_tracking_or_saturating():
    """"the oscillation amplitude in the trajectories of q are significantly reduced. The
    motion planning of r2, however, remains deviated from r1 due to the delay"."""
    no, yes = window(run("fig8_disturbed"), 5.0), window(run("fig9_bmflc"), 5.0)
    p_no, p_yes = band_db(no, "plant.q"), band_db(yes, "plant.q")
    t_no, t_yes = rmse(no, "plant.q", "human.r1"), rmse(yes, "plant.q", "human.r1")
    r_no, r_yes = rmse(no, "planner.r", "human.r1"), rmse(yes, "planner.r", "human.r1")
    print(f"3-6 Hz power of q: without BMFLC {p_no} dB, with {p_yes} dB; RMSE(q - r1) "
          f"{t_no} -> {t_yes}; RMSE(r2 - r1) {r_no} -> {r_yes}")
    assert np.all(p_yes < p_no - 5.0)                               # significantly reduced
    assert np.all(t_yes < 1.02 * t_no)                              # tracking not worse
    assert np.all(np.abs(r_yes - r_no) < 0.2 * r_no)                # r2 still deviates
    cmd = np.abs(np.column_stack([col(yes, "controller.tau_cmd", i) for i in (1, 2)]))
    assert cmd.max() < 1.0                                          # not held by the limit


def test_fig10_iir5_is_both_later_and_less_accurate():
    """"the delay and inaccuracy of motion planning become more severe with the increase of
    filter order"."""
    iir3, iir5 = window(run("fig9_bmflc"), 5.0), window(run("fig10_iir5"), 5.0)
    l3, l5 = lag(iir3, "lowpass.y", "ekf.q_hat"), lag(iir5, "lowpass.y", "ekf.q_hat")
    r3, r5 = lag(iir3, "planner.r", "human.r1"), lag(iir5, "planner.r", "human.r1")
    e3, e5 = rmse(iir3, "planner.r", "human.r1"), rmse(iir5, "planner.r", "human.r1")
    print(f"lag q_bar: IIR-3 {l3}, IIR-5 {l5}; r2 behind r1 {r3}, {r5}; RMSE(r2 - r1) {e3}, "
          f"{e5}")
    assert np.all(l5 > l3)
    assert np.all(r5 > r3 + 0.02)                                    # later ...
    assert np.all(e5 > 1.1 * e3)                                     # ... and less accurate


# -- what every default scenario must not hide -----------------------------------------------
@pytest.mark.parametrize("name", list(RUNS))
def test_no_result_is_held_by_saturation_or_drifting_estimates(name):
    """Saturation made visible (issue 15): no default scenario clips the actuator command more
    than 1 % of the time; the adapted estimates stay finite and within a factor 2 of the known
    values (the projection bound is 4), the planner's bounds act rarely while it learns."""
    df = run(name)
    cmd = np.column_stack([col(df, "controller.tau_cmd", i) for i in (1, 2)])
    clipped = [metrics.clip_fraction(cmd[:, i], 1.0) for i in (0, 1)]
    p = df[[c for c in df.columns if c.startswith("controller.p_hat")]].to_numpy()
    ratio = (p[-1] / np.where(p[0] != 0.0, p[0], 1.0))[p[0] != 0.0]
    learning = window(df, 0.0, STOP_S) if name.startswith("fig6") else df
    bound = float(np.mean(learning["planner.limited"]))
    print(f"{name}: clipped {clipped}, peak command {np.abs(cmd).max(axis=0)}, p_hat/p0 "
          f"{ratio.min():.3f}..{ratio.max():.3f}, bound {bound}")
    assert max(clipped) <= 0.01
    assert np.all(np.isfinite(p)) and np.all((ratio > 0.5) & (ratio < 2.0))
    assert bound <= 0.01
