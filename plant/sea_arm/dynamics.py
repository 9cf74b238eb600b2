"""The SEA arm plant stepped in minimal coordinates: the one description that numba runs in
Python and that fmus/kernel_c.py translates to C for the ``sea_arm_plant_native`` FMU.

Equations (paper B), on the state x = (q, qd, theta, thetad), n active joints, J0 locked:

    M(q) qdd + C(q, qd) qd + g(q) = K (theta - q) + d_s (thetad - qd) - f(q, qd) + tau   (1)
    B thetadd + K (theta - q) + d_s (thetad - qd) = u                                    (2)

M, C, g come from the chain kernel (plant/sea_arm/kernels.py, the numba twin of
:class:`plant.sea_arm.model.SeaArmModel`); tau = tau_e + tau_dist; f is the connector law of
plant/sea_arm/exudyn_model.py on each active joint: Table II friction, Eq. (14) under the odd
reading, a tanh(qd / v_s) + b qd + c qd |qd|, set to zero where it would push along the motion,
plus the range-of-motion stops k_s (q - limit) + d_stop qd beyond a limit (:func:`joint_law`).

Integrator: a two-stage singly diagonally implicit Runge-Kutta method, L-stable and stiffly
accurate, of order 2 (Alexander 1977; gamma = 1 - sqrt(2)/2), at sub-steps of at most
``max_step_s`` inside each communication step, the inputs held. Why implicit, and why this one:

* the regularized friction is stiff: J4's Coulomb level over v_s is 6.136 / 0.005 = 1227
  N.m.s/rad against link inertias of 0.05-0.6 kg.m2, eigenvalues of M^-1 df/dqd up to about
  2.5e4 1/s, so explicit RK4 would need sub-steps below 0.11 ms just to stay stable (in the
  prototype it was 6e-4 rad off at 0.125 ms and converged only at 0.03 ms, 130 evaluations
  of the chain terms per millisecond against about 9 here);
* the stiffness sits in a strong nonlinearity (tanh over +-0.005 rad/s): a linearly implicit
  (Rosenbrock/W) method, which linearizes once per step, lost accuracy and at 1 ms diverged in
  the prototype; each stage is therefore solved to convergence by Newton's method;
* L-stability damps the stiff friction transient in one step instead of letting it ring (the
  trapezoidal rule and implicit midpoint are only A-stable), and stiff accuracy (the last
  stage is the step's result) keeps that on the stuck joints; the fast SEA mode,
  sqrt(K (1/B + 1/M_eff)) = 65-160 rad/s, is resolved by the sub-steps (omega h = 0.08 at the
  default 0.5 ms), where the method's error is second order (tests/fmus/
  test_sea_arm_native_fmu.py fits the slope and compares with scipy's Radau and Exudyn);
* each stage's Newton system is small: with q = q_b + a v and theta, thetad eliminated
  (linear, per joint), it is n equations in the link velocities v with the matrix
  M + diag(s B / beta + a^2 df/dq + a df/dqd), s = a^2 K + a d_s, beta = B + s, a = gamma h,
  symmetric positive definite for these inertias (solved by Cholesky). M(q) and the smooth
  terms tau - C qd - g (the chain kernel, the expensive part) are evaluated at the latest
  iterate and held while Newton converges on the cheap stiff part (springs, dampers,
  friction, stops), backtracking on the residual norm; the kernel is then evaluated again at
  the solution until a Newton correction with fresh terms is below the tolerance. A sub-step
  whose Newton does not converge is split in halves (down to 1/64) and retried from its start.

Every kernel returns 0, or a status: 1 Newton did not converge, 2 a stage matrix was not
positive definite.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kernels import terms

#: columns of the per-joint parameter table ``jp`` (n, JP_COLUMNS), active joints in port order
JP_K, JP_DS, JP_B, JP_FA, JP_FB, JP_FC, JP_LO, JP_HI = range(8)
JP_COLUMNS = 8
#: SDIRK2 (Alexander 1977): gamma = 1 - sqrt(2) / 2
GAMMA = 1.0 - math.sqrt(2.0) / 2.0
#: a sub-step is split at most 6 times (into 64 pieces) before the step fails
MAX_SPLITS = 6
NEWTON_MAX = 40
#: evaluations of the smooth terms per stage (at the predictor, then at the solution): the
#: stage error of holding them is about (a |d nl / d v| / M)^k of the predictor's, 3e-4 per
#: evaluation at 1 ms, so two leave it far below the method's own error (the tests compare
#: with 12)
OUTER_ITERATIONS = 2


def work_size(n: int) -> int:
    """Scratch floats of :func:`advance` (and of the other kernels) for n joints."""
    return 30 * n * n + 60 * n + n * n * n + 3 * n * (9 + 3 * n) + 64


@njit(cache=True)
def joint_law(a, b, c, v_s, lo, hi, k_s, d_s, u, v):
    """(f, df/du, df/dv) of one active joint's connector at angle u and velocity v; the link
    feels -f (plant/sea_arm/exudyn_model.py, _coordinate_force)."""
    t = math.tanh(v / v_s)
    f = a * t + b * v + c * v * abs(v)                     # Eq. (14), Table II
    f_v = a * (1.0 - t * t) / v_s + b + 2.0 * c * abs(v)
    if f * v < 0.0:                                        # never along the motion
        f = 0.0
        f_v = 0.0
    f_u = 0.0
    if u > hi:                                             # stops beyond the range of motion
        f += k_s * (u - hi) + d_s * v
        f_u = k_s
        f_v += d_s
    elif u < lo:
        f += k_s * (u - lo) + d_s * v
        f_u = k_s
        f_v += d_s
    return f, f_u, f_v


@njit(cache=True)
def smooth_terms(axis, transform, offset, base, mass, com, inertia, gravity, x, tau, M, nl,
                 work):
    """M(q) (n, n) and nl = tau - C(q, qd) qd - g(q) (n) at the state x; work: scratch."""
    n = tau.shape[0]
    q = x[0:n]
    qd = x[n:2 * n]
    cm = work[0:n * n].reshape((n, n))
    g = work[n * n:n * n + n]
    terms(axis, transform, offset, base, mass, com, inertia, gravity, q, qd, M, cm, g,
          work[n * n + n:], True)
    for i in range(n):
        acc = tau[i] - g[i]
        for j in range(n):
            acc -= cm[i, j] * qd[j]
        nl[i] = acc


@njit(cache=True)
def cholesky_solve(A, b, n):
    """Solves A x = b in place (A becomes its Cholesky factor, b the solution) for a symmetric
    positive definite A (n, n); returns 2 if A is not positive definite, else 0."""
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return 2
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            acc = A[i, j]
            for k in range(j):
                acc -= A[i, k] * A[j, k]
            A[i, j] = acc / d
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= A[i, k] * b[k]
        b[i] = acc / A[i, i]
    for ii in range(n):
        i = n - 1 - ii
        acc = b[i]
        for k in range(i + 1, n):
            acc -= A[k, i] * b[k]
        b[i] = acc / A[i, i]
    return 0


@njit(cache=True)
def derivative(axis, transform, offset, base, mass, com, inertia, gravity, jp, v_s, k_s, d_s,
               x, u, tau, xdot, work):
    """xdot (4n) = d/dt (q, qd, theta, thetad) of Eq. (1)-(2) with the joint law, for the
    applied motor torques u (n) and link torques tau (n); returns 0 or 2 (M not positive
    definite)."""
    n = tau.shape[0]
    M = work[0:n * n].reshape((n, n))
    nl = work[n * n:n * n + n]
    r = work[n * n + n:n * n + 2 * n]
    smooth_terms(axis, transform, offset, base, mass, com, inertia, gravity, x, tau, M, nl,
                 work[n * n + 2 * n:])
    for i in range(n):
        q, qd, th, thd = x[i], x[n + i], x[2 * n + i], x[3 * n + i]
        f, f_u, f_v = joint_law(jp[i, JP_FA], jp[i, JP_FB], jp[i, JP_FC], v_s, jp[i, JP_LO],
                                jp[i, JP_HI], k_s, d_s, q, qd)
        spring = jp[i, JP_K] * (th - q) + jp[i, JP_DS] * (thd - qd)
        r[i] = spring - f + nl[i]                                        # Eq. (1)
        xdot[i] = qd
        xdot[2 * n + i] = thd
        xdot[3 * n + i] = (u[i] - spring) / jp[i, JP_B]                  # Eq. (2)
    bad = cholesky_solve(M, r, n)
    for i in range(n):
        xdot[n + i] = r[i]
    return bad


@njit(cache=True)
def _link_residual(jp, v_s, k_s, d_s, a, base, v, u, M, nl, res, jac, n):
    """The stage equation in the link velocities v with M and nl held: res = M (v - v_b)
    - a (S(v) - f(q_b + a v, v) + nl), jac = d res / d v (see the module docstring); returns
    the squared norm of res."""
    norm = 0.0
    for i in range(n):
        k, ds, bb = jp[i, JP_K], jp[i, JP_DS], jp[i, JP_B]
        qb, thb, wb = base[i], base[2 * n + i], base[3 * n + i]
        s = a * a * k + a * ds
        beta = bb + s
        gap = thb - qb
        slip = (bb * (wb - v[i]) + a * (u[i] - k * gap)) / beta           # w - v
        spring = k * gap + (s / a) * slip
        f, f_u, f_v = joint_law(jp[i, JP_FA], jp[i, JP_FB], jp[i, JP_FC], v_s, jp[i, JP_LO],
                                jp[i, JP_HI], k_s, d_s, qb + a * v[i], v[i])
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * (v[j] - base[n + j])
            jac[i, j] = M[i, j]
        res[i] = acc - a * (spring - f + nl[i])
        jac[i, i] += s * bb / beta + a * a * f_u + a * f_v
        norm += res[i] * res[i]
    return norm


@njit(cache=True)
def _stage(chain_axis, transform, offset, base_offset, mass, com, inertia, gravity, jp, v_s,
           k_s, d_s, a, base, y, u, tau, tol, outer_max, work):
    """Solves the stage equation y = base + a F(y) in place (y holds the start guess), with at
    most ``outer_max`` evaluations of the smooth terms; returns 0, 1 (Newton did not
    converge) or 2 (a matrix not positive definite)."""
    n = tau.shape[0]
    M = work[0:n * n].reshape((n, n))
    jac = work[n * n:2 * n * n].reshape((n, n))
    nl = work[2 * n * n:2 * n * n + n]
    res = work[2 * n * n + n:2 * n * n + 2 * n]
    dv = work[2 * n * n + 2 * n:2 * n * n + 3 * n]
    v = work[2 * n * n + 3 * n:2 * n * n + 4 * n]
    trial = work[2 * n * n + 4 * n:2 * n * n + 5 * n]
    rest = work[2 * n * n + 5 * n:]
    for i in range(n):
        v[i] = y[n + i]
    for outer in range(outer_max):
        smooth_terms(chain_axis, transform, offset, base_offset, mass, com, inertia, gravity,
                     y, tau, M, nl, rest)
        converged = False
        for _it in range(NEWTON_MAX):
            norm = _link_residual(jp, v_s, k_s, d_s, a, base, v, u, M, nl, res, jac, n)
            for i in range(n):
                dv[i] = -res[i]
            if cholesky_solve(jac, dv, n):
                return 2
            small = True
            for i in range(n):
                if abs(dv[i]) > tol * (1.0 + abs(v[i])):
                    small = False
            if small:
                for i in range(n):
                    v[i] += dv[i]
                converged = True
                break
            lam = 1.0                                  # backtracking on |res|^2
            for _back in range(30):
                for i in range(n):
                    trial[i] = v[i] + lam * dv[i]
                if _link_residual(jp, v_s, k_s, d_s, a, base, trial, u, M, nl, res, jac,
                                  n) <= (1.0 - 1e-4 * lam) * norm:
                    break
                lam *= 0.5
            for i in range(n):
                v[i] = trial[i]
        if not converged:
            return 1
        for i in range(n):                               # recover the rest of the stage
            k, ds, bb = jp[i, JP_K], jp[i, JP_DS], jp[i, JP_B]
            qb, thb, wb = base[i], base[2 * n + i], base[3 * n + i]
            s = a * a * k + a * ds
            w = (bb * wb + a * (u[i] - k * (thb - qb)) + s * v[i]) / (bb + s)
            y[i] = qb + a * v[i]
            y[n + i] = v[i]
            y[2 * n + i] = thb + a * w
            y[3 * n + i] = w
        if _it == 0 and outer > 0:
            break                     # fresh smooth terms moved v by less than the tolerance
    return 0


@njit(cache=True)
def sdirk_step(axis, transform, offset, base, mass, com, inertia, gravity, jp, v_s, k_s, d_s,
               x, slope, u, tau, h, tol, outer_max, work):
    """One step of the two-stage SDIRK method (module docstring) from x, in place. ``slope``
    is F(x) on entry (the first stage's predictor) and the second stage's slope on exit
    (F at the new x, for the next step's predictor)."""
    n = tau.shape[0]
    m = 4 * n
    y1 = work[0:m]
    y2 = work[m:2 * m]
    bs = work[2 * m:3 * m]
    rest = work[3 * m:]
    a = GAMMA * h
    for i in range(m):
        bs[i] = x[i]
        y1[i] = x[i] + a * slope[i]                     # predictor: explicit Euler to a
    bad = _stage(axis, transform, offset, base, mass, com, inertia, gravity, jp, v_s, k_s,
                 d_s, a, bs, y1, u, tau, tol, outer_max, rest)
    if bad:
        return bad
    for i in range(m):
        k1 = (y1[i] - x[i]) / a                         # F(Y1) from the stage equation
        bs[i] = x[i] + (1.0 - GAMMA) * h * k1
        y2[i] = x[i] + h * k1                           # predictor: extrapolate
    bad = _stage(axis, transform, offset, base, mass, com, inertia, gravity, jp, v_s, k_s,
                 d_s, a, bs, y2, u, tau, tol, outer_max, rest)
    if bad:
        return bad
    for i in range(m):
        slope[i] = (y2[i] - bs[i]) / a                  # F(Y2) from the stage equation
        x[i] = y2[i]                                    # stiffly accurate: y_n+1 = Y2
    return 0


@njit(cache=True)
def advance(axis, transform, offset, base, mass, com, inertia, gravity, jp, v_s, k_s, d_s,
            x, u, tau, h, n_sub, tol, outer_max, work):
    """Advances x (4n) by h in n_sub equal sub-steps with the inputs held (u already limited);
    a failing sub-step is split in halves, at most MAX_SPLITS times. Returns 0 or the status
    of the last failure."""
    n = tau.shape[0]
    m = 4 * n
    start = work[0:m]
    slope = work[m:2 * m]
    start_slope = work[2 * m:3 * m]
    rest = work[3 * m:]
    bad = derivative(axis, transform, offset, base, mass, com, inertia, gravity, jp, v_s,
                     k_s, d_s, x, u, tau, slope, rest)
    if bad:
        return bad
    dt = h / n_sub
    for _j in range(n_sub):
        for i in range(m):
            start[i] = x[i]
            start_slope[i] = slope[i]
        pieces = 1
        for _split in range(MAX_SPLITS + 1):
            bad = 0
            for _p in range(pieces):
                bad = sdirk_step(axis, transform, offset, base, mass, com, inertia, gravity,
                                 jp, v_s, k_s, d_s, x, slope, u, tau, dt / pieces, tol,
                                 outer_max, rest)
                if bad:
                    break
            if not bad:
                break
            for i in range(m):
                x[i] = start[i]
                slope[i] = start_slope[i]
            pieces *= 2
        if bad:
            return bad
    return 0


def scratch(n: int) -> np.ndarray:
    """A scratch array for the kernels of n joints."""
    return np.empty(work_size(n))
