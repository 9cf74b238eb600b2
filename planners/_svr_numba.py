"""The steady-state step of the SVR planner as one numba-compiled call (paper A, Eq. (20)-(48)).

The numpy step of :class:`planners.svr.SVRMotionPlanner` spends most of its time (~30 of
~47 us at m = mu = 50) in the overhead of ~22 small numpy calls, not in arithmetic.
:func:`steady_step` does the same step - lag-history push and sums, kernel column, y target,
prediction, rank-5 update of Pi^-1 and the Eq. (21) integration - in one compiled call on the
very arrays the numpy code uses (all of them views into one :class:`planners._svr_math.Arena`,
so the call takes one float array, one int array of offsets and the three inputs).

Rounding, against the numpy step
--------------------------------
The kernel repeats the numpy step's operations in the same order: the matrix-vector products
numpy does with ``dot`` are ``np.dot(..., out)`` here (scipy's OpenBLAS, the same kernels as
numpy's); the two small matrix products of the update (``D @ U`` and the rank-5 update of
Pi^-1, ~6 us through BLAS) run as loops that accumulate by FMA (``llvm.fma``, one rounding
per multiply-add, as OpenBLAS's FMA kernels do); element-wise steps and the scalar algebra of
Eq. (44)-(48) are the same IEEE operations (no fastmath); ``exp`` is libm's, where numpy
uses its own SIMD exp on CPUs with AVX512F. So the two agree to rounding, not to the bit
(they are bitwise equal where OpenBLAS's kernels are FMA chains and numpy's exp is libm's).
With the defaults of Eq. (49), cond(Pi) ~ 3e5, and the recursion carries a one-ulp change of
a kernel entry to ~1e-7 relative in Pi^-1 and up to ~1e-7 of the planned motion's scale
within a few hundred steps: this is the conditioning of the LS-SVR, the same for a one-ulp
change of numpy's own exp. tests/planners/test_svr_numba.py therefore bounds the difference
between the backends by that of a one-ulp perturbation of exp, and asks 1e-12 in a
well-conditioned configuration.

Compilation
-----------
``cache=True``: the first compile takes a few seconds and is written next to this file
(``__pycache__``); later processes load it in well under a second. :func:`steady_step` has an
explicit signature, so this happens when the module is imported - which the planner does at
construction when its backend is numba - and no step pays for it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cosim.kernels_numba import fma as _fma
from planners._svr_math import Arena

__all__ = ["ARRAYS", "SIGNATURE", "scratch_shapes", "make_layout", "steady_step"]

#: arena arrays the kernel reads and writes, in the order of their offsets in the layout
ARRAYS = ("hist.buf", "hist.E", "hist.S", "hist.diff", "hist.scale", "hist.ones",
          "svr.P", "svr.Y", "svr.U", "svr.D", "svr.DU",
          "pl.Cp", "pl.stencil", "pl.A", "pl.bufs", "pl.cpxi", "pl.kz",
          "nb.q3", "nb.xi", "nb.c_Q")
_N = len(ARRAYS)                 # layout[_N:] = n_q, m, W, L


def scratch_shapes(n_q: int, window: int) -> dict[str, tuple[int, ...]]:
    """Arena arrays only the kernel uses (scratch and the constant c_Q)."""
    return {"nb.q3": (3, n_q), "nb.xi": (n_q,), "nb.c_Q": (1,)}


def make_layout(arena: Arena, n_q: int, m: int, window: int, depth: int) -> np.ndarray:
    """Offsets of :data:`ARRAYS` in ``arena.buf``, then n_q, m, W, L, as int64."""
    missing = [k for k in ARRAYS if k not in arena.offsets]
    if missing:
        raise KeyError(f"make_layout: the arena lacks {missing}")
    return np.array([arena.offsets[k] for k in ARRAYS] + [n_q, m, window, depth],
                    dtype=np.int64)


@njit(cache=True, inline="always")
def _gemm_D_U(D, U, DU):  # pragma: no cover - compiled
    """``DU = D @ U`` (5x5 by 5xn), each entry a sequential FMA chain over k."""
    for k in range(5):
        for j in range(U.shape[1]):
            acc = D[k, 0] * U[0, j]
            for i in range(1, 5):
                acc = _fma(D[k, i], U[i, j], acc)
            DU[k, j] = acc


@njit(cache=True, inline="always")
def _rank5_add(P, U, DU):  # pragma: no cover - compiled
    """``P += DU^T @ U`` (Eq. (41)-(48) as a rank-5 update), each entry an FMA chain."""
    n = P.shape[0]
    for i in range(n):
        d0, d1, d2, d3, d4 = DU[0, i], DU[1, i], DU[2, i], DU[3, i], DU[4, i]
        for j in range(n):
            acc = d0 * U[0, j]
            acc = _fma(d1, U[1, j], acc)
            acc = _fma(d2, U[2, j], acc)
            acc = _fma(d3, U[3, j], acc)
            acc = _fma(d4, U[4, j], acc)
            P[i, j] = P[i, j] + acc


@njit(cache=True, inline="always")
def _v1(a, o, n):
    return a[o:o + n]


@njit(cache=True, inline="always")
def _v2(a, o, r, c):
    return a[o:o + r * c].reshape((r, c))


@njit(cache=True, inline="always")
def _slide(P, U, D, DU, kz, z1, s, b, c_Q):  # pragma: no cover - compiled
    """OnlineLSSVR._slide, operation for operation (derivation in planners._svr_math)."""
    n = b + 1
    z2 = 1.0 / (1.0 + c_Q - np.dot(kz, z1))                 # Eq. (44)
    z1s = z1[s]
    z1b = z1[b]
    pss = P[s, s]
    psb = P[s, b]
    pbb = P[b, b]
    a11 = pss + z2 * z1s * z1s                               # Eq. (45): Z5 and its inverse
    a12 = psb + z2 * z1s * z1b
    a22 = pbb + z2 * z1b * z1b
    det = a11 * a22 - a12 * a12
    i11, i12, i22 = a22 / det, -a12 / det, a11 / det
    f1, f2 = -z2 * z1s, -z2 * z1b                            # Eq. (46): G of Z6 = E + B G B^T
    c0, c1 = f1 * i11 + f2 * i12, f1 * i12 + f2 * i22
    g00, g01, g02 = z2 - (c0 * f1 + c1 * f2), -c0, -c1
    g11, g12, g22 = -i11, -i12, -i22
    t0, t1, t2 = z1s, -pss, 1.0 - psb                        # Eq. (48): z7 = B g, z8
    gv0 = g00 * t0 + g01 * t1 + g02 * t2
    gv1 = g01 * t0 + g11 * t1 + g12 * t2 - 1.0
    gv2 = g02 * t0 + g12 * t1 + g22 * t2
    z8 = -1.0 / (t0 * gv0 + t1 * gv1 + t2 * gv2)
    w2, w3, w4 = -gv0, gv1, gv2                              # Eq. (47)
    zw2, zw3, zw4 = z8 * w2, z8 * w3, z8 * w4
    for i in range(n):                                       # rows of U: e_s, e_b, z1, p_s, p_b
        U[0, i] = 0.0
        U[3, i] = P[s, i]
        U[4, i] = P[b, i]
    U[0, s] = 1.0
    U[2, s] = -1.0
    U[2, b] = 0.0
    U[3, s] = 0.0
    U[3, b] = 0.0
    U[4, s] = 0.0
    U[4, b] = 0.0
    d12, d13, d14 = -zw2, -zw3, -1.0 - zw4
    d22, d23, d24 = g00 + zw2 * w2, -g01 + zw2 * w3, -g02 + zw2 * w4
    d33, d34, d44 = g11 + zw3 * w3, g12 + zw3 * w4, g22 + zw4 * w4
    D[0, 0] = -pss
    D[0, 1] = -psb
    D[1, 0] = -psb
    D[1, 1] = -pbb + z8
    D[1, 2] = D[2, 1] = d12
    D[1, 3] = D[3, 1] = d13
    D[1, 4] = D[4, 1] = d14
    D[2, 2] = d22
    D[2, 3] = D[3, 2] = d23
    D[2, 4] = D[4, 2] = d24
    D[3, 3] = d33
    D[3, 4] = D[4, 3] = d34
    D[4, 4] = d44
    _gemm_D_U(D, U, DU)                                      # P += U^T D U: rank 5
    _rank5_add(P, U, DU)


#: one signature, compiled (or loaded from the cache) when this module is imported; inputs
#: may be any float64 vectors (strided too), the arena and the layout are contiguous
SIGNATURE = ("int64(float64[::1], int64[::1], float64[:], float64[:], float64[:], "
             "int64, int64, int64)")


@njit(SIGNATURE, cache=True, nogil=True)
def steady_step(a, lay, q, z_delta, xi, t, n_added, cur):  # pragma: no cover - compiled
    """One steady-state planner step on the arena ``a`` (see :mod:`planners.svr`).

    ``t``: time of the newest sample in the lag history before this step; ``n_added``:
    samples added to the window so far; ``cur``: which row of ``pl.bufs`` holds
    ``[r2_j, r2_dot_j]``. Writes gamma_j into that row, ``[r2, r2_dot]_(j+1)`` into the other,
    y of the previous sample into its slot of Y, and slides Pi^-1. The caller does the
    integer bookkeeping (:meth:`SVRMotionPlanner._steady_compiled`).
    Returns 0, or 1 (and changes nothing) if an input does not have n_q entries.
    """
    nq, m, W, L = lay[_N], lay[_N + 1], lay[_N + 2], lay[_N + 3]
    if q.shape[0] != nq or z_delta.shape[0] != nq or xi.shape[0] != nq:
        return 1
    n, nx, b = W + 1, 2 * nq, W
    buf = _v2(a, lay[0], 2 * L, nx)
    E = _v2(a, lay[1], m + 1, W)
    S = _v1(a, lay[2], W)
    diff = _v2(a, lay[3], W, nx)
    scale = _v1(a, lay[4], nx)
    ones = _v1(a, lay[5], m + 1)
    P = _v2(a, lay[6], n, n)
    Y = _v2(a, lay[7], W, nq)
    U = _v2(a, lay[8], 5, n)
    D = _v2(a, lay[9], 5, 5)
    DU = _v2(a, lay[10], 5, n)
    Cp = _v2(a, lay[11], nq, nq)
    stencil = _v1(a, lay[12], 3)
    A = _v2(a, lay[13], 2 * nq, 3 * nq)
    bufs = _v2(a, lay[14], 2, 3 * nq)
    cpxi = _v1(a, lay[15], nq)
    kz = _v1(a, lay[16], n)
    q3 = _v2(a, lay[17], 3, nq)
    xic = _v1(a, lay[18], nq)
    c_Q = a[lay[19]]
    st = bufs[cur]
    gamma = st[2 * nq:]
    # LagHistory.push: x_(t+1) = [q_bar_j, r2_j] at rows p and p + L
    t += 1
    p = t % L
    for i in range(nq):
        buf[p, i] = q[i]
        buf[p + L, i] = q[i]
        buf[p, nq + i] = st[i]
        buf[p + L, nq + i] = st[i]
        xic[i] = xi[i]
    np.dot(Cp, xic, cpxi)                                    # C_p xi (Eq. (31), (39))
    # (1) y of the previous sample, Eq. (26), (31)
    y = Y[(n_added - 1) % W]
    for k in range(3):
        for i in range(nq):
            q3[k, i] = buf[p + L - 2 + k, i]
    np.dot(stencil, q3, y)
    for i in range(nq):
        y[i] = y[i] + z_delta[i]
    for i in range(nq):
        y[i] = y[i] - cpxi[i]
    # (3) LagHistory.update_sums: the newest row of E, S = its column sums (Eq. (40))
    for c in range(W):
        for k in range(nx):
            d = buf[p + L - W + c, k] - buf[p + L, k]
            diff[c, k] = d * d
    np.dot(diff, scale, E[t % (m + 1)])
    np.dot(ones, E, S)
    r = n_added % W                                          # column c -> slot (c + r) % W
    for c in range(W - r):
        kz[r + c] = np.exp(S[c])                             # Eq. (38)
    for c in range(r):
        kz[c] = np.exp(S[W - r + c])
    z1 = U[2]
    np.dot(P, kz, z1)                                        # z_Pi,1 of Eq. (44)
    np.dot(z1[:W], Y, gamma)                                 # (2), (4) Eq. (36), (39)
    for i in range(nq):
        gamma[i] = gamma[i] + cpxi[i]
    _slide(P, U, D, DU, kz, z1, r, b, c_Q)                   # (5) Eq. (41)-(48)
    np.dot(A, st, bufs[1 - cur, :2 * nq])                    # Eq. (21)
    return 0
