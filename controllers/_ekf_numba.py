"""The step of :class:`controllers.ekf.EKFKinematics` as one numba-compiled call: the
finiteness check of y, predict, update (time-varying gain with the Joseph form, or the frozen
gain) and the output ports.

The numpy step of :class:`controllers.ekf.KinematicKF` is the reference. The products here
accumulate as FMA chains (``llvm.fma``: one rounding per multiply-add), in numpy's order of
terms; numpy's own products go through BLAS, whose kernels round as the CPU and library
choose, so the two steps agree to rounding, not to the bit (bitwise where OpenBLAS's dgemm
kernels are FMA chains, as on the development machines). Rounding matters here: one ulp of
the predicted q (about 5e-17 rad) comes back multiplied by the acceleration gain K_qdd
(~1e4) in qdd_hat, ~1e-12 relative; and the gain reaches its floating-point fixed point (where
it freezes) at a sample that depends on the last bits, so two roundings may freeze a few
samples apart (then ~1e-11 relative in qd_hat, measured with one joint).
tests/controllers/test_ekf_numba.py asks 1e-12 before the freeze and 1e-10 after it.

With the gain frozen the update per joint is ``x = F x`` and ``x += K (y - x_0)``: a few
multiply-adds on each of the d <= 3 states.

``state`` holds, as int64: started, has_frozen_gain, freeze_gain, the sample count k and the
sample at which the gain froze (-1: not yet). Return value: 0, or 1 when y is not finite
(nothing is changed then), 2 when the state size d is not 2 or 3 (the two motion models).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from cosim.kernels_numba import fma as _fma

__all__ = ["ekf_step", "STATE"]

#: entries of ``state``
STATE = ("started", "has_frozen_gain", "freeze_gain", "k", "frozen_at")

_a1 = types.float64[::1]
_a2 = types.float64[:, ::1]
_a3 = types.float64[:, :, ::1]
_i1 = types.int64[::1]


@njit(cache=True, inline="always")
def _predict(F, x, i, a, d):
    """(F x_i)_a (numpy: entry (i, a) of x @ F.T)."""
    s = F[a, 0] * x[i, 0]
    for b in range(1, d):
        s = _fma(F[a, b], x[i, b], s)
    return s


@njit(cache=True)
def _covariance(F, P, Q, r, K, i, d, tmp, IKH):
    """P_i = F P_i F^T + Q_i; K_i = P_i H^T / (H P_i H^T + r_i); then the Joseph form
    P_i = (I - K H) P_i (I - K H)^T + r_i K K^T, each product as numpy forms it."""
    for a in range(d):                                  # tmp = F @ P_i
        for b in range(d):
            s = F[a, 0] * P[i, 0, b]
            for c in range(1, d):
                s = _fma(F[a, c], P[i, c, b], s)
            tmp[a, b] = s
    for a in range(d):                                  # P_i = tmp @ F^T + Q_i
        for b in range(d):
            s = tmp[a, 0] * F[b, 0]
            for c in range(1, d):
                s = _fma(tmp[a, c], F[b, c], s)
            P[i, a, b] = s + Q[i, a, b]
    S = P[i, 0, 0] + r[i]
    for a in range(d):
        K[a] = P[i, a, 0] / S
    for a in range(d):
        for b in range(d):
            IKH[a, b] = 1.0 if a == b else 0.0
        IKH[a, 0] -= K[a]
    for a in range(d):                                  # tmp = (I - K H) @ P_i
        for b in range(d):
            s = IKH[a, 0] * P[i, 0, b]
            for c in range(1, d):
                s = _fma(IKH[a, c], P[i, c, b], s)
            tmp[a, b] = s
    for a in range(d):                                  # P_i = tmp @ (I - K H)^T + r K K^T
        for b in range(d):
            s = tmp[a, 0] * IKH[b, 0]
            for c in range(1, d):
                s = _fma(tmp[a, c], IKH[b, c], s)
            P[i, a, b] = s + r[i] * K[a] * K[b]


@njit(types.int64(_a1, _a2, _a3, _a2, _a3, _a1, _a2, _a2, _i1, _a1, _a1, _a1), cache=True)
def ekf_step(y, x, P, F, Q, r, K_prev, K_ss, state, q_hat, qd_hat, qdd_hat):
    n, d = x.shape
    if d != 2 and d != 3:
        return 2
    for i in range(n):
        if not math.isfinite(y[i]):
            return 1
    if state[0] == 0:                                  # first sample: x = (y, 0, 0)
        for i in range(n):
            for a in range(d):
                x[i, a] = 0.0
            x[i, 0] = y[i]
        state[0] = 1
    else:
        state[3] += 1
        frozen = state[1] != 0
        if not frozen:
            k_a = np.empty(d)
            tmp_a, ikh_a = np.empty((d, d)), np.empty((d, d))
        same = True
        for i in range(n):
            xp0 = _predict(F, x, i, 0, d)               # predict: x = F x (d = 2 or 3)
            xp1 = _predict(F, x, i, 1, d)
            xp2 = _predict(F, x, i, 2, d) if d > 2 else 0.0
            innov = y[i] - xp0
            if frozen:
                x[i, 0] = xp0 + K_ss[i, 0] * innov
                x[i, 1] = xp1 + K_ss[i, 1] * innov
                if d > 2:
                    x[i, 2] = xp2 + K_ss[i, 2] * innov
                continue
            _covariance(F, P, Q, r, k_a, i, d, tmp_a, ikh_a)
            x[i, 0] = xp0 + k_a[0] * innov
            x[i, 1] = xp1 + k_a[1] * innov
            if d > 2:
                x[i, 2] = xp2 + k_a[2] * innov
            for a in range(d):
                if k_a[a] != K_prev[i, a]:
                    same = False
                K_prev[i, a] = k_a[a]
        if not frozen and state[2] and same:           # converged: freeze the gain
            for i in range(n):
                for a in range(d):
                    K_ss[i, a] = K_prev[i, a]
            state[1] = 1
            state[4] = state[3]
    for i in range(n):
        q_hat[i] = x[i, 0]
        qd_hat[i] = x[i, 1]
        if d > 2:
            qdd_hat[i] = x[i, 2]
    return 0
