"""The wrist plant's equations of motion as scalar kernels: the one description that numba runs
in Python and that fmus/kernel_c.py translates to C for the ``wrist_plant_native`` FMU.

Paper A, Eq. (1)-(2), in q = (q_RUD, q_FE):

    M(q) qdd = tau_q + J_ue(q)^T tau_exo - C(q, qd) qd - h(q, qd)

with tau_q the summed generalized torques (wearer u1, tremor, disturbance w with J_w = I),
tau_exo the actuator torques, and M, C, h, J_ue the closed forms of :mod:`plant.wrist.kernels`
(the numba twin of :class:`plant.wrist.reduced.WristModel`), so every operation below repeats
:meth:`WristModel.forward_dynamics`, ``crank_angles`` and ``J_ue`` in the same order.

Each kernel takes the model constants ``cs`` (:func:`plant.wrist.kernels.pack_consts`) and
returns 0, or the number (1, 2) of a loop that cannot close at q_RUD.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from .kernels import _h, head_terms, kinematics, kinematics_and_gravity

_f8 = types.float64
_a1 = types.float64[::1]

#: out of :func:`terms`: M (2x2 row-major), C (2x2), h (2), J_ue (2x2)
N_TERMS = 14


@njit(types.int64(_a1, _f8, _f8, _f8, _f8, _a1), cache=True)
def terms(cs, q0, q1, qd0, qd1, out):
    """out (14,) = M, C(q, qd), h(q, qd) and J_ue (Eq. (1), (2)); WristModel.M, C, h, J_ue."""
    kin = np.empty(16)
    g = np.empty(12)
    bad = kinematics_and_gravity(cs, q0, q1, kin, g)
    if bad:
        return bad
    head_terms(cs, kin, g, q0, q1, qd0, qd1, out)
    return 0


@njit(types.int64(_a1, _f8, _f8, _f8, _f8, _f8, _f8, _f8, _f8, _a1), cache=True)
def acceleration(cs, q0, q1, qd0, qd1, tq0, tq1, te0, te1, out):
    """out (2,) = qdd of Eq. (1) for generalized torques (tq0, tq1) and actuator torques
    (te0, te1); WristModel.forward_dynamics."""
    kin = np.empty(16)
    g = np.empty(12)
    bad = kinematics_and_gravity(cs, q0, q1, kin, g)
    if bad:
        return bad
    m11, m12, m22 = kin[10], kin[11], kin[12]
    d11, d12, d22 = kin[13], kin[14], kin[15]
    mq1 = d12 * qd0 + d22 * qd1
    c0 = 0.5 * d11 * qd0 * qd0 + 0.5 * (d12 * qd0 - mq1) * qd1
    c1 = 0.5 * (d12 * qd0 + mq1) * qd0 + 0.5 * d22 * qd0 * qd1
    h0, h1 = _h(cs, kin, g, q0, q1, qd0, qd1)
    j0, j1 = kin[6], kin[7]
    r0 = tq0 + j0 * te0 + j1 * te1 - c0 - h0             # Eq. (1) with u2 = J_ue^T u_e, Eq. (2)
    r1 = tq1 + te0 + te1 - c1 - h1
    det = m11 * m22 - m12 * m12
    out[0] = (m22 * r0 - m12 * r1) / det
    out[1] = (m11 * r1 - m12 * r0) / det
    return 0


@njit(types.int64(_a1, _f8, _f8, _f8, _f8, _a1), cache=True)
def actuators(cs, q0, q1, qd0, qd1, out):
    """out (4,) = the actuator angles theta_i = psi_i(q_RUD) + q_FE and their rates
    theta_dot = J_ue qd (Eq. (2)); WristModel.crank_angles and J_ue."""
    kin = np.empty(16)
    bad = kinematics(cs, q0, q1, kin)
    if bad:
        return bad
    out[0], out[1] = kin[4] + q1, kin[5] + q1
    out[2], out[3] = kin[6] * qd0 + qd1, kin[7] * qd0 + qd1
    return 0


@njit(types.int64(_a1, _a1, _f8, _f8, _f8, _f8, _f8, types.int64), cache=True)
def advance(cs, x, tq0, tq1, te0, te1, h, n_sub):
    """Advances x = (q_RUD, q_FE, qd_RUD, qd_FE) in place by h in n_sub classical RK4
    sub-steps with the torques held (the integrator of the native FMU: fmus/c/wrist_native.c
    says why RK4). Returns 0, or the loop that could not close."""
    a = np.empty(2)
    dt = h / n_sub
    for _j in range(n_sub):
        q0, q1, v0, v1 = x[0], x[1], x[2], x[3]
        bad = acceleration(cs, q0, q1, v0, v1, tq0, tq1, te0, te1, a)
        if bad:
            return bad
        k1q0, k1q1, k1v0, k1v1 = v0, v1, a[0], a[1]
        bad = acceleration(cs, q0 + 0.5 * dt * k1q0, q1 + 0.5 * dt * k1q1,
                           v0 + 0.5 * dt * k1v0, v1 + 0.5 * dt * k1v1, tq0, tq1, te0, te1, a)
        if bad:
            return bad
        k2q0, k2q1, k2v0, k2v1 = v0 + 0.5 * dt * k1v0, v1 + 0.5 * dt * k1v1, a[0], a[1]
        bad = acceleration(cs, q0 + 0.5 * dt * k2q0, q1 + 0.5 * dt * k2q1,
                           v0 + 0.5 * dt * k2v0, v1 + 0.5 * dt * k2v1, tq0, tq1, te0, te1, a)
        if bad:
            return bad
        k3q0, k3q1, k3v0, k3v1 = v0 + 0.5 * dt * k2v0, v1 + 0.5 * dt * k2v1, a[0], a[1]
        bad = acceleration(cs, q0 + dt * k3q0, q1 + dt * k3q1, v0 + dt * k3v0, v1 + dt * k3v1,
                           tq0, tq1, te0, te1, a)
        if bad:
            return bad
        k4q0, k4q1, k4v0, k4v1 = v0 + dt * k3v0, v1 + dt * k3v1, a[0], a[1]
        w = dt / 6.0
        x[0] = q0 + w * (k1q0 + 2.0 * k2q0 + 2.0 * k3q0 + k4q0)
        x[1] = q1 + w * (k1q1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1)
        x[2] = v0 + w * (k1v0 + 2.0 * k2v0 + 2.0 * k3v0 + k4v0)
        x[3] = v1 + w * (k1v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1)
    return 0
