"""numba kernel: the MPC QP of planners/_mpc_qp.py solved by a structured primal-dual
interior-point method (Mehrotra predictor-corrector) whose Newton systems are solved by a
Riccati recursion over the horizon, as HPIPM does: O(N (2n+1)^3) per iteration instead of a
sparse LDL of the whole KKT matrix.

Data: the decision vector z = [x_1 .. x_N, u_0 .. u_(N-1), eps_1 .. eps_N] and the inequality
rows ``coef1 z[pos1] + coef2 z[pos2] <= h`` (pos2 = -1: one variable) are those of
:class:`planners._mpc_qp.QPData`; the dynamics ``x_(i+1) = A x_i + B u_i + c``
(Eq. (10)-(12), ``A = [[1, 0, dt g^T], [0, I, dt I], [0, 0, I]]``, ``B = [0; 0; dt I]``,
``c = [d_s, 0, 0]``) are applied by stage; the cost is ``1/2 z^T diag(Hd) z + f^T z``
(Eq. (13)).

Method
------
* Start: u = 0 rolled forward (so the iterate satisfies the dynamics exactly from then on),
  slacks ``t = max(h - G z, 1)``, multipliers at the size of the cost gradient (lambda = 1
  stalls: the first steps are blocked and mu grows to 1e10 before it falls).
* Newton direction: an equality-constrained QP in dz with the homogeneous dynamics. The
  barrier terms ``D = lambda / t`` are diagonal per variable except the soft rows
  ``s_i - eps_i <= s_safe``, which couple s_i and eps_i; eps_i is eliminated per stage onto s_i
  as ``Dc De / (Dc + De)`` (not ``Q_s + Dc - Dc^2 / (Dc + De)``, which cancels once the soft
  bound is active and made H_uu indefinite at tight tolerances). What is left is an LQR
  problem with diagonal stage weights: backward Riccati recursion, forward pass. Predictor and
  corrector share the factorization.
* Step: 0.995 of the largest that keeps t and lambda positive.
* Stop when the gap ``t^T lambda <= tol max(1, |cost|)``, the inequality residual
  ``<= tol (1 + max |h|)`` and the dual residual (the u- and eps-gradient of the Lagrangian
  after the costates are eliminated by the adjoint recursion) ``<= tol`` times the size of the
  cost gradient and of the multipliers.

Status: 1 solved; 4 almost solved (an iterate met the gap and residual tests with the dual
residual only within 1e-6, then 5 more iterations, the iteration limit or a numerical failure
followed: that iterate is returned; at tol 1e-13 the dual residual stalls at rounding level
in about 1 case of 5); 2 iteration limit (what an infeasible problem gives); 3 numerical
failure.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _roll(x, u, g, dt, c0, n, out):  # noqa: ANN001, ANN202
    """out = A x + B u + c, c = [c0, 0, 0] (Eq. (10)-(12))."""
    acc = 0.0
    for j in range(n):
        acc += g[j] * x[1 + n + j]
    out[0] = x[0] + dt * acc + c0
    for j in range(n):
        out[1 + j] = x[1 + j] + dt * x[1 + n + j]
        out[1 + n + j] = x[1 + n + j] + dt * u[j]


@njit(cache=True)
def _at(p, g, dt, n, out):  # noqa: ANN001, ANN202
    """out = A^T p."""
    out[0] = p[0]
    for j in range(n):
        out[1 + j] = p[1 + j]
        out[1 + n + j] = dt * g[j] * p[0] + dt * p[1 + j] + p[1 + n + j]


@njit(cache=True)
def _gz(z, pos1, coef1, pos2, coef2, out):  # noqa: ANN001, ANN202
    for r in range(pos1.size):
        v = coef1[r] * z[pos1[r]]
        if pos2[r] >= 0:
            v += coef2[r] * z[pos2[r]]
        out[r] = v


@njit(cache=True)
def _gtw(w, pos1, coef1, pos2, coef2, out):  # noqa: ANN001, ANN202
    """out += G^T w."""
    for r in range(pos1.size):
        out[pos1[r]] += coef1[r] * w[r]
        if pos2[r] >= 0:
            out[pos2[r]] += coef2[r] * w[r]


@njit(cache=True)
def _apply_A(Mx, g, dt, n, out):  # noqa: ANN001, ANN202
    """out = Mx A (Mx: (rows, nx)); A = I + dt E, E[0, v_j] = g_j, E[q_j, v_j] = 1."""
    rows = Mx.shape[0]
    for r in range(rows):
        for c in range(Mx.shape[1]):
            out[r, c] = Mx[r, c]
        for j in range(n):
            out[r, 1 + n + j] += dt * (g[j] * Mx[r, 0] + Mx[r, 1 + j])


@njit(cache=True)
def _apply_At(Mx, g, dt, n, out):  # noqa: ANN001, ANN202
    """out = A^T Mx (Mx: (nx, cols)): rows v_j gain dt (g_j Mx[0] + Mx[q_j])."""
    for r in range(Mx.shape[0]):
        for c in range(Mx.shape[1]):
            out[r, c] = Mx[r, c]
    for j in range(n):
        for c in range(Mx.shape[1]):
            out[1 + n + j, c] += dt * (g[j] * Mx[0, c] + Mx[1 + j, c])


@njit(cache=True)
def _chol(Aa, L):  # noqa: ANN001, ANN202
    """L L^T = Aa (small, dense); False when a pivot is not positive."""
    m = Aa.shape[0]
    for i in range(m):
        for j in range(i + 1):
            acc = Aa[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return False
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
        for j in range(i + 1, m):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def _chol_solve(L, y):  # noqa: ANN001, ANN202
    """y <- (L L^T)^-1 y in place (L lower triangular, small)."""
    m = y.size
    for i in range(m):
        acc = y[i]
        for j in range(i):
            acc -= L[i, j] * y[j]
        y[i] = acc / L[i, i]
    for i in range(m - 1, -1, -1):
        acc = y[i]
        for j in range(i + 1, m):
            acc -= L[j, i] * y[j]
        y[i] = acc / L[i, i]


@njit(cache=True)
def _newton(t, lam, rp, rc, grad, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, dz, dt_, dl,
            work, store):  # noqa: ANN001, ANN202
    """The Newton direction for complementarity residual ``rc`` into dz, dt_, dl. ``work``
    holds the factorization (recomputed when ``store``). False: a pivot failed."""
    nx = 2 * n + 1
    iu0, ie0 = N * nx, N * nx + N * n
    H, b, Hse, w, P, PA, AtPA, Hux, Luu, Kst, p, tmp, k, xp, xn = work
    M = pos1.size
    for r in range(M):
        w[r] = -(lam[r] * rp[r] - rc[r]) / t[r]
    for v in range(dz.size):
        b[v] = -grad[v]
    _gtw(w, pos1, coef1, pos2, coef2, b)
    if store:
        for v in range(dz.size):
            H[v] = Hd[v]
        Hse[:] = 0.0
        for r in range(M):
            D = lam[r] / t[r]
            if pos2[r] < 0:
                H[pos1[r]] += D
            else:                                 # a soft row (coefficients +-1): s and eps
                Hse[pos2[r] - ie0] += coef1[r] * coef2[r] * D
        for i in range(N):
            # eliminate eps_i onto s_i: H_ss - Hse^2 / H_ee with H_ee = Dc + De, written as
            # Dc De / (Dc + De) so that it does not cancel when Dc is large (an active bound)
            Dc = abs(Hse[i])
            De = H[ie0 + i]
            H[ie0 + i] = Dc + De
            H[i * nx] += Dc * De / (Dc + De)
    for i in range(N):
        b[i * nx] -= Hse[i] * b[ie0 + i] / H[ie0 + i]
    # backward Riccati recursion; stage i has u_i and the value function (P, p) of x_(i+1)
    for r in range(nx):
        p[r] = -b[(N - 1) * nx + r]
    if store:
        P[:, :] = 0.0
        for r in range(nx):
            P[r, r] = H[(N - 1) * nx + r]
    for i in range(N - 1, -1, -1):
        if store:
            _apply_A(P, g, dt, n, PA)                              # P A
            for a in range(n):
                for c in range(nx):
                    Hux[i, a, c] = dt * PA[1 + n + a, c]           # B^T P A
                for c in range(n):
                    tmp[c] = dt * dt * P[1 + n + a, 1 + n + c]     # B^T P B
                for c in range(n):
                    Kst[i, a, c] = tmp[c]                          # scratch for H_uu
                Kst[i, a, a] += H[iu0 + i * n + a]
            if not _chol(Kst[i, :, :n], Luu[i]):
                return False
            for c in range(nx):                                    # K = -H_uu^-1 H_ux
                for a in range(n):
                    tmp[a] = Hux[i, a, c]
                _chol_solve(Luu[i], tmp[:n])
                for a in range(n):
                    Kst[i, a, c] = -tmp[a]
        for a in range(n):                                         # k = -H_uu^-1 h_u
            k[i, a] = b[iu0 + i * n + a] - dt * p[1 + n + a]
        _chol_solve(Luu[i], k[i])
        if i >= 1:
            _at(p, g, dt, n, tmp)
            for r in range(nx):
                acc = tmp[r] - b[(i - 1) * nx + r]
                for a in range(n):
                    acc += Hux[i, a, r] * k[i, a]
                p[r] = acc
            if store:                                              # P <- Q + A^T P A + H_ux^T K
                _apply_At(PA, g, dt, n, AtPA)
                for r in range(nx):
                    for c in range(r, nx):
                        acc = AtPA[r, c]
                        for a in range(n):
                            acc += Hux[i, a, r] * Kst[i, a, c]
                        P[r, c] = acc
                        P[c, r] = acc
                    P[r, r] += H[(i - 1) * nx + r]
    # forward pass from dx_0 = 0
    xp[:] = 0.0
    for i in range(N):
        for a in range(n):
            acc = k[i, a]
            for c in range(nx):
                acc += Kst[i, a, c] * xp[c]
            dz[iu0 + i * n + a] = acc
        _roll(xp, dz[iu0 + i * n:iu0 + (i + 1) * n], g, dt, 0.0, n, xn)
        for r in range(nx):
            dz[i * nx + r] = xn[r]
            xp[r] = xn[r]
    for i in range(N):
        dz[ie0 + i] = (b[ie0 + i] - Hse[i] * dz[i * nx]) / H[ie0 + i]
    _gz(dz, pos1, coef1, pos2, coef2, dt_)
    for r in range(M):
        dt_[r] = -rp[r] - dt_[r]
        dl[r] = -(rc[r] + lam[r] * dt_[r]) / t[r]
    return True


@njit(cache=True)
def _max_step(t, dt_, lam, dl):  # noqa: ANN001, ANN202
    alpha = 1.0
    for r in range(t.size):
        if dt_[r] < 0.0:
            alpha = min(alpha, -t[r] / dt_[r])
        if dl[r] < 0.0:
            alpha = min(alpha, -lam[r] / dl[r])
    return alpha


@njit(cache=True)
def solve_qp(x0, g, d_s, f, h, Hd, pos1, coef1, pos2, coef2, dt, N, n, tol, max_iter,
             z):  # noqa: ANN001, ANN201
    """Solve the QP; ``z`` receives the solution. Returns (status, iterations)."""
    nx = 2 * n + 1
    iu0, ie0 = N * nx, N * nx + N * n
    nv = z.size
    M = pos1.size
    # initial point: u = 0 rolled forward, eps 1 above the score's violation
    z[:] = 0.0
    xprev = x0.copy()
    xn = np.empty(nx)
    zero_u = np.zeros(n)
    for i in range(N):
        _roll(xprev, zero_u, g, dt, d_s, n, xn)
        z[i * nx:(i + 1) * nx] = xn
        xprev[:] = xn
    gz = np.empty(M)
    _gz(z, pos1, coef1, pos2, coef2, gz)
    for r in range(M):                      # eps enters only the soft rows: raise it there
        if pos2[r] >= 0 and h[r] - gz[r] < 1.0:
            z[pos2[r]] = max(z[pos2[r]], gz[r] - h[r] + 1.0)
    z[ie0:] = np.maximum(z[ie0:], 1.0)
    _gz(z, pos1, coef1, pos2, coef2, gz)
    t = np.maximum(h - gz, 1.0)
    lam0 = 1.0                                 # multipliers on the scale of the cost gradient
    for v in range(nv):
        lam0 = max(lam0, abs(Hd[v] * z[v] + f[v]))
    lam = np.full(M, lam0)
    work = (np.empty(nv), np.empty(nv), np.empty(N), np.empty(M), np.empty((nx, nx)),
            np.empty((nx, nx)), np.empty((nx, nx)), np.empty((N, n, nx)), np.empty((N, n, n)),
            np.empty((N, n, nx)), np.empty(nx), np.empty(nx), np.empty((N, n)), np.empty(nx),
            np.empty(nx))
    grad = np.empty(nv)
    rp = np.empty(M)
    rc = np.empty(M)
    dz = np.empty(nv)
    dta = np.empty(M)
    dla = np.empty(M)
    dtc = np.empty(M)
    dlc = np.empty(M)
    pi = np.empty(nx)
    pin = np.empty(nx)
    hmax = 0.0
    for r in range(M):
        hmax = max(hmax, abs(h[r]))
    almost = False
    almost_at = 0
    z_almost = np.empty(nv)
    it = 0
    for it in range(1, max_iter + 1):
        cost = 0.0
        scale = 1.0
        for v in range(nv):
            grad[v] = Hd[v] * z[v] + f[v]
            cost += (0.5 * Hd[v] * z[v] + f[v]) * z[v]
            scale = max(scale, abs(grad[v]))
        for r in range(M):                       # the multipliers' terms set the rounding floor
            scale = max(scale, lam[r])
        _gtw(lam, pos1, coef1, pos2, coef2, grad)
        _gz(z, pos1, coef1, pos2, coef2, gz)
        mu = 0.0
        rpmax = 0.0
        for r in range(M):
            rp[r] = gz[r] + t[r] - h[r]
            rpmax = max(rpmax, abs(rp[r]))
            mu += t[r] * lam[r]
        mu /= M
        # dual residual: costates by the adjoint recursion, then the u- and eps-gradients
        rd = 0.0
        for r in range(nx):
            pi[r] = -grad[(N - 1) * nx + r]
        for i in range(N - 1, -1, -1):
            for a in range(n):
                rd = max(rd, abs(grad[iu0 + i * n + a] - dt * pi[1 + n + a]))
            rd = max(rd, abs(grad[ie0 + i]))
            if i >= 1:
                _at(pi, g, dt, n, pin)
                for r in range(nx):
                    pi[r] = pin[r] - grad[(i - 1) * nx + r]
        if not (np.isfinite(mu) and np.isfinite(rd) and np.isfinite(rpmax)):
            return _fallback(almost, z, z_almost, 3), it
        gap_ok = mu * M <= tol * max(1.0, abs(cost)) and rpmax <= tol * (1.0 + hmax)
        if gap_ok and rd <= tol * scale:
            return 1, it
        if gap_ok and rd <= 1e-6 * scale and not almost:           # keep a reduced solution
            almost = True
            almost_at = it
            z_almost[:] = z
        if almost and it - almost_at >= 5:          # the dual residual stalls at rounding level
            return _fallback(almost, z, z_almost, 2), it
        for r in range(M):                                          # predictor (affine)
            rc[r] = t[r] * lam[r]
        if not _newton(t, lam, rp, rc, grad, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, dz,
                       dta, dla, work, True):
            return _fallback(almost, z, z_almost, 3), it
        alpha = _max_step(t, dta, lam, dla)
        mu_aff = 0.0
        for r in range(M):
            mu_aff += (t[r] + alpha * dta[r]) * (lam[r] + alpha * dla[r])
        sigma = (mu_aff / M / mu) ** 3
        for r in range(M):                                          # corrector
            rc[r] = t[r] * lam[r] + dta[r] * dla[r] - sigma * mu
        _newton(t, lam, rp, rc, grad, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, dz, dtc, dlc,
                work, False)
        step = min(1.0, 0.995 * _max_step(t, dtc, lam, dlc))
        for v in range(nv):
            z[v] += step * dz[v]
        for r in range(M):
            t[r] += step * dtc[r]
            lam[r] += step * dlc[r]
    return _fallback(almost, z, z_almost, 2), it


@njit(cache=True)
def _fallback(almost, z, z_almost, status):  # noqa: ANN001, ANN202
    """Without convergence: the kept reduced-accuracy solution (status 4) or ``status``."""
    if almost:
        z[:] = z_almost
        return 4
    return status
