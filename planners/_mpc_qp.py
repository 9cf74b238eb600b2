"""The fast paths of paper B's MPC (planners/mpc.py): the same QP as the cvxpy problem, built
once as sparse data (:class:`QPData`) whose changing entries are overwritten in place before
each solve (no canonicalization per solve; DESIGN.md: cvxpy's parameter-to-data step alone
costs about 1.4 ms at this size), solved by Clarabel (:class:`ClarabelQP`) or by the
structured interior-point kernel of :mod:`planners._mpc_ipm` (:class:`RiccatiQP`, numba).

Decision vector ``z = [x_1 .. x_Np, u_0 .. u_(Np-1), eps_1 .. eps_Np]`` with
``x_i = [s_i, q_i (n), v_i (n)]`` (2n + 1), ``u_i`` (n), ``eps_i`` (1). Clarabel solves
``min 1/2 z^T P z + c^T z  s.t.  A z + slack = b, slack in {0}^(Np (2n+1)) x R_+^m``:

* rows 0 .. Np (2n+1) - 1, zero cone: the dynamics Eq. (10)-(12) defining x_(i+1); x_0 is
  moved to b. The entries ``-dt g_j`` of the s rows (Eq. (11), g = ds/dq) change per solve.
* then the inequalities of PAPER_B.md §1 (13)(d): ``q_min <= q_i <= q_max``, ``|v_i| <= v_max``
  (i = 1..Np), ``|u_i| <= a_max`` (i = 0..Np-1), ``s_i - eps_i <= s_safe``, ``eps_i >= 0``.
* cost Eq. (13) with reading (a): ``P = 2 diag(Q_s, Q_q, Q_v | R | 0)``,
  ``c = [-2 WY | 0 | rho]`` with WY = Q_y Y_ref (the constant ``Y_ref^T Q_y Y_ref`` dropped, as
  in the cvxpy problem).

Per solve only ``b`` (x0, g.v0, d_s, s_safe), ``c`` (WY) and the g entries of A change; P and
the sparsity pattern never do, so Clarabel keeps its symbolic factorization and equilibration
(data updates need ``presolve_enable = False``). The Riccati kernel reads the same
inequality rows (as index arrays), the same P and c, and applies the dynamics by stage.
"""

from __future__ import annotations

from types import ModuleType

import clarabel
import numpy as np
from scipy import sparse

OK_STATUSES = ("Solved", "AlmostSolved")


class QPData:
    """The MPC QP for ``n`` joints and horizon ``N``: P, c, A, b and the inequality rows."""

    def __init__(self, n: int, N: int, dt: float, w_state: np.ndarray, w_input: np.ndarray,
                 slack_weight: float, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray,
                 a_max: np.ndarray):
        self.n, self.N, self.dt = n, N, dt
        nx = self.nx = 2 * n + 1
        self.n_var = N * nx + N * n + N
        self._iu0, self._ie0 = N * nx, N * nx + N * n
        rows, cols, vals = [], [], []

        def put(r: int, c: int, v: float) -> None:
            rows.append(r)
            cols.append(c)
            vals.append(v)

        g_entries = []                                    # (row, col) of -dt g_j
        for i in range(N):                               # Eq. (10)-(12): defines x_(i+1)
            r0 = i * nx
            for r in range(nx):
                put(r0 + r, self._ix(i + 1, r), 1.0)
                if i >= 1:
                    put(r0 + r, self._ix(i, r), -1.0)
            if i >= 1:
                for j in range(n):
                    g_entries.append((r0, self._ix(i, 1 + n + j)))
                    put(r0, self._ix(i, 1 + n + j), 1.0)          # placeholder, kept nonzero
                    put(r0 + 1 + j, self._ix(i, 1 + n + j), -dt)
            for j in range(n):
                put(r0 + 1 + n + j, self._iu(i, j), -dt)
        self.n_eq = N * nx
        r = self.n_eq
        b_in = []
        for i in range(1, N + 1):                        # PAPER_B.md §1 (13)(d)
            for j in range(n):
                put(r, self._ix(i, 1 + j), 1.0)
                put(r + 1, self._ix(i, 1 + j), -1.0)
                put(r + 2, self._ix(i, 1 + n + j), 1.0)
                put(r + 3, self._ix(i, 1 + n + j), -1.0)
                b_in += [q_max[j], -q_min[j], v_max[j], v_max[j]]
                r += 4
        for i in range(N):
            for j in range(n):
                put(r, self._iu(i, j), 1.0)
                put(r + 1, self._iu(i, j), -1.0)
                b_in += [a_max[j], a_max[j]]
                r += 2
        self._s_rows = []
        for i in range(1, N + 1):
            put(r, self._ix(i, 0), 1.0)
            put(r, self._ie0 + i - 1, -1.0)
            put(r + 1, self._ie0 + i - 1, -1.0)
            self._s_rows.append(r)
            b_in += [0.0, 0.0]
            r += 2
        self.n_in = r - self.n_eq
        A = sparse.coo_matrix((vals, (rows, cols)), shape=(r, self.n_var)).tocsc()
        A.sort_indices()
        self.A = A
        self._g_pos = np.array([_csc_index(A, rr, cc) for rr, cc in g_entries],
                               dtype=np.int64).reshape(max(N - 1, 0), n)
        self.b = np.concatenate([np.zeros(self.n_eq), b_in])
        self._s_rows = np.asarray(self._s_rows)
        self.soft_rows = self._s_rows - self.n_eq                   # the same rows of h
        p = np.zeros(self.n_var)
        p[: N * nx] = np.tile(2.0 * np.asarray(w_state), N)
        p[self._iu0:self._ie0] = np.tile(2.0 * np.asarray(w_input), N)
        self.P = sparse.diags(p, format="csc")
        self.c = np.zeros(self.n_var)
        self.c[self._ie0:] = slack_weight
        self._wy = self.c[: N * nx].reshape(N, nx)[:, 1:]           # view: -2 WY^T goes here
        self.P_diag = p
        # the inequality rows as coef1 z[pos1] + coef2 z[pos2] <= h (pos2 = -1: one variable)
        r_all, c_all, v_all = np.asarray(rows), np.asarray(cols), np.asarray(vals, dtype=float)
        keep = r_all >= self.n_eq
        order = np.lexsort((c_all[keep], r_all[keep]))
        r_in = r_all[keep][order] - self.n_eq
        c_in, v_in = c_all[keep][order], v_all[keep][order]
        first = np.r_[True, r_in[1:] != r_in[:-1]]
        self.pos1, self.coef1 = c_in[first].astype(np.int64), v_in[first]
        self.pos2 = np.full(self.n_in, -1, dtype=np.int64)
        self.coef2 = np.zeros(self.n_in)
        self.pos2[r_in[~first]] = c_in[~first]
        self.coef2[r_in[~first]] = v_in[~first]
        self.h = self.b[self.n_eq:]                                  # a view into b

    def _ix(self, i: int, r: int) -> int:
        return (i - 1) * self.nx + r

    def _iu(self, i: int, j: int) -> int:
        return self._iu0 + i * self.n + j

    def update(self, x0: np.ndarray, g: np.ndarray, d_s: float, WY: np.ndarray,
               s_safe: float) -> None:
        """Overwrite the entries that change between solves. ``WY`` is (2n, N)."""
        n, dt = self.n, self.dt
        self.A.data[self._g_pos] = -dt * g                    # Eq. (11): s rows, i >= 1
        b = self.b
        b[0:self.n_eq:self.nx] = d_s                          # s rows: + d_s
        b[0] = x0[0] + dt * (g @ x0[1 + n:]) + d_s            # x_1 from x_0 (Eq. (10))
        b[1:1 + n] = x0[1:1 + n] + dt * x0[1 + n:]
        b[1 + n:1 + 2 * n] = x0[1 + n:]
        b[self._s_rows] = s_safe
        self._wy[:] = -2.0 * WY.T

    def unpack(self, z: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X (2n+1, N+1) with x_0, U (n, N), eps (N) from z."""
        N, nx = self.N, self.nx
        X = np.empty((nx, N + 1))
        X[:, 0] = x0
        X[:, 1:] = z[: N * nx].reshape(N, nx).T
        U = z[self._iu0:self._ie0].reshape(N, self.n).T
        return X, U, z[self._ie0:].copy()


class ClarabelQP:
    """Clarabel on a :class:`QPData`, built once; each solve updates its data in place."""

    def __init__(self, data: QPData, solver_settings: dict):
        self.data = data
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        # iterative refinement off: 1.5-5x faster here (it dominated the KKT solves) and the
        # same agreement with the cvxpy problem (tests/planners/test_mpc.py)
        settings.iterative_refinement_enable = False
        for key, value in solver_settings.items():
            setattr(settings, key, value)
        self.settings = settings
        cones = [clarabel.ZeroConeT(data.n_eq), clarabel.NonnegativeConeT(data.n_in)]
        self.solver = clarabel.DefaultSolver(data.P, data.c, data.A, data.b, cones, settings)
        #: iterations of the last solve (no polish: ``polishes`` stays 0)
        self.iterations = self.polishes = 0

    def solve(self, x0: np.ndarray, g: np.ndarray, d_s: float, WY: np.ndarray,
              s_safe: float) -> tuple[str, np.ndarray | None]:
        """Returns the status name and z (None unless solved)."""
        d = self.data
        d.update(x0, g, d_s, WY, s_safe)
        self.solver.update(A=d.A.data, b=d.b, q=d.c)
        sol = self.solver.solve()
        self.iterations = int(sol.iterations)
        status = str(sol.status).rsplit(".", 1)[-1]
        if status not in OK_STATUSES:
            return status, None
        return status, np.asarray(sol.x)


class RiccatiQP:
    """The structured interior-point kernel (:mod:`planners._mpc_ipm`) on a :class:`QPData`."""

    STATUS = {1: "Solved", 2: "MaxIterations", 3: "NumericalError", 4: "AlmostSolved"}

    def __init__(self, data: QPData, kernel: ModuleType, tol: float, max_iter: int = 60):
        self.data, self.kernel, self.tol, self.max_iter = data, kernel, tol, max_iter
        self.z = np.zeros(data.n_var)
        #: interior-point iterations and polish factorizations of the last solve
        self.iterations = self.polishes = 0

    def solve(self, x0: np.ndarray, g: np.ndarray, d_s: float, WY: np.ndarray,
              s_safe: float) -> tuple[str, np.ndarray | None]:
        d, k = self.data, self.kernel
        k.prepare(WY, s_safe, d.soft_rows, d.c, d.h)     # only f and h change (module doc)
        code, self.iterations, self.polishes = k.solve_qp(
            x0, g, d_s, d.c, d.h, d.P_diag, d.pos1, d.coef1, d.pos2, d.coef2, d.dt,
            d.N, d.n, self.tol, self.max_iter, self.z)
        status = self.STATUS[code]
        return (status, self.z.copy()) if status in OK_STATUSES else (status, None)


def _csc_index(A: sparse.csc_matrix, row: int, col: int) -> int:
    lo, hi = A.indptr[col], A.indptr[col + 1]
    k = lo + int(np.searchsorted(A.indices[lo:hi], row))
    if k >= hi or A.indices[k] != row:
        raise RuntimeError(f"entry ({row}, {col}) is not in the sparsity pattern")
    return k
