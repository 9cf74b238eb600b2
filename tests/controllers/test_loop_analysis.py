"""The linearized paper A loop (controllers/loop_analysis.py): its pieces against the
implementations they stand for, its verdicts on the scenarios, and its prediction against the
co-simulation.

Oracles: the time-varying BMFLC of HarmonicCompensator (its LTI equivalent must give the same
torques), scipy's ODE solver on the nonlinear reduced wrist, the EKF block's own Kalman filter,
scipy.signal.lfilter with the Butterworth design, and the Exudyn co-simulation of Fig. 9."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import butter, lfilter, welch

from controllers.bmflc import HarmonicCompensator, band_frequencies
from controllers.ekf import KinematicKF
from controllers.loop_analysis import (
    LoopConfig,
    controller_system,
    fast_system,
    gain_margin,
    spectral_radius,
    unstable_modes,
)

SCN = Path(__file__).resolve().parents[2] / "scenarios" / "paper_a"
KNOWN = {"hand_inertia_yy_kgm2": 0.00063, "hand_inertia_zz_kgm2": 0.00094,
         "stiffness_fe_nm_per_rad": 0.7}


def config_of(scenario: str, *sets: str) -> LoopConfig:
    """The loop's parameters read from a scenario's resolved plan."""
    from cosim.api import plan_scenario

    logging.getLogger("cosim").setLevel(logging.ERROR)
    plan = plan_scenario(SCN / f"{scenario}.yaml", list(sets))
    c = plan.components
    ctrl, ekf = c["controller"].block.params, c["ekf"].block.params
    low, hum = c["lowpass"].start_values, c["human"].start_values
    assert ctrl.R is not None and np.ndim(ctrl.K1) == 0
    return LoopConfig(
        K1=ctrl.K1, R=ctrl.R, C_p=c["planner"].block.params.C_p, kp=hum["kp"], ki=hum["ki"],
        kd=hum["kd"], known_params=dict(ctrl.model_params), ekf_psd=ekf.process_psd,
        ekf_meas_std_rad=ekf.meas_std_rad, iir_order=int(low["order"]),
        iir_cutoff_hz=low["cutoff_hz"],
        bmflc_gain=ctrl.Gamma_bmflc_inv if ctrl.bmflc else 0.0,
        bmflc_band_hz=ctrl.bmflc_band_hz, bmflc_step_hz=ctrl.bmflc_step_hz,
        bmflc_leakage_per_s=ctrl.bmflc_leakage_per_s,
        bmflc_input_band_hz=ctrl.bmflc_input_band_hz, bmflc_input=ctrl.bmflc_input)


@pytest.mark.parametrize("band", [None, (3.0, 6.0)])
def test_bmflc_equivalent_is_the_time_varying_law(band):
    """Driving the controller system with q_hat, qd_hat only (everything else zero), its
    torque is the BMFLC's; the HarmonicCompensator fed e = qd_hat + K1 q_hat gives the same."""
    cfg = LoopConfig(bmflc_gain=0.7, bmflc_leakage_per_s=0.5, bmflc_input_band_hz=band,
                     bmflc_step_hz=0.5)
    sys = controller_system(cfg)
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    T = 0.004
    comp = HarmonicCompensator(band_frequencies(3.0, 6.0, 0.5), 2, 0.7, T, 0.5, band)
    rng = np.random.default_rng(3)
    x = np.zeros(A.shape[0])
    for k in range(400):
        o = np.zeros(12)
        o[4:8] = rng.normal(size=4)                    # q_hat, qd_hat
        u_lin = C @ x + D @ o
        x = A @ x + B @ o
        u = comp.torque(k * T)
        comp.update(comp.filter(o[6:8] + cfg.K1 * o[4:6]))
        np.testing.assert_allclose(u_lin, u, rtol=1e-9, atol=1e-12 * (1 + np.abs(u).max()))
    assert np.abs(u).max() > 0.1                       # it did something


def test_fast_part_against_ode_ekf_and_filter():
    """One second of the 1 ms chain under a held torque sequence: the plant against solve_ivp
    on the nonlinear reduced wrist (a small excursion), q_hat against the EKF block's own
    steady-state filter, q_bar against lfilter with the same Butterworth."""
    from plant.wrist import WristModel

    cfg = LoopConfig()
    A, B, C, _ = fast_system(cfg)
    model = WristModel()
    q_op = np.array(cfg.q_op)
    tau0 = model.h(q_op, np.zeros(2))                  # holds the operating point
    rng = np.random.default_rng(1)
    n = 1000
    u = np.repeat(0.01 * rng.normal(size=(n // 4, 2)), 4, axis=0)
    s = np.zeros(A.shape[0])
    lin = []
    for k in range(n):
        s = A @ s + B @ u[k]
        lin.append(C @ s)
    lin = np.array(lin)
    y = np.concatenate([q_op, np.zeros(2)])
    q_true = []
    for k in range(n):
        f = lambda t, z, k=k: np.concatenate(
            [z[2:], model.forward_dynamics(z[:2], z[2:], tau0 + u[k], np.zeros(2))])
        y = solve_ivp(f, (0, 1e-3), y, rtol=1e-10, atol=1e-12).y[:, -1]
        q_true.append(y[:2] - q_op)
    q_true = np.array(q_true)
    scale = np.abs(q_true).max()
    assert np.abs(lin[:, :2] - q_true).max() < 0.02 * scale     # linearization, small step
    kf = KinematicKF("constant_acceleration", 1e-3, np.full(2, cfg.ekf_psd),
                     np.full(2, cfg.ekf_meas_std_rad), 1.0, 10.0, steady_state=True)
    kf.started = True                                  # at rest at the operating point
    qh = [kf.step(lin[k, :2])[:, 0].copy() for k in range(n)]
    qh = np.array(qh)
    np.testing.assert_allclose(lin[:, 4:6], qh, atol=1e-9 * scale)
    b, a = butter(3, 2.0, fs=1000.0)
    qbar = lfilter(b, a, lin[:, 4:6], axis=0)
    np.testing.assert_allclose(lin[:, 8:10], qbar, atol=1e-9 * scale)
    np.testing.assert_allclose(lin[1:, 10:12], np.diff(qbar, axis=0) / 1e-3,
                               atol=1e-6 * scale * 1e3)


def test_the_old_fig9_gain_is_unstable_near_10_7_hz_the_new_one_stable():
    old = config_of("fig9_bmflc", "controller.Gamma_bmflc_inv=0.5",
                    "controller.bmflc_leakage_per_s=0")
    modes = unstable_modes(old)
    print("g = 0.5:", modes[:2])
    assert modes and 9.5 < modes[0][0] < 12.5 and modes[0][1] > 1.0
    new = config_of("fig9_bmflc")
    margin = gain_margin(new, hi=8.0, tol=0.02)
    at_margin = unstable_modes(replace(new, bmflc_gain=new.bmflc_gain * margin * 1.05))
    print(f"Fig. 9 now: g = {new.bmflc_gain}, gain margin {margin:.2f}, then {at_margin[:1]}")
    assert spectral_radius(new) < 1.0 and margin >= 2.0
    assert 10.0 < at_margin[0][0] < 11.5                  # the same mode sets the bound
    no_bmflc = config_of("fig8_disturbed")
    assert no_bmflc.bmflc_gain == 0.0 and spectral_radius(no_bmflc) < 1.0


def test_eq11b_with_xi_bar_is_unstable_at_the_lines_and_the_band_pass_costs_margin():
    """The departures of fig9_bmflc.yaml, measured: xi-bar (after the 2 Hz IIR-3) as Eq. (11b)
    writes it destabilizes the resonators in the band; a band-pass on the error lowers the gain
    margin."""
    new = config_of("fig9_bmflc")
    literal = unstable_modes(replace(new, bmflc_input="filtered"))
    assert literal and 3.0 <= literal[0][0] <= 6.0
    plain = gain_margin(new, hi=8.0, tol=0.02)
    banded = gain_margin(replace(new, bmflc_input_band_hz=(3.0, 6.0)), hi=8.0, tol=0.02)
    print(f"xi-bar: {literal[:1]}; gain margin without / with band-pass {plain:.2f} / "
          f"{banded:.2f}")
    assert banded < 0.85 * plain


@pytest.mark.slow
def test_prediction_matches_the_cosimulation():
    """g = 0.5 with the torque limit out of the way: within a second the command grows at the
    predicted frequency (measured: 10-12 Hz, |tau_cmd| ~ 30 N.m); g = 0.15 (the scenario)
    stays small."""
    import exocosim

    logging.getLogger("cosim").setLevel(logging.ERROR)
    out = {}
    for g in (0.5, 0.15):
        sets = ["duration=1s", "plant.torque_limit_nm=50", "controller.tau_max_nm=50",
                f"controller.Gamma_bmflc_inv={g}", "record=[controller.tau_cmd]"]
        res = exocosim.simulate(SCN / "fig9_bmflc.yaml", sets, progress=False)
        assert res.complete, res.error
        x = res.signals["controller.tau_cmd[1]"].to_numpy()[250:]
        f, P = welch(x - x.mean(), fs=1000.0, nperseg=500)
        out[g] = (f[np.argmax(P)], np.abs(x).max())
    print("peak frequency and max |tau_cmd| over 0.25-1 s:", out)
    assert 9.5 < out[0.5][0] < 12.5 and out[0.5][1] > 10 * out[0.15][1]
    assert out[0.15][1] < 0.5
