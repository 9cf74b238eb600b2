"""The linearized closed loop of one SEA joint under Eq. (19), for choosing and checking gains
with python-control (``control``).

One joint, linearized about rest (q_d = 0, s constant so w constant, C = 0)::

    m qdd     = K (theta - q) + d_s (thetad - qd) - c_f qd - k_g q + tau_e      Eq. (1)
    B thetadd = u - K (theta - q) - d_s (thetad - qd)                           Eq. (2)
    tau_e     = -k_h q - d_h qd           (a wearer holding the joint: impedance k_h, d_h)

m is the link inertia M_jj, d_s the spring's damping, c_f the slope of the plant's friction
(positive: damping; Table II's J4 has -18.6 N.m.s/rad at low speed), c_f_hat the slope of the
friction estimate the blocks use (tau_f_hat = -c_f_hat qd) and k_g = dg/dq. The controller is
controllers.impedance.VariableImpedanceController with the observer
controllers.observer.InteractionObserver, both exactly as implemented::

    observer:   rdot = K_O (pdot - tau_o - tau_f_hat + g - r),  p = m qd     (tau_e_hat = r)
    Eq. (18):   qd_r = -C_d^-1 K_d q + r / (w C_d),  z = qd - qd_r
                qdd_r = -C_d^-1 K_d qd + D / C_d,   D = d/dt(r / w) low-passed (or 0)
    Eq. (19):   u = -K_v (thetad - qd - l) - tau_f_hat - r - K_z z + (m + B) qdd_r + k_g q

(l: the low-passed thetad - qd of the optional washout, ``K_v_washout_hz``; 0 without it).

:func:`continuous_loop` is the loop in continuous time; :func:`sampled_loop` is what the master
runs: the plant (with the wearer) discretized with a zero-order hold at the block period T
(:func:`control.c2d`), the blocks' discrete updates (the observer's exact lag and trapezoid,
the backward difference of D, the washout) as written in their modules. Both return the
closed loop with a torque disturbance on the link as input and the states as outputs.
:func:`decay_margin` and :func:`spectral_radius` are the margins the tests report.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import control
import numpy as np


@dataclass(frozen=True)
class JointLoop:
    """One joint's numbers (SI). Defaults: paper B's arm (PAPER_B.md Sec. 3) and the
    controller's defaults (controllers/impedance.py)."""

    m: float                       # link inertia M_jj, kg.m2
    K: float = 1000.0              # SEA stiffness, N.m/rad
    B: float = 0.25                # rotor inertia, kg.m2
    d_s: float = 0.5               # spring damping, N.m.s/rad
    C_d: float = 30.0
    K_d: float = 50.0
    K_v: float = 22.0
    K_z: float = 15.0
    w: float = 6.0
    K_O: float = 30.0              # observer bandwidth, rad/s
    k_h: float = 0.0               # wearer stiffness, N.m/rad
    d_h: float = 0.0               # wearer damping, N.m.s/rad
    c_f: float = 0.0               # the plant's friction slope dtau/dqd, N.m.s/rad
    c_f_hat: float = 0.0           # the slope the friction estimate compensates (tau_f_hat)
    k_g: float = 0.0               # gravity stiffness dg/dq, N.m/rad
    derivative: bool = True        # the filtered d/dt(tau_e_hat / w) term of qdd_r
    cutoff_hz: float = 10.0
    K_v_sign: float = 1.0          # +1: corrected -K_v (thetad - qd); -1: as printed
    washout_hz: float | None = None  # high-pass corner on thetad - qd in the K_v term
    T: float = 0.004               # block period, s

    def with_(self, **changes: float) -> JointLoop:
        return replace(self, **changes)


def _plant(j: JointLoop) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x = (q, qd, theta, thetad): A, the input column of u and of a link disturbance."""
    m, K, B, ds = j.m, j.K, j.B, j.d_s
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-(K + j.k_g + j.k_h) / m, -(ds + j.c_f + j.d_h) / m, K / m, ds / m],
        [0.0, 0.0, 0.0, 1.0],
        [K / B, ds / B, -K / B, -ds / B]])
    return A, np.array([0.0, 0.0, 0.0, 1.0 / B]), np.array([0.0, 1.0 / m, 0.0, 0.0])


def _law(j: JointLoop, x: np.ndarray, r: float, D: float, slow: float = 0.0) -> float:
    """u of Eq. (19) linearized, from the plant state, tau_e_hat = r, D and the washout's
    low-passed thetad - qd (``slow``, 0 without washout)."""
    q, qd, _, thd = x
    lam = j.K_d / j.C_d
    qd_r = -lam * q + r / (j.w * j.C_d)                               # Eq. (18)
    z = qd - qd_r
    qdd_r = -lam * qd + (D / j.C_d if j.derivative else 0.0)
    return (-j.K_v_sign * j.K_v * (thd - qd - slow) + j.c_f_hat * qd - r - j.K_z * z
            + (j.m + j.B) * qdd_r + j.k_g * q)                         # Eq. (19)


def continuous_loop(j: JointLoop) -> control.StateSpace:
    """States (q, qd, theta, thetad, r, xi[, l]): xi the derivative filter's state
    (D = w_c (r / w - xi), xidot = D), l the washout's low-passed thetad - qd (if any)."""
    A4, bu, bd = _plant(j)
    wc = 2.0 * np.pi * j.cutoff_hz
    wash = j.washout_hz is not None
    n = 7 if wash else 6
    A = np.zeros((n, n))
    A[:4, :4] = A4
    # observer: rdot = K_O (m qdd - (tau_o + tau_f_hat - g) - r); m qdd from the link row
    f_row = np.array([-j.K - j.k_g, -j.c_f_hat, j.K, 0.0])          # tau_o + tau_f_hat - g
    A[4, :4] = j.K_O * (j.m * A4[1] - f_row)
    A[4, 4] = -j.K_O
    A[5, 4] = wc / j.w                                               # xidot = w_c (r/w - xi)
    A[5, 5] = -wc
    if wash:                                                         # ldot = w_w (dd - l)
        ww = 2.0 * np.pi * j.washout_hz
        A[6, 1], A[6, 3], A[6, 6] = -ww, ww, -ww

    def u_of(s: np.ndarray) -> float:
        D = wc * (s[4] / j.w - s[5])
        return _law(j, s[:4], s[4], D, s[6] if wash else 0.0)

    K_row = np.array([u_of(e) for e in np.eye(n)])                    # u = K_row s (linear)
    Bu = np.zeros(n)
    Bu[:4] = bu
    Bd = np.zeros(n)
    Bd[:4] = bd
    Bd[4] = j.K_O * j.m * bd[1]                   # the disturbance appears in pdot too
    return control.ss(A + np.outer(Bu, K_row), Bd[:, None], np.eye(n), 0.0)


def sampled_loop(j: JointLoop) -> control.StateSpace:
    """Discrete loop at period T. State S_k = (x_k, x_{k-1}, r_{k-1}, D_{k-1}[, l_{k-1}])."""
    A4, bu, bd = _plant(j)
    plant = control.c2d(control.ss(A4, np.column_stack([bu, bd]), np.eye(4), 0.0), j.T,
                        method="zoh")
    Ad, Bd = np.asarray(plant.A), np.asarray(plant.B)
    a = np.exp(-j.K_O * j.T)
    b = np.exp(-2.0 * np.pi * j.cutoff_hz * j.T)
    wash = j.washout_hz is not None
    c = np.exp(-2.0 * np.pi * j.washout_hz * j.T) if wash else 0.0
    n = 11 if wash else 10

    def blocks(S: np.ndarray) -> tuple[float, ...]:
        """(u_k, r_k, D_k[, l_k]) from S_k: controllers/observer.py, then impedance.py."""
        x, xp, r_p, D_p = S[:4], S[4:8], S[8], S[9]
        f = j.K * (x[2] - x[0]) - j.c_f_hat * x[1] - j.k_g * x[0]
        f_p = j.K * (xp[2] - xp[0]) - j.c_f_hat * xp[1] - j.k_g * xp[0]
        d = j.m * (x[1] - xp[1]) / j.T - 0.5 * (f + f_p)
        r = a * r_p + (1.0 - a) * d
        D = b * D_p + (1.0 - b) * (r / j.w - r_p / j.w) / j.T
        if not wash:
            return _law(j, x, r, D), r, D
        low = c * S[10] + (1.0 - c) * (x[3] - x[1])
        return _law(j, x, r, D, low), r, D, low

    maps = np.array([blocks(e) for e in np.eye(n)]).T                 # rows: u, r, D[, l]
    u_row = maps[0]
    F = np.zeros((n, n))
    F[:4, :4] = Ad
    F[4:8, :4] = np.eye(4)
    F[8:] = maps[1:]
    Gu = np.zeros(n)
    Gu[:4] = Bd[:, 0]
    Gd = np.zeros(n)
    Gd[:4] = Bd[:, 1]
    return control.ss(F + np.outer(Gu, u_row), Gd[:, None], np.eye(n), 0.0, j.T)


def decay_margin(j: JointLoop) -> float:
    """-max Re(pole) of the continuous loop, 1/s (> 0: stable, the slowest decay rate)."""
    return float(-np.max(control.poles(continuous_loop(j)).real))


def spectral_radius(j: JointLoop) -> float:
    """max |pole| of the loop sampled at T (< 1: stable)."""
    return float(np.max(np.abs(control.poles(sampled_loop(j)))))
