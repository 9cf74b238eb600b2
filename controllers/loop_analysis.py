"""The closed loop of paper A's scenarios, linearized and lifted to the controller period, for
stability analysis with python-control (issue 15: the BMFLC loop of Fig. 9 went unstable near
10.7 Hz, held only by the actuators' torque limit).

What is modelled (one tick of the master, Gauss-Seidel order of scenarios/paper_a/fig8_*.yaml)
----------------------------------------------------------------------------------------------
Fast part, every h = 1 ms: the plant (the reduced wrist model linearized at ``q_op``, qd = 0:
``M q_ddot + D q_dot + K q = u``, K and D the derivatives of h, discretized exactly with the
torque held), then the EKF (its steady-state Kalman gain, from scipy's discrete Riccati
solver: a kinematic filter is linear), then the IIR low-pass (scipy.signal.butter, the design
the sensor_filter FMU uses) and its backward-difference rate. Lifted to the controller period
T = 4 h with the torque held over the period (the zero-order hold of the master).

Slow part, every T: the wearer's PID (Eq. (7), (8); r1 = 0, an exogenous input that does not
change stability), the planner in impedance mode (gamma = C_p xi of the controller's previous
step, Eq. (21), (29); the SVR term is a learned, data-driven correction and is left out) and the
controller: Eq. (11a), (12) with the known model linearized the same way (its own, possibly
wrong, M0, K0, D0; C0 zeta is second order at qd = 0; p_tilde_hat frozen at 0, the adaptation
being slow), plus the BMFLC through Eq. (11b) as its exact linear equivalent
(:class:`controllers.bmflc.HarmonicCompensator`: per line the state ``w`` of
``w_(k+1) = rho e^(i omega T) w_k + e^(i omega T) e_k``, torque ``-T g Re(w)``) behind the
band-pass on its error. The actuator map J_ue cancels (u2 = J_ue^T J_ue^-T u2) and the
saturation is not in a linear model: the analysis is of the unsaturated loop.

:func:`closed_loop` returns the python-control state-space system of the closed loop (one step
= T); :func:`unstable_modes` its poles outside the unit circle as (frequency Hz, growth 1/s).
tests/controllers/test_loop_analysis.py checks the pieces against the implementations (the
BMFLC equivalent against HarmonicCompensator, the lifted plant against scipy's ODE solver) and
the prediction against the co-simulation (g = 0.5 unstable at about 10.7 Hz).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np
from scipy.linalg import expm, solve_discrete_are
from scipy.signal import butter, tf2ss

from .bmflc import band_frequencies, bandpass_biquad
from .ekf import kinematic_model


@dataclass(frozen=True)
class LoopConfig:
    """The loop's parameters (defaults: scenarios/paper_a/fig9_bmflc.yaml before issue 15)."""

    K1: float = 4.0
    R: float = 0.0625
    C_p: float = 1.0
    kp: float = 1.0                      # the wearer's PID, Eq. (49c)
    ki: float = 0.0625
    kd: float = 0.25
    plant_params: dict = field(default_factory=dict)      # WristModel(**plant_params)
    known_params: dict = field(default_factory=dict)      # the controller's model_params
    q_op: tuple[float, float] = (0.0, 0.3)
    ekf_psd: float | None = 1.0e4        # None: no EKF (q_hat = q)
    ekf_meas_std_rad: float = 0.005
    iir_order: int | None = 3            # None: no IIR (the controller reads q_hat, qd_hat)
    iir_cutoff_hz: float = 2.0
    bmflc_gain: float = 0.0              # Gamma_bmflc_inv, per line; 0: no BMFLC
    bmflc_band_hz: tuple[float, float] = (3.0, 6.0)
    bmflc_step_hz: float = 0.1
    bmflc_leakage_per_s: float = 0.0
    bmflc_input_band_hz: tuple[float, float] | None = None
    bmflc_input: str = "raw"             # "raw": xi of the EKF output; "filtered": xi of q_bar
    h_s: float = 0.001
    ticks: int = 4                       # T = ticks * h


def wrist_linear(params: dict, q_op: tuple[float, float]) -> tuple[np.ndarray, ...]:
    """M, K = dh/dq, D = dh/dqd of the reduced wrist model at (q_op, 0), by central
    differences."""
    from plant.wrist import WristModel

    model = WristModel(**params)
    q = np.asarray(q_op, dtype=float)
    z = np.zeros(2)
    K = np.empty((2, 2))
    D = np.empty((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = 1e-6
        K[:, j] = (model.h(q + e, z) - model.h(q - e, z)) / 2e-6
        D[:, j] = (model.h(q, e) - model.h(q, -e)) / 2e-6
    return model.M(q), K, D


def ekf_gain(psd: float, meas_std: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state (I - K H) F and K of the constant-acceleration filter of one joint."""
    F, Q1 = kinematic_model("constant_acceleration", h)
    H = np.array([[1.0, 0.0, 0.0]])
    P = solve_discrete_are(F.T, H.T, psd * Q1, np.array([[meas_std ** 2]]))
    K = P @ H.T / (H @ P @ H.T + meas_std ** 2)
    return (np.eye(3) - K @ H) @ F, K[:, 0]


def fast_system(cfg: LoopConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """One tick h of plant, EKF, IIR as ``s' = A s + B u``; the outputs ``o = C s``
    [q, qd, q_hat, qd_hat, q_bar, qd_bar] (2 each)."""
    M, K, D = wrist_linear(cfg.plant_params, cfg.q_op)
    Mi = np.linalg.inv(M)
    Ac = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ D]])
    Bc = np.vstack([np.zeros((2, 2)), Mi])
    E = expm(np.block([[Ac, Bc], [np.zeros((2, 6))]]) * cfg.h_s)    # exact ZOH
    Ad, Bd = E[:4, :4], E[:4, 4:]
    ne = 6 if cfg.ekf_psd is not None else 0
    if cfg.iir_order is not None:
        Af, Bf, Cf, Df = tf2ss(*butter(cfg.iir_order, cfg.iir_cutoff_hz, fs=1.0 / cfg.h_s))
        nf = Af.shape[0]
    else:
        nf = 0
    ip, ie, i_f = 0, 4, 4 + ne                   # offsets: plant, EKF, IIR states
    iy = i_f + 2 * nf
    ns = iy + (4 if nf else 0)                  # y (2), y_prev (2)
    n = ns + 2
    stages = []

    def stage() -> np.ndarray:
        S = np.eye(n)
        stages.append(S)
        return S

    S = stage()                                  # plant
    S[ip:ip + 4] = 0.0
    S[ip:ip + 4, ip:ip + 4], S[ip:ip + 4, ns:] = Ad, Bd
    qhat = np.zeros((2, n))                      # q_hat as a function of [s; u] after the EKF
    qdhat = np.zeros((2, n))
    if ne:
        G, Kg = ekf_gain(cfg.ekf_psd, cfg.ekf_meas_std_rad, cfg.h_s)
        S = stage()
        for j in range(2):
            rows = slice(ie + 3 * j, ie + 3 * j + 3)
            S[rows] = 0.0
            S[rows, rows] = G
            S[rows, ip + j] = Kg
            qhat[j, ie + 3 * j], qdhat[j, ie + 3 * j + 1] = 1.0, 1.0
    else:
        qhat[:, ip:ip + 2], qdhat[:, ip + 2:ip + 4] = np.eye(2), np.eye(2)
    if nf:
        S = stage()                              # y_prev <- y
        S[iy + 2:iy + 4] = 0.0
        S[iy + 2:iy + 4, iy:iy + 2] = np.eye(2)
        S = stage()                              # y <- Cf x + Df q_hat (the new q_hat)
        S[iy:iy + 2] = 0.0
        S2 = stage()                             # x <- Af x + Bf q_hat
        for j in range(2):
            xs = slice(i_f + nf * j, i_f + nf * (j + 1))
            S[iy + j, xs] = Cf[0]
            S[iy + j] += Df[0, 0] * qhat[j]
            S2[xs] = 0.0
            S2[xs, xs] = Af
            S2[xs] += np.outer(Bf[:, 0], qhat[j])
    step = np.eye(n)
    for S in stages:
        step = S @ step
    A, B = step[:ns, :ns], step[:ns, ns:]
    C = np.zeros((12, ns))
    C[0:2, ip:ip + 2], C[2:4, ip + 2:ip + 4] = np.eye(2), np.eye(2)
    C[4:6], C[6:8] = qhat[:, :ns], qdhat[:, :ns]
    if nf:
        C[8:10, iy:iy + 2] = np.eye(2)
        C[10:12, iy:iy + 2] = np.eye(2) / cfg.h_s
        C[10:12, iy + 2:iy + 4] = -np.eye(2) / cfg.h_s
    else:
        C[8:12] = C[4:8]
    names = ["q", "qd", "q_hat", "qd_hat", "q_bar", "qd_bar"]
    return A, B, C, names


def lifted_plant(cfg: LoopConfig) -> control.StateSpace:
    """The fast part over one controller period, torque held: ``A^n``, ``sum A^i B``."""
    A, B, C, _ = fast_system(cfg)
    An, Bn = np.eye(A.shape[0]), np.zeros_like(B)
    for _ in range(cfg.ticks):
        Bn = A @ Bn + B
        An = A @ An
    return control.ss(An, Bn, C, np.zeros((C.shape[0], 2)), cfg.ticks * cfg.h_s)


class _Lin:
    """Linear forms over [controller state; inputs o] (rows of a matrix)."""

    def __init__(self, n_c: int, n_o: int = 12):
        self.n_c, self.n = n_c, n_c + n_o

    def state(self, i: int, k: int = 2) -> np.ndarray:
        out = np.zeros((k, self.n))
        out[:, i:i + k] = np.eye(k)
        return out

    def inp(self, i: int) -> np.ndarray:
        return self.state(self.n_c + i)


def controller_system(cfg: LoopConfig) -> control.StateSpace:
    """Wearer (PID), planner (impedance) and exoskeleton controller (Eq. (11a), (12), BMFLC by
    Eq. (11b)) from the outputs ``o`` to the summed torque u1 + u2, one step = T."""
    T = cfg.ticks * cfg.h_s
    M0, K0, D0 = wrist_linear(cfg.known_params, cfg.q_op)
    freqs = (band_frequencies(*cfg.bmflc_band_hz, cfg.bmflc_step_hz) if cfg.bmflc_gain > 0
             else np.zeros(0))
    nl = freqs.size
    bp = cfg.bmflc_input_band_hz is not None and nl > 0
    i_eI, i_r, i_rd, i_xp = 0, 2, 4, 6
    i_bp = 8
    i_w = i_bp + (4 if bp else 0)
    n_c = i_w + 4 * nl                           # per joint and line: Re w, Im w
    L = _Lin(n_c)
    q, qd, qh, qdh, qb, qdb = (L.inp(2 * k) for k in range(6))
    eI, r, rd, xp = L.state(i_eI), L.state(i_r), L.state(i_rd), L.state(i_xp)
    u1 = -(cfg.ki * eI + cfg.kp * q + cfg.kd * qd)                # Eq. (7), r1 = 0
    gamma = cfg.C_p * xp                                           # Eq. (29), impedance only
    eps, epsd = qb - r, qdb - rd                                   # Eq. (3)
    xi = epsd + cfg.K1 * eps                                       # Eq. (12b)
    zetad = gamma - cfg.K1 * epsd
    u2 = M0 @ zetad + K0 @ qb + D0 @ qdb - cfg.R * xi              # Eq. (11a), (12a)
    nxt = np.zeros((n_c, L.n))
    nxt[i_eI:i_eI + 2] = eI + T * q + 0.5 * T * T * qd             # Eq. (8)
    nxt[i_r:i_r + 2] = r + T * rd                                  # Eq. (21)
    nxt[i_rd:i_rd + 2] = rd + T * gamma
    nxt[i_xp:i_xp + 2] = xi
    if nl:
        xib = (qdh - rd) + cfg.K1 * (qh - r) if cfg.bmflc_input == "raw" else xi
        e = xib
        if bp:                                                     # DF-II transposed biquad
            b0, b1, b2, a1, a2 = bandpass_biquad(cfg.bmflc_input_band_hz, T)
            z0, z1 = L.state(i_bp), L.state(i_bp + 2)
            e = b0 * xib + z0
            nxt[i_bp:i_bp + 2] = (b1 * xib - a1 * e) + z1
            nxt[i_bp + 2:i_bp + 4] = b2 * xib - a2 * e
        rho = 1.0 - T * cfg.bmflc_leakage_per_s
        c = T * cfg.bmflc_gain
        for j in range(2):
            for k, f in enumerate(freqs):
                i = i_w + 4 * k + 2 * j
                ph = 2 * np.pi * f * T
                re, im = L.state(i, 1)[0], L.state(i + 1, 1)[0]
                nxt[i] = rho * (np.cos(ph) * re - np.sin(ph) * im) + np.cos(ph) * e[j]
                nxt[i + 1] = rho * (np.sin(ph) * re + np.cos(ph) * im) + np.sin(ph) * e[j]
                u2[j] -= c * re
    u = u1 + u2
    return control.ss(nxt[:, :n_c], nxt[:, n_c:], u[:, :n_c], u[:, n_c:], T)


def closed_loop(cfg: LoopConfig) -> control.StateSpace:
    """The closed loop (no external inputs kept: its poles are what matters)."""
    P = lifted_plant(cfg)
    Kc = controller_system(cfg)
    return control.feedback(P, Kc, sign=+1)


def unstable_modes(cfg: LoopConfig, margin: float = 0.0) -> list[tuple[float, float]]:
    """Poles with |z| > 1 - margin as (frequency Hz, growth rate 1/s), fastest first."""
    T = cfg.ticks * cfg.h_s
    poles = closed_loop(cfg).poles()
    out = [(abs(np.angle(z)) / (2 * np.pi * T), np.log(abs(z)) / T)
           for z in poles if abs(z) > 1.0 - margin and np.imag(z) >= 0.0]
    return sorted(out, key=lambda x: -x[1])


def spectral_radius(cfg: LoopConfig) -> float:
    return float(np.max(np.abs(closed_loop(cfg).poles())))


def gain_margin(cfg: LoopConfig, hi: float = 64.0, tol: float = 0.01) -> float:
    """The factor by which the BMFLC gain can grow before the loop turns unstable (bisection
    on the spectral radius; ``hi`` if it is stable up to ``hi`` times)."""
    from dataclasses import replace

    g0 = cfg.bmflc_gain
    if spectral_radius(cfg) >= 1.0:
        return 0.0
    lo, up = 1.0, hi
    if spectral_radius(replace(cfg, bmflc_gain=g0 * hi)) < 1.0:
        return hi
    while up / lo > 1.0 + tol:
        mid = np.sqrt(lo * up)
        if spectral_radius(replace(cfg, bmflc_gain=g0 * mid)) < 1.0:
            lo = mid
        else:
            up = mid
    return float(lo)
