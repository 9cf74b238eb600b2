"""numba kernel: the MPC QP of planners/_mpc_qp.py solved by a structured primal-dual
interior-point method (Mehrotra predictor-corrector) whose Newton systems are solved by a
Riccati recursion over the horizon, as HPIPM does (O(N (2n+1)^3) per iteration instead of a
sparse LDL of the whole KKT matrix), finished by an active-set polish that is accepted only
when it passes the KKT conditions.

Data: the decision vector z = [x_1 .. x_N, u_0 .. u_(N-1), eps_1 .. eps_N] and the inequality
rows ``coef1 z[pos1] + coef2 z[pos2] <= h`` (pos2 = -1: one variable) are those of
:class:`planners._mpc_qp.QPData`; the dynamics ``x_(i+1) = A x_i + B u_i + c``
(Eq. (10)-(12), ``A = [[1, 0, dt g^T], [0, I, dt I], [0, 0, I]]``, ``B = [0; 0; dt I]``,
``c = [d_s, 0, 0]``) are applied by stage; the cost is ``1/2 z^T diag(Hd) z + f^T z``
(Eq. (13)). :func:`prepare` writes the per-solve entries of f and h (WY, s_safe).

Method
------
* Start: u = 0 rolled forward (the iterate then satisfies the dynamics exactly), slacks
  ``t = max(h - G z, 1)``, multipliers at the size of the cost gradient.
* Newton direction (:func:`_factor`, :func:`_solve`): an equality-constrained QP in dz with
  the homogeneous dynamics and the diagonal weights ``Hd + G^T D G``. D is diagonal per
  variable except the soft rows ``s_i - eps_i <= s_safe``, which couple s_i and eps_i; eps_i
  is eliminated per stage onto s_i as ``Dc De / (Dc + De)`` (``Q_s + Dc - Dc^2 / (Dc + De)``
  cancels once the soft bound is active). What is left is an LQR problem: backward Riccati
  recursion (``P <- Q + A^T P A - Y^T Y`` with ``Y = L^-1 B^T P A``, ``L L^T = R + B^T P B``),
  forward pass. Predictor and corrector share the factorization.
* Polish (:func:`_polish`): once the gap is below ``POLISH_GAP`` relative to the cost, and
  whenever the guessed active set (the rows with ``lambda > t``) has changed since the last
  try, the equality-constrained QP on that set is solved by the method of multipliers on the
  same Riccati recursion (penalty ``1/POLISH_DELTA``; ``POLISH_ROUNDS`` rounds, each one
  back/forward pass on one factorization). The result is kept when the inactive rows hold
  and the active ones are met to ``POLISH_PTOL (1 + max |h|)`` and no multiplier is below
  ``-POLISH_DTOL``: these are the QP's KKT conditions (stationarity holds by construction),
  so the result is its solution to rounding. Otherwise the violated rows join the set and the
  negative multipliers leave it, up to ``POLISH_FIXES`` times (bounds active with multipliers
  near 1e-5 are common in the episode), then the interior-point iterations go on.
  Why: R = 1e-2 against Q = 1e3 makes the cost flat along U, so the interior-point iterate
  stopped on its gap at tol 1e-8 (relative to a cost of order 1e5) was up to 0.09 rad/s^2 off
  on an episode's solves; polished, 3e-10 (tests/planners/test_mpc_closed_loop.py). The
  polish also ends the iterations earlier (measured on an episode: 7.5 iterations on
  average instead of 9.9).
* Step: 0.995 of the largest that keeps t and lambda positive.
* Without an accepted polish the method stops as a plain interior-point method
  ``POLISH_EXTRA`` iterations after the gap ``t^T lambda <= tol max(1, |cost|)``, the
  inequality residual ``<= tol (1 + max |h|)`` and the dual residual (u- and eps-gradient of
  the Lagrangian after the costates are eliminated by the adjoint recursion) ``<= tol``
  times the size of the cost gradient and multipliers first held.

Returns the status, the interior-point iterations and the polish's factorizations. Status:
1 solved (polished, or the interior-point test); 4 almost solved (an iterate met the
gap and residual tests with the dual residual only within 1e-6, then 5 more iterations, the
iteration limit or a numerical failure followed: that iterate is returned); 2 iteration limit
(what an infeasible problem gives); 3 numerical failure.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: relative gap below which the active-set polish is tried
POLISH_GAP = 1e-4
#: penalty 1/delta of the polish's method of multipliers, and its rounds
POLISH_DELTA = 1e-7
POLISH_ROUNDS = 3
#: active-set corrections of one polish attempt
POLISH_FIXES = 2
#: iterations past the interior-point test at tol that still look for an accepted polish
POLISH_EXTRA = 5
#: the polish's acceptance: rows within POLISH_PTOL (1 + max |h|), multipliers >= -POLISH_DTOL
POLISH_PTOL = 1e-10
POLISH_DTOL = 1e-7


@njit(cache=True)
def prepare(WY, s_safe, soft_rows, f, h):  # noqa: ANN001, ANN201
    """The per-solve data: f's state part = -2 WY^T (Eq. (13)), h of the soft rows = s_safe."""
    n2, N = WY.shape
    nx = n2 + 1
    for i in range(N):
        for r in range(n2):
            f[i * nx + 1 + r] = -2.0 * WY[r, i]
    for r in soft_rows:
        h[r] = s_safe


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
def _roll_out(x0, z, g, dt, d_s, N, n):  # noqa: ANN001, ANN202
    """The states of z from x0 and the inputs of z (Eq. (10)-(12))."""
    nx = 2 * n + 1
    iu0 = N * nx
    _roll(x0, z[iu0:iu0 + n], g, dt, d_s, n, z[0:nx])
    for i in range(1, N):
        _roll(z[(i - 1) * nx:i * nx], z[iu0 + i * n:iu0 + (i + 1) * n], g, dt, d_s, n,
              z[i * nx:(i + 1) * nx])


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
def workspace(N, n, M):  # noqa: ANN001, ANN201
    """The arrays :func:`_factor` and :func:`_solve` work in (N stages, n joints, M rows):
    H, b, Hse, D (or w), P, PA, Y^T, H_ux, L, K^T (per stage), p, tmp, k, xp, xn, 1 / diag(L),
    1 / t; Y and K are kept transposed so that the triangular solves run on contiguous rows."""
    nx = 2 * n + 1
    nv = N * (nx + n + 1)
    return (np.empty(nv), np.empty(nv), np.empty(N), np.empty(M), np.empty((nx, nx)),
            np.empty((nx, nx)), np.empty((nx, n)), np.empty((N, n, nx)), np.empty((N, n, n)),
            np.empty((N, nx, n)), np.empty(nx), np.empty(nx), np.empty((N, n)), np.empty(nx),
            np.empty(nx), np.empty((N, n)), np.empty(M))


@njit(cache=True)
def _factor(D, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, work):  # noqa: ANN001, ANN202
    """The weights ``Hd + G^T D G`` by variable (eps eliminated onto s) and the Riccati
    factorization of the LQR problem they define, into ``work``. False: a pivot failed."""
    nx = 2 * n + 1
    iu0, ie0 = N * nx, N * nx + N * n
    H, _, Hse, _, P, PA, Y, Hux, Luu, Kst, _, _, _, _, _, Ldi, _ = work
    for v in range(H.size):
        H[v] = Hd[v]
    Hse[:] = 0.0
    for r in range(pos1.size):
        if pos2[r] < 0:
            H[pos1[r]] += D[r]
        else:                                   # a soft row (coefficients +-1): s and eps
            Hse[pos2[r] - ie0] += coef1[r] * coef2[r] * D[r]
    for i in range(N):
        # eps_i onto s_i: H_ss - Hse^2 / H_ee with H_ee = Dc + De, as Dc De / (Dc + De)
        Dc = abs(Hse[i])
        He = Dc + H[ie0 + i]
        if not He > 0.0:
            return False
        H[i * nx] += Dc * H[ie0 + i] / He
        H[ie0 + i] = He
    P[:, :] = 0.0
    for r in range(nx):
        P[r, r] = H[(N - 1) * nx + r]
    for i in range(N - 1, -1, -1):               # stage i: u_i, P = value Hessian of x_(i+1)
        for r in range(nx):                                        # PA = P A
            for c in range(nx):
                PA[r, c] = P[r, c]
            for j in range(n):
                PA[r, 1 + n + j] += dt * (g[j] * P[r, 0] + P[r, 1 + j])
        L, Li = Luu[i], Ldi[i]                       # Li: 1 / diag(L)
        for a in range(n):                     # H_ux = B^T P A, H_uu = R + B^T P B (lower)
            for c in range(nx):
                Hux[i, a, c] = dt * PA[1 + n + a, c]
            for b in range(a + 1):
                L[a, b] = dt * dt * P[1 + n + a, 1 + n + b]
            L[a, a] += H[iu0 + i * n + a]
        for a in range(n):                                         # Cholesky, in place
            for b in range(a + 1):
                acc = L[a, b]
                for k in range(b):
                    acc -= L[a, k] * L[b, k]
                if a == b:
                    if not acc > 0.0:
                        return False
                    L[a, a] = np.sqrt(acc)
                    Li[a] = 1.0 / L[a, a]
                else:
                    L[a, b] = acc * Li[b]
            for b in range(a + 1, n):
                L[a, b] = 0.0
        for c in range(nx):                 # Y = L^-1 H_ux, K = -L^-T Y = -H_uu^-1 H_ux
            y, kc = Y[c], Kst[i, c]                # rows of Y^T and K^T: contiguous
            for a in range(n):
                y[a] = Hux[i, a, c]
            _lsolve(L, Li, y)
            for a in range(n):
                kc[a] = -y[a]
            _ltsolve(L, Li, kc)
        if i >= 1:                                  # P <- Q_i + A^T P A - Y^T Y
            for r in range(nx):
                for c in range(r, nx):
                    acc = PA[r, c]
                    if r > n:
                        acc += dt * (g[r - 1 - n] * PA[0, c] + PA[r - n, c])
                    for a in range(n):
                        acc -= Y[r, a] * Y[c, a]
                    P[r, c] = acc
                    P[c, r] = acc
                P[r, r] += H[(i - 1) * nx + r]
    return True


@njit(cache=True)
def _lsolve(L, Li, y):  # noqa: ANN001, ANN202
    """y <- L^-1 y (L lower triangular, Li = 1 / diag(L))."""
    for a in range(y.size):
        acc = y[a]
        for c in range(a):
            acc -= L[a, c] * y[c]
        y[a] = acc * Li[a]


@njit(cache=True)
def _ltsolve(L, Li, y):  # noqa: ANN001, ANN202
    """y <- L^-T y."""
    for a in range(y.size - 1, -1, -1):
        acc = y[a]
        for c in range(a + 1, y.size):
            acc -= L[c, a] * y[c]
        y[a] = acc * Li[a]


@njit(cache=True)
def _solve(b, g, dt, N, n, work, dz):  # noqa: ANN001, ANN202
    """dz solving the factorized system with right-hand side ``b`` (overwritten): the
    minimizer of ``1/2 dz^T H dz - b^T dz`` on the homogeneous dynamics."""
    nx = 2 * n + 1
    iu0, ie0 = N * nx, N * nx + N * n
    H, _, Hse, _, _, _, _, Hux, Luu, Kst, p, tmp, k, xp, xn, Ldi, _ = work
    for i in range(N):
        b[i * nx] -= Hse[i] * b[ie0 + i] / H[ie0 + i]
    for r in range(nx):
        p[r] = -b[(N - 1) * nx + r]
    for i in range(N - 1, -1, -1):
        for a in range(n):                                 # k = H_uu^-1 (b_u - B^T p)
            k[i, a] = b[iu0 + i * n + a] - dt * p[1 + n + a]
        _lsolve(Luu[i], Ldi[i], k[i])
        _ltsolve(Luu[i], Ldi[i], k[i])
        if i >= 1:
            _at(p, g, dt, n, tmp)
            for r in range(nx):
                acc = tmp[r] - b[(i - 1) * nx + r]
                for a in range(n):
                    acc += Hux[i, a, r] * k[i, a]
                p[r] = acc
    xp[:] = 0.0                                                    # forward pass, dx_0 = 0
    for i in range(N):
        for a in range(n):
            acc = k[i, a]
            for c in range(nx):
                acc += Kst[i, c, a] * xp[c]
            dz[iu0 + i * n + a] = acc
        _roll(xp, dz[iu0 + i * n:iu0 + (i + 1) * n], g, dt, 0.0, n, xn)
        for r in range(nx):
            dz[i * nx + r] = xn[r]
            xp[r] = xn[r]
    for i in range(N):
        dz[ie0 + i] = (b[ie0 + i] - Hse[i] * dz[i * nx]) / H[ie0 + i]


@njit(cache=True)
def _newton(t, lam, rp, rc, grad, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, dz, dt_, dl,
            work, store):  # noqa: ANN001, ANN202
    """The Newton direction for complementarity residual ``rc`` into dz, dt_, dl. ``work``
    holds the factorization and 1 / t (recomputed when ``store``). False: a pivot failed."""
    b, D, w, ti = work[1], work[3], work[3], work[16]
    M = pos1.size
    if store:
        for r in range(M):
            ti[r] = 1.0 / t[r]
            D[r] = lam[r] * ti[r]
        if not _factor(D, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, work):
            return False
    # D is not needed after the factorization: its buffer takes w
    for r in range(M):
        w[r] = -(lam[r] * rp[r] - rc[r]) * ti[r]
    for v in range(dz.size):
        b[v] = -grad[v]
    _gtw(w, pos1, coef1, pos2, coef2, b)
    _solve(b, g, dt, N, n, work, dz)
    _gz(dz, pos1, coef1, pos2, coef2, dt_)
    for r in range(M):
        dt_[r] = -rp[r] - dt_[r]
        dl[r] = -(rc[r] + lam[r] * dt_[r]) * ti[r]
    return True


@njit(cache=True)
def _polish(z, t, lam, f, h, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, work, zp, mult,
            r, dz, active):  # noqa: ANN001, ANN202
    """The QP with the rows ``lam > t`` as equalities, by the method of multipliers from the
    iterate ``z`` (on the dynamics), into ``zp`` with the multipliers ``mult``; ``r``, ``dz``
    and ``active`` are scratch. A result that fails the KKT conditions (module docstring)
    moves its violated rows into the active set and its negative multipliers out, and is
    solved again, up to POLISH_FIXES times. Returns the factorizations made, negative when
    the result is rejected."""
    M = pos1.size
    D = work[3]
    for q in range(M):
        active[q] = lam[q] > t[q]
        mult[q] = lam[q] if active[q] else 0.0
    for k in range(1, 2 + POLISH_FIXES):
        for q in range(M):
            D[q] = 1.0 / POLISH_DELTA if active[q] else 0.0
        if not _factor(D, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, work):
            return -k
        zp[:] = z
        _multipliers(zp, mult, D, f, h, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, work, r, dz)
        if _kkt_fix(zp, mult, active, h, pos1, coef1, pos2, coef2, r):
            return k
    return -(1 + POLISH_FIXES)


@njit(cache=True)
def _multipliers(zp, mult, D, f, h, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, work, r,
                 dz):  # noqa: ANN001, ANN202
    """POLISH_ROUNDS rounds of the method of multipliers on the rows with D > 0: each
    minimizes the augmented Lagrangian on the dynamics (one exact Newton step), then
    ``mult += (G z - h) / delta``."""
    M = pos1.size
    b = work[1]
    for _ in range(POLISH_ROUNDS):
        _gz(zp, pos1, coef1, pos2, coef2, r)
        for q in range(M):                       # -w, w = mult + (G z - h) / delta
            r[q] = -(mult[q] + (r[q] - h[q]) * D[q])
        for v in range(zp.size):
            b[v] = -(Hd[v] * zp[v] + f[v])
        _gtw(r, pos1, coef1, pos2, coef2, b)
        _solve(b, g, dt, N, n, work, dz)
        for v in range(zp.size):
            zp[v] += dz[v]
        _gz(zp, pos1, coef1, pos2, coef2, r)
        for q in range(M):
            mult[q] += (r[q] - h[q]) * D[q]


@njit(cache=True)
def _kkt_fix(zp, mult, active, h, pos1, coef1, pos2, coef2, r):  # noqa: ANN001, ANN202
    """True when the polished point is primal feasible with the active rows met and no
    multiplier negative (stationarity holds by construction of the last round); otherwise
    the active set is corrected in place for the next try."""
    _gz(zp, pos1, coef1, pos2, coef2, r)
    hmax = 0.0
    for q in range(h.size):
        hmax = max(hmax, abs(h[q]))
    ptol = POLISH_PTOL * (1.0 + hmax)
    ok = True
    for q in range(h.size):
        res = r[q] - h[q]
        if active[q]:
            if abs(res) > ptol:
                ok = False
            if mult[q] < -POLISH_DTOL:
                ok = False
                active[q] = False
                mult[q] = 0.0
        elif res > ptol:
            ok = False
            active[q] = True
    return ok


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
def _start(x0, g, d_s, f, h, Hd, pos1, coef1, pos2, coef2, dt, N, n, z, t, lam, gz):  # noqa: ANN001, ANN202
    """u = 0 rolled forward, eps 1 above the score's violation, t = max(h - G z, 1), the
    multipliers at the size of the cost gradient (lambda = 1 stalls: the first steps are
    blocked and mu grows to 1e10 before it falls)."""
    ie0 = N * (2 * n + 1) + N * n
    z[:] = 0.0
    _roll_out(x0, z, g, dt, d_s, N, n)
    _gz(z, pos1, coef1, pos2, coef2, gz)
    for r in range(pos1.size):              # eps enters only the soft rows: raise it there
        if pos2[r] >= 0 and h[r] - gz[r] < 1.0:
            z[pos2[r]] = max(z[pos2[r]], gz[r] - h[r] + 1.0)
    for v in range(ie0, z.size):
        z[v] = max(z[v], 1.0)
    _gz(z, pos1, coef1, pos2, coef2, gz)
    lam0 = 1.0
    for v in range(z.size):
        lam0 = max(lam0, abs(Hd[v] * z[v] + f[v]))
    for r in range(pos1.size):
        t[r] = max(h[r] - gz[r], 1.0)
        lam[r] = lam0


@njit(cache=True)
def _dual_residual(grad, g, dt, N, n, pi, pin):  # noqa: ANN001, ANN202
    """max |u- and eps-gradient of the Lagrangian| with the costates eliminated by the
    adjoint recursion."""
    nx = 2 * n + 1
    iu0, ie0 = N * nx, N * nx + N * n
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
    return rd


@njit(cache=True)
def solve_qp(x0, g, d_s, f, h, Hd, pos1, coef1, pos2, coef2, dt, N, n, tol, max_iter,
             z):  # noqa: ANN001, ANN201
    """Solve the QP; ``z`` receives the solution. Returns (status, iterations, polishes)."""
    nx = 2 * n + 1
    nv, M = z.size, pos1.size
    t, lam, gz = np.empty(M), np.empty(M), np.empty(M)
    _start(x0, g, d_s, f, h, Hd, pos1, coef1, pos2, coef2, dt, N, n, z, t, lam, gz)
    work = workspace(N, n, M)
    grad, dz, zp = np.empty(nv), np.empty(nv), np.empty(nv)
    rp, rc, dta, dla, dtc, dlc = (np.empty(M), np.empty(M), np.empty(M), np.empty(M),
                                  np.empty(M), np.empty(M))
    mult, scratch = np.empty(M), np.empty(M)
    tried, act = np.zeros(M, dtype=np.bool_), np.zeros(M, dtype=np.bool_)
    pi, pin = np.empty(nx), np.empty(nx)
    hmax = 0.0
    for r in range(M):
        hmax = max(hmax, abs(h[r]))
    almost = False
    almost_at = 0
    z_almost = np.empty(nv)
    polishes = 0
    met = 0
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
        rd = _dual_residual(grad, g, dt, N, n, pi, pin)
        if not (np.isfinite(mu) and np.isfinite(rd) and np.isfinite(rpmax)):
            return _fallback(almost, z, z_almost, 3), it, polishes
        size = max(1.0, abs(cost))
        if mu <= POLISH_GAP * size and rpmax <= POLISH_GAP * (1.0 + hmax):
            changed = False
            for r in range(M):
                a = lam[r] > t[r]
                if a != tried[r]:
                    changed = True
                tried[r] = a
            if changed:                 # a new active set: try it (a rejected one costs a
                done = _polish(z, t, lam, f, h, Hd, pos1, coef1, pos2, coef2, g, dt, N, n,
                               work, zp, mult, scratch, dz, act)
                polishes += abs(done)   # factorization and is not tried again)
                if done > 0:
                    z[:] = zp
                    return 1, it, polishes
        mu /= M
        gap_ok = mu * M <= tol * size and rpmax <= tol * (1.0 + hmax)
        if gap_ok and rd <= tol * scale:
            if met == 0:
                met = it
            if it - met >= POLISH_EXTRA or mu == 0.0:     # no polish accepted: the iterate
                return 1, it, polishes
        if gap_ok and rd <= 1e-6 * scale and not almost:           # keep a reduced solution
            almost = True
            almost_at = it
            z_almost[:] = z
        if almost and it - almost_at >= 5:          # the dual residual stalls at rounding level
            return _fallback(almost, z, z_almost, 2), it, polishes
        for r in range(M):                                          # predictor (affine)
            rc[r] = t[r] * lam[r]
        if not _newton(t, lam, rp, rc, grad, Hd, pos1, coef1, pos2, coef2, g, dt, N, n, dz,
                       dta, dla, work, True):
            return _fallback(almost, z, z_almost, 3), it, polishes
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
    return _fallback(almost, z, z_almost, 2), it, polishes


@njit(cache=True)
def _fallback(almost, z, z_almost, status):  # noqa: ANN001, ANN202
    """Without convergence: the kept reduced-accuracy solution (status 4) or ``status``."""
    if almost:
        z[:] = z_almost
        return 4
    return status
