"""The step of :class:`controllers.adaptive.AdaptiveController` for n_q = n_u = 2 as one
numba-compiled call (paper A, Eq. (2), (3), (11)-(13), (24)-(26) and the BMFLC columns).

The numpy step of the controller is the reference; :func:`adaptive_step` repeats its
operations in the same order (no fastmath, hence no FMA contraction), on the model terms that
the known model's ``bind_control_terms`` wrote into ``terms`` (layout in
:meth:`plant.wrist.reduced.WristModel.control_terms`: M, C, h, J_ue, then per regressor row
A, B, c with row = A zeta_d + B zeta + c). Where numpy sums through BLAS (the 2x2 products,
``J_p^T p``, ``W x``) the order of the sums may differ, so the results agree to rounding
(about 1e-16 relative), not to the bit; tests/controllers/test_adaptive_numba.py asks 1e-12.

What the kernel leaves out, so that the controller keeps its numpy step for it: ``M2:
estimated``, n_q or n_u other than 2, and models without ``bind_control_terms``.

Only the rows of J_p that matter are evaluated: ``rows`` are the parameters with a nonzero
p_tilde_hat or a nonzero row of Gamma^-1 (the adapted ones); ``upd`` are the positions in
``rows`` of the adapted parameters, and ``gamma`` is Gamma^-1 restricted to them.

Order, as in the numpy step: the torques from the current W and p_tilde_hat; the command
``tau_cmd`` and the clipped ``tau``; then, unless the command was clipped and
``freeze_when_saturated`` (anti-windup), the BMFLC weights (band-pass, leakage, Eq. (11b)) and
p_tilde_hat (Eq. (11b), then the projection onto [p_lo, p_hi]) are updated.

Return value: 0, or 1 (u2 not finite), 2 (J_ue singular), 3 (M2 singular); the state written
before the failure is what the numpy step would have written (the torque outputs and the BMFLC
weights before a singular M2).
"""

from __future__ import annotations

import math

from numba import njit, types

__all__ = ["adaptive_step", "F_PARAMS", "I_FLAGS"]

#: entries of ``fpar`` (rho: the BMFLC leakage factor 1 - T sigma; b0..a2: its band-pass)
F_PARAMS = ("T", "c_s_squared", "share", "T_times_Gamma_bmflc_inv", "tau_max_0", "tau_max_1",
            "rho", "b0", "b1", "b2", "a1", "a2")
#: entries of ``flags``
I_FLAGS = ("adapting", "bmflc", "bmflc_adapt", "bmflc_raw", "z_delta_printed", "clip",
           "bmflc_bandpass", "freeze_when_saturated")

_f8 = types.float64
_i8 = types.int64
_a1 = types.float64[::1]
_a2 = types.float64[:, ::1]
_i1 = types.int64[::1]

_SIG = _i8(_f8, _i8,                                   # t, k
           _a1, _a1, _a1, _a1, _a1, _a1, _a1,          # q, qd, r, rd, rdd, q_raw, qd_raw
           _a1, _i1, _i1, _a2,                         # terms, rows, upd, gamma
           _a1, _a1, _a2, _a2, _a2, _a1,               # p_tilde, p_known, K1, R, W, omega
           _a2, _a1, _a1,                              # q_hist, zd_prev, gamma_prev
           _a1, _i1,                                   # fpar, flags
           _a1, _a1, _a1, _a1, _a1, _a1, _a1, _a1,     # tau, u2, xi, eps, z_delta, delta,
#                                                        p_hat, u_bmflc
           _a1, _a2, _a1, _a1)                         # tau_cmd, zi, p_lo, p_hi


@njit(_SIG, cache=True)
def adaptive_step(t, k, q, qd, r, rd, rdd, q_raw, qd_raw, terms, rows, upd, gamma,
                  p_tilde, p_known, K1, R, W, omega, q_hist, zd_prev, gamma_prev, fpar, flags,
                  tau, u2_out, xi_out, eps_out, zd_out, delta_out, p_hat_out, u_bm_out,
                  tau_cmd, zi, p_lo, p_hi):
    T, cs2, share, c_bm = fpar[0], fpar[1], fpar[2], fpar[3]
    e0, e1 = q[0] - r[0], q[1] - r[1]                          # Eq. (3)
    ed0, ed1 = qd[0] - rd[0], qd[1] - rd[1]
    ke0 = K1[0, 0] * e0 + K1[0, 1] * e1
    ke1 = K1[1, 0] * e0 + K1[1, 1] * e1
    z0, z1 = rd[0] - ke0, rd[1] - ke1                          # Eq. (12b)
    a0 = rdd[0] - (K1[0, 0] * ed0 + K1[0, 1] * ed1)
    a1 = rdd[1] - (K1[1, 0] * ed0 + K1[1, 1] * ed1)
    x0, x1 = ed0 + ke0, ed1 + ke1                              # Eq. (12b)
    m00, m01, m10, m11 = (share * terms[0], share * terms[1], share * terms[2],
                          share * terms[3])
    c00, c01, c10, c11 = (share * terms[4], share * terms[5], share * terms[6],
                          share * terms[7])
    h0, h1 = share * terms[8], share * terms[9]
    u0 = (m00 * a0 + m01 * a1) + (c00 * z0 + c01 * z1) + h0    # Eq. (12a)
    u1 = (m10 * a0 + m11 * a1) + (c10 * z0 + c11 * z1) + h1
    u0 = u0 - (R[0, 0] * x0 + R[0, 1] * x1)                    # Eq. (11a), u_b = -R xi
    u1 = u1 - (R[1, 0] * x0 + R[1, 1] * x1)
    nr = rows.size
    y0 = [0.0] * nr
    y1 = [0.0] * nr
    if nr:
        s0 = s1 = 0.0
        for j in range(nr):                                    # Eq. (13), row by row
            o = 14 + 10 * j
            y0[j] = share * (((terms[o] * a0 + terms[o + 1] * a1)
                              + (terms[o + 4] * z0 + terms[o + 5] * z1)) + terms[o + 8])
            y1[j] = share * (((terms[o + 2] * a0 + terms[o + 3] * a1)
                              + (terms[o + 6] * z0 + terms[o + 7] * z1)) + terms[o + 9])
            p = p_tilde[rows[j]]
            s0 += y0[j] * p
            s1 += y1[j] * p
        u0 += s0                                               # Eq. (11a), J_p^T p_tilde
        u1 += s1
    bt0 = bt1 = 0.0
    nf = omega.size
    sn = [0.0] * nf
    cn = [0.0] * nf
    if flags[1]:                                               # BMFLC torque W x(t)
        for j in range(nf):
            ph = omega[j] * t
            sn[j], cn[j] = math.sin(ph), math.cos(ph)
            bt0 += W[0, j] * sn[j] + W[0, nf + j] * cn[j]
            bt1 += W[1, j] * sn[j] + W[1, nf + j] * cn[j]
        u0 += bt0
        u1 += bt1
    if not (math.isfinite(u0) and math.isfinite(u1)):
        return 1
    # Eq. (2): J_ue^T u_e = u2 by Cramer's rule (controllers._common.solve_small)
    j00, j01, j10, j11 = terms[10], terms[11], terms[12], terms[13]
    det = j00 * j11 - j10 * j01
    if det == 0.0 or not math.isfinite(det):
        return 2
    t0 = (j11 * u0 - j10 * u1) / det
    t1 = (j00 * u1 - j01 * u0) / det
    tau_cmd[0], tau_cmd[1] = t0, t1
    saturated = False
    if flags[5]:
        saturated = abs(t0) > fpar[4] or abs(t1) > fpar[5]
        t0 = min(max(t0, -fpar[4]), fpar[4])
        t1 = min(max(t1, -fpar[5]), fpar[5])
    tau[0], tau[1] = t0, t1
    learn = not (saturated and flags[7])                       # anti-windup
    if flags[1]:                                               # BMFLC through Eq. (11b)
        xb0, xb1 = x0, x1
        if flags[3]:
            eb0, eb1 = q_raw[0] - r[0], q_raw[1] - r[1]
            xb0 = (qd_raw[0] - rd[0]) + (K1[0, 0] * eb0 + K1[0, 1] * eb1)
            xb1 = (qd_raw[1] - rd[1]) + (K1[1, 0] * eb0 + K1[1, 1] * eb1)
        if flags[6]:                                           # band-pass, DF-II transposed
            b0, b1, b2, a1, a2 = fpar[7], fpar[8], fpar[9], fpar[10], fpar[11]
            f0 = b0 * xb0 + zi[0, 0]
            zi[0, 0] = (b1 * xb0 - a1 * f0) + zi[0, 1]
            zi[0, 1] = b2 * xb0 - a2 * f0
            f1 = b0 * xb1 + zi[1, 0]
            zi[1, 0] = (b1 * xb1 - a1 * f1) + zi[1, 1]
            zi[1, 1] = b2 * xb1 - a2 * f1
            xb0, xb1 = f0, f1
        if flags[2] and learn:
            rho = fpar[6]
            for j in range(nf):
                if rho != 1.0:
                    W[0, j] *= rho
                    W[0, nf + j] *= rho
                    W[1, j] *= rho
                    W[1, nf + j] *= rho
                W[0, j] -= c_bm * (xb0 * sn[j])
                W[0, nf + j] -= c_bm * (xb0 * cn[j])
                W[1, j] -= c_bm * (xb1 * sn[j])
                W[1, nf + j] -= c_bm * (xb1 * cn[j])
    # Eq. (25) with M2 = M0, C2 = C0 (the known subsystem of Eq. (16b))
    l0, l1 = (e0, e1) if flags[4] else (ed0, ed1)
    b0 = (c00 * x0 + c01 * x1) + (R[0, 0] * x0 + R[0, 1] * x1)
    b1 = (c10 * x0 + c11 * x1) + (R[1, 0] * x0 + R[1, 1] * x1)
    dm = m00 * m11 - m01 * m10
    if dm == 0.0 or not math.isfinite(dm):
        return 3
    zd0 = (K1[0, 0] * l0 + K1[0, 1] * l1) + (m11 * b0 - m01 * b1) / dm
    zd1 = (K1[1, 0] * l0 + K1[1, 1] * l1) + (m00 * b1 - m10 * b0) / dm
    if k >= 2:                                                 # Eq. (26), (24)
        delta_out[0] = cs2 * (q[0] - 2.0 * q_hist[0, 0] + q_hist[1, 0]) - gamma_prev[0] \
            + zd_prev[0]
        delta_out[1] = cs2 * (q[1] - 2.0 * q_hist[0, 1] + q_hist[1, 1]) - gamma_prev[1] \
            + zd_prev[1]
    q_hist[1, 0], q_hist[1, 1] = q_hist[0, 0], q_hist[0, 1]
    q_hist[0, 0], q_hist[0, 1] = q[0], q[1]
    zd_prev[0], zd_prev[1] = zd0, zd1
    gamma_prev[0], gamma_prev[1] = rdd[0], rdd[1]
    u2_out[0], u2_out[1] = u0, u1
    xi_out[0], xi_out[1] = x0, x1
    eps_out[0], eps_out[1] = e0, e1
    zd_out[0], zd_out[1] = zd0, zd1
    u_bm_out[0], u_bm_out[1] = bt0, bt1
    for i in range(p_tilde.size):
        p_hat_out[i] = p_known[i] + p_tilde[i]
    if flags[0] and learn:                                     # Eq. (11b), forward Euler
        v = [0.0] * nr
        for j in range(nr):
            v[j] = y0[j] * x0 + y1[j] * x1                     # J_p xi
        ns = upd.size
        for i in range(ns):
            g = 0.0
            for j in range(ns):
                g += gamma[i, j] * v[upd[j]]
            p_tilde[rows[upd[i]]] -= T * g
        for i in range(ns):                                    # projection onto the bounds
            ip = rows[upd[i]]
            p_tilde[ip] = min(max(p_tilde[ip], p_lo[ip]), p_hi[ip])
    return 0
