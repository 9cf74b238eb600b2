"""Numerics of the online LS-SVR of paper A (Eq. (34)-(48)): pure numpy, no block interface.

Three classes, used by :mod:`planners.svr`:

* :class:`Arena` is one float64 buffer carved into named arrays: the planner keeps all the
  float state of its hot path there, so that the compiled step (:mod:`planners._svr_numba`)
  works on the same memory as this numpy code.
* :class:`OnlineLSSVR` holds the moving window of training samples, ``Pi_inv`` (the inverse of
  Eq. (37)) and the targets ``Y``; it adds a sample and drops the oldest by the recursion of
  Eq. (41)-(48), with no matrix inversion.
* :class:`LagHistory` holds the recent samples ``x_t = [q_bar_t, r2_t]`` and, for a window of
  consecutive times, the squared kernel distances ``||u_j - u_(j-tau)||^2`` as sliding sums, so
  that the kernel column of Eq. (40)/(42) costs O(mu * n_q) instead of O(mu * m * n_q).

Layout of ``Pi_inv`` (and how it maps to the paper)
---------------------------------------------------
The window holds ``W = mu + 1`` samples (the paper's indices ``k, k-1, ..., k-mu``). ``Pi`` is
``(W+1) x (W+1)`` = ``(mu+2) x (mu+2)``: the kernel block ``Phi^T Phi + c_Q I`` of size W and one
bias row/column. The paper orders rows by time (newest first) with the bias last and shifts the
matrix by one each step; here rows ``0..W-1`` are *ring slots* (a new sample overwrites the slot
of the oldest one) and row ``W`` is the bias. A simultaneous permutation of rows and columns does
not change the algebra, so every equation holds slot-wise; :meth:`OnlineLSSVR.time_order` gives
the paper's order. Inactive slots (while the window fills) have all-zero rows and columns in
``Pi_inv``, which is what the inverse of the smaller system embedded in the big array looks like.

Typos in the paper, as resolved here
------------------------------------
* Eq. (34c), (37), (47), (48) write ``1_{mu,1}``; the window has mu+1 samples, so it is
  ``1_{mu+1,1}`` (otherwise Eq. (37) is not square).
* Eq. (40) lists ``K(u_{k+1}, u_{k-m})`` as the last entry; ``psi_k`` multiplies ``Theta_k``,
  which has mu+1 rows, so the last entry is ``K(u_{k+1}, u_{k-mu})``.
* Eq. (36) is ``[Y_k 0] Pi_k^-1 = [Theta_k^T b_k]``; Pi is symmetric, so this is
  ``[Theta_k; b_k^T] = Pi_k^-1 [Y_k^T; 0]``, i.e. the LS-SVR KKT system
  ``[K + c_Q I, 1; 1^T, 0] [Theta; b^T] = [Y^T; 0]`` (Suykens), with ``Q = I / c_Q`` of Eq. (27).

The fused update, term by term
------------------------------
With ``P = Pi_k^-1``, the new kernel column ``z_K = [Phi_k^T phi_new; 1]`` (Eq. (42), i = -1)
and ``z1 = P z_K``, ``z2 = 1 / (1 + c_Q - z_K . z1)`` (Eq. (44); K(u,u) = 1 for the RBF kernel
of Eq. (38), hence the ``1 + c_Q`` corner of Eq. (41)), Eq. (43) is
``blockdiag(0, P) + z2 w w^T`` with ``w = [1; -z1]``. The new sample goes into the slot ``s`` of
the oldest one. Eq. (45) takes ``Z5`` = rows/columns {oldest, bias} of Eq. (43), which are
``P[R,R] + z2 z1[R] z1[R]^T`` with R = {s, bias}; ``Z3`` and ``Z4`` are the rest. Writing
``v`` = the new sample's column of ``w`` placed at slot s (``v = -z1``, ``v[s] = 1``,
``v[bias] = 0``) and ``p_s``, ``p_b`` = rows s and bias of P with entries R zeroed,
``Z4 = [p_s p_b] - z2 v z1[R]^T`` and ``Z3 = E + z2 v v^T`` where E is P with rows and columns R
zeroed. Hence Eq. (46) ``Z6 = Z3 - Z4 Z5^-1 Z4^T = E + B G B^T`` with ``B = [v p_s p_b]`` and a
3x3 ``G`` built from scalars; ``Z5^-1`` is the explicit 2x2 inverse. Eq. (48)
``z7 = Z6 1`` needs ``E 1 = -p_s`` and ``B^T 1 = [z1[s], -P[s,s], 1 - P[s,bias]]``, which follow
from ``1^T A = 0`` and ``1^T c = 1`` for ``P = [A c; c^T d]`` (the last block row of
``Pi P = I``); so ``z7 = B g`` with a 3-vector g and ``1^T z7`` is a scalar. Eq. (47) then
re-borders the bias. Finally ``E = P - e_R P[R,R] e_R^T - e_R p^T - p e_R^T``, and
``[z7; -1] = B g - e_bias`` lies in the span of the other vectors, so the whole of
Eq. (41)-(48) is one symmetric rank-5 update ``P += U^T D U`` with
``U = [e_s, e_bias, -v, p_s, p_b]`` and a 5x5 D of scalars: one BLAS call (``dgemm``) on P.
``-v`` is ``z1`` with entries s and bias set to -1 and 0, so ``z1 = P z_K`` is computed straight
into that row.
A literal transcription of Eq. (41)-(48) in the paper's time order is in the tests and agrees
with this to rounding.

Accuracy
--------
The recursion is exact in exact arithmetic. In double precision its deviation from a direct
inverse does not grow with the number of updates (each sample leaves the window after W steps)
but depends on the conditioning: with the defaults of Eq. (49) (c_Q = 1e-4, c_K = 1, smooth
motions at 250 Hz, cond(Pi) ~ 3e5, |Pi^-1| ~ 1e4) it is about 5e-8 relative, for this code and
for the literal transcription alike; with c_Q = 1e-2 it is ~1e-11. :meth:`OnlineLSSVR.refine`
(a Newton-Schulz step ``P <- P + P (I - Pi P)``, products only) brings it back to ~1e-12 when
called every few hundred updates; it is off by default (the paper has no such step).
"""

from __future__ import annotations

from collections.abc import Mapping
from math import prod

import numpy as np

__all__ = ["Arena", "OnlineLSSVR", "LagHistory", "rbf_sqdist_matrix"]

# ufuncs called with a positional ``out`` in the hot paths (measurably cheaper than keywords)
_subtract, _square = np.subtract, np.square


def rbf_sqdist_matrix(U: np.ndarray) -> np.ndarray:
    """Squared distances between the rows of ``U`` by explicit differences (O(W^2 d))."""
    d2 = np.empty((U.shape[0], U.shape[0]))
    for i in range(U.shape[0]):
        diff = U - U[i]
        np.einsum("ij,ij->i", diff, diff, out=d2[i])
    return d2


class Arena:
    """Named float64 arrays (C order, zeroed) carved from one flat buffer.

    The planner keeps all the float state of its hot path in one arena, so that the compiled
    step of :mod:`planners._svr_numba` receives it as one array plus offsets (each array passed
    to a numba function costs ~0.15 us of unboxing). The numpy code uses the views as ordinary
    arrays.
    """

    def __init__(self, shapes: Mapping[str, tuple[int, ...]]):
        self.shapes = {k: tuple(int(n) for n in v) for k, v in shapes.items()}
        self.offsets: dict[str, int] = {}
        total = 0
        for name, shape in self.shapes.items():
            self.offsets[name] = total
            total += prod(shape)
        self.buf = np.zeros(total)
        self._views = {k: self.buf[o:o + prod(self.shapes[k])].reshape(self.shapes[k])
                       for k, o in self.offsets.items()}

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._views[name]
        except KeyError:
            raise KeyError(f"Arena: no array '{name}'; it holds {sorted(self._views)}") from None


class OnlineLSSVR:
    """Moving-window LS-SVR with a recursively updated ``Pi^-1`` (Eq. (36), (39), (41)-(48)).

    Parameters
    ----------
    window:
        ``W = mu + 1``, the number of samples (indices k..k-mu of the paper); at least 2.
    n_out:
        Number of outputs (n_q): columns of ``Y`` and ``Theta``.
    c_Q:
        Regularisation of Eq. (27) (``Q = I / c_Q``), > 0.

    The caller supplies kernel columns in slot order (:attr:`slot_time` tells which sample is
    in which slot): ``kz[:W]`` are ``K(u_new, u_slot)``, ``kz[W] = 1``. Inactive slots may hold
    any finite value: their rows of ``Pi_inv`` are zero.
    """

    def __init__(self, window: int, n_out: int, c_Q: float, arena: Arena | None = None):
        if window < 2:
            raise ValueError(f"OnlineLSSVR: window (mu + 1) must be >= 2, found {window}")
        self.W = int(window)
        self.n_out = int(n_out)
        self.c_Q = float(c_Q)
        a = arena if arena is not None else Arena(self.shapes(self.W, self.n_out))
        self.P = a["svr.P"]                   # Pi^-1, slot order, bias last
        self._PF = self.P.T                   # Fortran view of the same memory, for dgemm
        self.Y = a["svr.Y"]
        self.slot_time = np.full(self.W, -1, dtype=np.int64)
        self.n_active = 0
        self.n_added = 0
        # rows of the rank-5 update: e_s, e_bias, z1 (= -v), p_s, p_b; row 2 doubles as the
        # z1 = P kz buffer that the caller fills (Eq. (44)) and Eq. (39) reads
        self._U = a["svr.U"]
        self._U[1, self.W] = 1.0
        self._UT = self._U.T
        self.z1 = self._U[2]
        self._D = a["svr.D"]
        self._D[0, 3] = self._D[3, 0] = -1.0
        self._Dflat = self._D.reshape(-1)
        # flat indices of the entries of D set per update (row-major 5x5), see _slide
        self._Didx = np.array([0, 1, 5, 6, 7, 11, 8, 16, 9, 21, 12, 13, 14, 17, 18, 19,
                               22, 23, 24])
        self._DU = a["svr.DU"]
        self._DUT = self._DU.T
        from scipy.linalg.blas import dgemm  # here, not at import: scipy.linalg costs ~0.3 s

        self._dgemm = dgemm
        self._last_s = 0

    @staticmethod
    def shapes(window: int, n_out: int) -> dict[str, tuple[int, ...]]:
        """The arrays this class keeps in an :class:`Arena` (names and shapes)."""
        n = window + 1
        return {"svr.P": (n, n), "svr.Y": (window, n_out), "svr.U": (5, n), "svr.D": (5, 5),
                "svr.DU": (5, n)}

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        self.P[:] = 0.0
        self.Y[:] = 0.0
        self.slot_time[:] = -1
        self.n_active = 0
        self.n_added = 0

    @property
    def full(self) -> bool:
        return self.n_active == self.W

    def next_slot(self) -> int:
        """Slot the next sample goes to: the next free one, else the oldest one's."""
        return self.n_added % self.W

    # -- Eq. (41)-(48) -----------------------------------------------------------------------
    def add(self, kz: np.ndarray, z1: np.ndarray, t: int) -> int:
        """Add the sample with kernel column ``kz`` (time label ``t``); return its slot.

        ``z1`` must be ``P @ kz`` held in :attr:`z1` (the caller computes it, as it also needs
        it for Eq. (39)); it is clobbered.
        While the window is not full the sample is appended (Eq. (43) alone); when it is full
        the oldest sample is dropped (Eq. (45)-(48)).
        """
        if z1 is not self.z1:
            self.z1[:] = z1
        if self.n_active == self.W:
            return self.slide(kz, t)
        s = self.next_slot()
        if self.n_active == 0:
            self._first()
        else:
            self._grow(kz, self.z1, s)
        self.n_active += 1
        return self._added(s, t)

    def slide(self, kz: np.ndarray | None, t: int, *, computed: bool = False) -> int:
        """:meth:`add` for a full window with ``z1 = P kz`` already in :attr:`z1`: the sample
        replaces the oldest one (Eq. (41)-(48)); returns its slot. ``computed=True``: the
        compiled step (:mod:`planners._svr_numba`) has done the arithmetic on the same arrays,
        only the bookkeeping is left (``kz`` is not used)."""
        s = self.next_slot()
        if not computed:
            self._slide(kz, self.z1, s)
        self._last_s = s               # U[0] is e_s now
        return self._added(s, t)

    def _added(self, s: int, t: int) -> int:
        self.n_added += 1
        self.slot_time[s] = t
        return s

    def _first(self) -> None:
        """Pi of one sample, [[1 + c_Q, 1], [1, 0]], has the closed-form inverse below."""
        b = self.W
        self.P[0, 0] = 0.0
        self.P[0, b] = self.P[b, 0] = 1.0
        self.P[b, b] = -(1.0 + self.c_Q)

    def _grow(self, kz: np.ndarray, z1: np.ndarray, s: int) -> None:
        """Eq. (43)-(44) only: border Pi with the new sample at the free slot s."""
        z2 = 1.0 / (1.0 + self.c_Q - float(kz @ z1))   # Eq. (44)
        v = -z1
        v[s] = 1.0
        self.P += z2 * np.outer(v, v)                     # Eq. (43), new sample at slot s

    def _slide(self, kz: np.ndarray, z1: np.ndarray, s: int) -> None:
        """Eq. (41)-(48) as one rank-5 update of P (derivation in the module docstring).

        ``z1`` must be ``self.z1`` (row 2 of the update); its entries s and bias are
        overwritten here.
        """
        P, U, b = self.P, self._U, self.W
        z2 = 1.0 / (1.0 + self.c_Q - kz.dot(z1))        # Eq. (44)
        z1s = z1.item(s)
        z1b = z1.item(b)
        pss = P.item(s, s)
        psb = P.item(s, b)
        pbb = P.item(b, b)
        # Eq. (45): Z5 = rows/cols {oldest, bias} of Eq. (43); its 2x2 inverse, explicitly
        a11 = pss + z2 * z1s * z1s
        a12 = psb + z2 * z1s * z1b
        a22 = pbb + z2 * z1b * z1b
        det = a11 * a22 - a12 * a12
        i11, i12, i22 = a22 / det, -a12 / det, a11 / det
        # Eq. (46): Z6 = E + B G B^T with B = [v, p_s, p_b], Z4 = B F, F = [[f1 f2]; I2]
        f1, f2 = -z2 * z1s, -z2 * z1b
        c0, c1 = f1 * i11 + f2 * i12, f1 * i12 + f2 * i22
        g00, g01, g02 = z2 - (c0 * f1 + c1 * f2), -c0, -c1
        g11, g12, g22 = -i11, -i12, -i22
        # Eq. (48): z7 = Z6 1 = B g, 1^T z7 = (B^T 1) . g, with B^T 1 = [z1s, -pss, 1 - psb]
        t0, t1, t2 = z1s, -pss, 1.0 - psb
        gv0 = g00 * t0 + g01 * t1 + g02 * t2
        gv1 = g01 * t0 + g11 * t1 + g12 * t2 - 1.0    # - 1: E 1 = -p_s
        gv2 = g02 * t0 + g12 * t1 + g22 * t2
        z8 = -1.0 / (t0 * gv0 + t1 * gv1 + t2 * gv2)
        # Eq. (47): + z8 [z7; -1][z7; -1]^T, [z7; -1] = w . rows, in the rows of U (v = -z1)
        w2, w3, w4 = -gv0, gv1, gv2
        zw2, zw3, zw4 = z8 * w2, z8 * w3, z8 * w4
        # rows of U: e_s, e_bias, -v, p_s, p_b (p with entries s, bias zeroed)
        U[0, self._last_s] = 0.0
        U[0, s] = 1.0
        U[2, s] = -1.0
        U[2, b] = 0.0
        U[3] = P[s]
        U[4] = P[b]
        U[3, s] = U[3, b] = U[4, s] = U[4, b] = 0.0
        # D: E = P - e_R P[R,R] e_R^T - e_R p^T - p e_R^T, then G (signs for -v), then z8
        d12, d13, d14 = -zw2, -zw3, -1.0 - zw4
        d22, d23, d24 = g00 + zw2 * w2, -g01 + zw2 * w3, -g02 + zw2 * w4
        d33, d34, d44 = g11 + zw3 * w3, g12 + zw3 * w4, g22 + zw4 * w4
        self._Dflat[self._Didx] = (-pss, -psb, -psb, -pbb + z8, d12, d12, d13, d13, d14, d14,
                                   d22, d23, d24, d23, d33, d34, d24, d34, d44)
        self._D.dot(U, self._DU)
        self._dgemm(1.0, self._UT, self._DUT, 1.0, self._PF, trans_b=1, overwrite_c=1)

    # -- Eq. (36), (39) ----------------------------------------------------------------------
    def theta_b(self) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (36): ``Theta`` (W x n_out, slot order) and ``b`` (n_out)."""
        tb = self.P[:, : self.W] @ self.Y
        return tb[: self.W].copy(), tb[self.W].copy()

    def predict(self, z1: np.ndarray, out: np.ndarray) -> None:
        """Eq. (39) without the impedance term: ``Theta^T psi + b = Y^T (P [psi; 1])[:W]``.

        By Eq. (36) ``[Theta; b^T] = P[:, :W] Y``; as P is symmetric,
        ``[Theta^T b] [psi; 1] = Y^T P[:W, :] [psi; 1] = Y^T z1[:W]`` with ``z1 = P kz``, the
        vector Eq. (44) needs anyway.
        """
        z1[: self.W].dot(self.Y, out)

    # -- accuracy ----------------------------------------------------------------------------
    def pi_matrix(self, K: np.ndarray) -> np.ndarray:
        """Eq. (37) for the active slots given their kernel matrix ``K`` (W x W, slot order)."""
        n = self.W + 1
        Pi = np.zeros((n, n))
        act = self.slot_time >= 0
        idx = np.flatnonzero(act)
        Pi[np.ix_(idx, idx)] = K[np.ix_(idx, idx)] + self.c_Q * np.eye(idx.size)
        Pi[idx, self.W] = 1.0
        Pi[self.W, idx] = 1.0
        return Pi

    def refine(self, K: np.ndarray) -> float:
        """One Newton-Schulz step ``P <- P + P (I - Pi P)`` (no inversion); returns the residual.

        ``K`` is the kernel matrix of the active slots (slot order). Optional: the paper has no
        such step; it removes the rounding the recursion carries (see module docstring).
        """
        Pi = self.pi_matrix(K)
        act = np.append(self.slot_time >= 0, True)
        R = np.diag(act.astype(float)) - Pi @ self.P
        resid = float(np.abs(R).max())
        self.P += self.P @ R
        self.P += self.P.T
        self.P *= 0.5
        return resid

    def time_order(self) -> np.ndarray:
        """Indices that put the active slots in the paper's order: newest first, bias last."""
        act = np.flatnonzero(self.slot_time >= 0)
        newest_first = act[np.argsort(-self.slot_time[act], kind="stable")]
        return np.append(newest_first, self.W)


class LagHistory:
    """Recent samples ``x_t = [q_t, r_t]`` (a doubled ring) and lag-distance sums for Eq. (40).

    The regression input of Eq. (22)-(23) is ``u_t = [x_t, x_(t-1), ..., x_(t-m)]`` with
    ``x_t = [q_bar_t, r2_t]`` (the order of the entries inside u does not change the RBF
    kernel). For consecutive window samples ``u_j`` vs ``u_(j-tau)``, tau = 1..W:

        ||u_j - u_(j-tau)||^2 = sum_{l=0..m} e_(j-l)(tau),   e_t(tau) = ||x_t - x_(t-tau)||^2,

    kept (times ``scale``) as the sum ``S`` of the last m+1 rows of ``e``, a ring of which is
    stored: one new row and one (m+1) x W product per step, O(W (n_x + m)). With
    ``scale = -1 / c_K^2`` the kernel column of Eq. (38) is ``exp(S)``. A value involving a time
    before 0 is garbage but never used: such pairs are never both in the window.

    Parameters
    ----------
    n_q: size of q and of r. m: delays in u. lags: W. depth: samples kept (>= m + W + 1).
    scale: factor applied to the squared distances in ``S``.
    """

    def __init__(self, n_q: int, m: int, lags: int, depth: int, scale: float = 1.0,
                 arena: Arena | None = None):
        if depth < m + lags + 1:
            raise ValueError(f"LagHistory: depth {depth} < m + lags + 1 = {m + lags + 1}")
        n_x = 2 * n_q
        self.n_q, self.n_x, self.m, self.lags, self.L = n_q, n_x, m, lags, depth
        a = arena if arena is not None else Arena(self.shapes(n_q, m, lags, depth))
        self.buf = a["hist.buf"]                   # x_t at rows t % L and t % L + L
        self._buf2 = self.buf.reshape(2, depth, n_x)
        self.t = -1                                  # time of the newest sample
        self.E = a["hist.E"]                         # scale * e_t(tau), column c: tau = lags - c
        self.S = a["hist.S"]                         # sum of the rows of E
        self.sums_time = -10                         # time S is valid for
        self._diff = a["hist.diff"]
        self._scale = a["hist.scale"]
        self._scale[:] = float(scale)
        self._ones = a["hist.ones"]
        self._ones[:] = 1.0
        L = depth
        # views per ring position p = t % L, built once (no slicing in the hot path)
        self._x = [self.buf[p + L] for p in range(L)]
        self._lagged = [self.buf[p + L - lags:p + L] for p in range(L)]
        self._q3 = [self.buf[p + L - 2:p + L + 1, :n_q] for p in range(L)]
        self._wq = [self._buf2[:, p, :n_q] for p in range(L)]
        self._wr = [self._buf2[:, p, n_q:] for p in range(L)]
        self._p = 0

    @staticmethod
    def shapes(n_q: int, m: int, lags: int, depth: int) -> dict[str, tuple[int, ...]]:
        """The arrays this class keeps in an :class:`Arena` (names and shapes)."""
        n_x = 2 * n_q
        return {"hist.buf": (2 * depth, n_x), "hist.E": (m + 1, lags), "hist.S": (lags,),
                "hist.diff": (lags, n_x), "hist.scale": (n_x,), "hist.ones": (m + 1,)}

    def reset(self) -> None:
        self.buf[:] = 0.0
        self.E[:] = 0.0
        self.S[:] = 0.0
        self.t = -1
        self._p = 0
        self.sums_time = -10

    def push(self, q: np.ndarray, r: np.ndarray) -> None:
        """Append ``x_(t+1) = [q, r]``."""
        p = self.advance()
        self._wq[p][...] = q
        self._wr[p][...] = r

    def advance(self, *, sums: bool = False) -> int:
        """The bookkeeping of a new sample; returns its ring position. :meth:`push` writes the
        sample; the compiled step writes it itself and, with ``sums=True``, also advanced
        ``S`` (the arithmetic of :meth:`update_sums`)."""
        self.t += 1
        self._p = self.t % self.L
        if sums:
            self.sums_time = self.t
        return self._p

    def q3(self) -> np.ndarray:
        """``q`` of the three newest samples, oldest first (3 x n_q view), for Eq. (26)."""
        return self._q3[self._p]

    def rows(self, first_age: int, count: int) -> np.ndarray:
        """View of ``count`` samples, oldest first, the newest being ``first_age`` steps old."""
        end = self._p + self.L + 1 - first_age
        return self.buf[end - count:end]

    def u(self, t: int) -> np.ndarray:
        """``u_t`` flattened (a view), for ``t`` within the last ``L - m`` samples."""
        return self.rows(self.t - t, self.m + 1).reshape(-1)

    def update_sums(self) -> None:
        """Advance ``S`` to the newest sample (call once per push while S is in use)."""
        if self.sums_time != self.t - 1:
            self.rebuild_sums()
            return
        d, p = self._diff, self._p
        _subtract(self._lagged[p], self._x[p], d)
        _square(d, d)
        d.dot(self._scale, self.E[self.t % (self.m + 1)])
        self._ones.dot(self.E, self.S)
        self.sums_time = self.t

    def rebuild_sums(self) -> None:
        """Recompute E and S exactly from the stored samples."""
        for age in range(min(self.m + 1, self.t + 1)):
            d = self.rows(age + 1, self.lags) - self.rows(age, 1)
            self.E[(self.t - age) % (self.m + 1)] = (d * d) @ self._scale
        self.E.sum(axis=0, out=self.S)
        self.sums_time = self.t
