"""Paper B's MPC, Eq. (9)-(13) (PAPER_B.md §1, §4.4; finding F13): DPP, the fast paths (Riccati
interior point, Clarabel on the same data) against the cvxpy problem, the Riccati Newton
direction against a dense KKT solve, the unconstrained solution against a condensed
least-squares oracle, parameter sensitivity, active constraints, failures, settings."""

from __future__ import annotations

import numpy as np
import pytest

import planners.mpc as mpc_module
from cosim import kernels
from planners import _mpc_ipm
from planners._mpc_qp import ClarabelQP, RiccatiQP
from planners.demos import healthy_demonstrations, resample, stack_phase
from planners.mpc import MPCError, MPCSettings, SafeMPC
from planners.promp import ProMP

T, N, DT = 6.0, 25, 0.02
TIGHT = 1e-13            # Clarabel tolerances for comparisons (the cost is flat along some U)


@pytest.fixture(scope="module")
def promp():
    q, dq = stack_phase([resample(d) for d in healthy_demonstrations(3, 10, seed=1)][:7])
    return ProMP().fit(q, dq)


def y_ref(promp, t0):
    z = np.clip((t0 + DT * np.arange(1, N + 1)) / T, 0, 1)
    q, qd, _ = promp.mean(z, T)
    return np.vstack([q.T, qd.T])


@pytest.fixture(scope="module")
def solvers():
    """The three solvers at tight tolerances: fast (Riccati), clarabel, cvxpy."""
    return {name: SafeMPC(solver=name, tol=TIGHT) for name in ("fast", "clarabel", "cvxpy")}


def random_case(promp, rng):
    t0 = rng.uniform(0, T)
    q, qd, _ = promp.mean(np.array([t0 / T]), T)
    x0 = np.concatenate([[rng.uniform(0, 4)], q[0] + rng.normal(0, 0.05, 3),
                         np.clip(qd[0] + rng.normal(0, 0.1, 3), -1.4, 1.4)])
    return dict(x0=x0, g=rng.normal(0, 2, 3), y_ref=y_ref(promp, t0),
                d_s=rng.normal(0, 0.05), s_safe=rng.uniform(1, 4))


def test_cvxpy_problem_is_dpp_with_the_five_parameters():
    prob = SafeMPC(solver="cvxpy").problem
    assert prob.is_dpp()
    assert sorted(p.name() for p in prob.parameters()) == ["WY", "d_s", "g", "s_safe", "x0"]
    assert prob.is_qp()


@pytest.mark.parametrize("name", ["fast", "clarabel"])
def test_fast_paths_solve_the_same_qp_as_cvxpy_at_random_parameters(promp, solvers, name):
    fast, slow = solvers[name], solvers["cvxpy"]
    assert isinstance(fast._qp_solver(name), RiccatiQP if name == "fast" else ClarabelQP)
    rng = np.random.default_rng(0)
    active_slack = 0
    for _ in range(40):
        case = random_case(promp, rng)
        a, b = fast.solve(**case), slow.solve(**case)
        assert a.ok and b.ok and b.status == "Solved", (a.status, b.status)
        np.testing.assert_allclose(a.U, b.U, rtol=0, atol=1e-6)
        np.testing.assert_allclose(a.X, b.X, rtol=0, atol=1e-6)
        np.testing.assert_allclose(a.eps, b.eps, rtol=0, atol=1e-6)
        assert a.cost == pytest.approx(b.cost, rel=1e-10)
        active_slack += a.eps.max() > 1e-3
    assert active_slack >= 5                # the soft constraint is active in some cases


def test_riccati_newton_direction_equals_the_dense_kkt_solve(promp):
    """One interior-point Newton system of planners/_mpc_ipm.py at a random interior point,
    against numpy's solve of the full KKT matrix [[H + G^T D G, A_eq^T], [A_eq, 0]]."""
    mpc = SafeMPC(solver="fast")
    d = mpc._qp_solver("fast").data
    rng = np.random.default_rng(5)
    case = random_case(promp, rng)
    d.update(case["x0"], case["g"], case["d_s"], mpc._wy * case["y_ref"], case["s_safe"])
    n, nx, nv, M = 3, 7, d.n_var, d.n_in
    z = rng.normal(0, 0.1, nv)
    x = case["x0"]
    for i in range(N):                                   # on the dynamics, as the iterates are
        _mpc_ipm._roll(x, z[d._iu0 + i * n:d._iu0 + (i + 1) * n], case["g"], DT, case["d_s"],
                       n, z[i * nx:(i + 1) * nx])
        x = z[i * nx:(i + 1) * nx]
    t, lam = rng.uniform(1e-3, 2, M), rng.uniform(1e-3, 3e3, M)
    G = np.zeros((M, nv))
    for r in range(M):
        G[r, d.pos1[r]] += d.coef1[r]
        if d.pos2[r] >= 0:
            G[r, d.pos2[r]] += d.coef2[r]
    rp = G @ z + t - d.h
    rc = t * lam - 0.7
    grad = d.P_diag * z + d.c + G.T @ lam
    work = _mpc_ipm.workspace(N, n, M)
    dz, dt_, dl = np.empty(nv), np.empty(M), np.empty(M)
    A_eq = d.A[:d.n_eq].toarray()
    KKT = np.block([[np.diag(d.P_diag) + G.T @ ((lam / t)[:, None] * G), A_eq.T],
                    [A_eq, np.zeros((d.n_eq, d.n_eq))]])
    for store, rc_k in ((True, rc), (False, rc + 0.3)):     # factorize, then reuse it
        assert _mpc_ipm._newton(t, lam, rp, rc_k, grad, d.P_diag, d.pos1, d.coef1, d.pos2,
                                d.coef2, case["g"], DT, N, n, dz, dt_, dl, work, store)
        rhs = -(grad + G.T @ ((lam * rp - rc_k) / t))
        ref = np.linalg.solve(KKT, np.concatenate([rhs, np.zeros(d.n_eq)]))[:nv]
        np.testing.assert_allclose(dz, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
        dt_ref = -rp - G @ ref
        np.testing.assert_allclose(dt_, dt_ref, rtol=0, atol=1e-9 * np.abs(dt_ref).max())
        np.testing.assert_allclose(dl, -(rc_k + lam * dt_ref) / t, rtol=1e-8, atol=1e-6)


def test_fast_falls_back_to_clarabel_without_numba(monkeypatch):
    monkeypatch.setitem(kernels._kernels, mpc_module._IPM_KERNELS,
                        {"error": ImportError("numba disabled by the test"), "warned": True})
    mpc = SafeMPC(solver="fast")
    assert isinstance(mpc._qp_solver("fast"), ClarabelQP)
    assert mpc.solve(np.zeros(7), np.zeros(3), np.zeros((6, N))).ok


def condensed_oracle(mpc, x0, g, y, d_s):
    """Without inequalities Eq. (13) is least squares in U: x_i = F_i x0 + G_i U + h_i by
    rolling Eq. (10)-(12) forward; solve the normal equations with numpy."""
    n, nx = 3, 7
    A = np.eye(nx)
    A[0, 1 + n:] = DT * g
    A[1:1 + n, 1 + n:] = DT * np.eye(n)
    B = np.zeros((nx, n))
    B[1 + n:] = DT * np.eye(n)
    c = np.zeros(nx)
    c[0] = d_s
    Gm = np.zeros((N * nx, N * n))
    h = np.zeros(N * nx)
    x_free, blocks = x0.copy(), []
    for i in range(N):                       # x_(i+1) = A x_i + B u_i + c
        x_free = A @ x_free + c
        blocks = [A @ b for b in blocks] + [B]
        for k, blk in enumerate(blocks):
            Gm[i * nx:(i + 1) * nx, k * n:(k + 1) * n] = blk
        h[i * nx:(i + 1) * nx] = x_free
    W = np.tile(mpc.w_state, N)
    xr = np.vstack([np.zeros(N), y]).T.ravel()
    R = np.tile(mpc.w_input, N)
    H = Gm.T @ (W[:, None] * Gm) + np.diag(R)
    U = np.linalg.solve(H, Gm.T @ (W * (xr - h)))
    return U.reshape(N, n).T


@pytest.mark.parametrize("solver", ["fast", "clarabel", "cvxpy"])
def test_unconstrained_solution_equals_the_condensed_least_squares_oracle(promp, solver):
    far = dict(q_min_rad=[-1e3] * 3, q_max_rad=[1e3] * 3, v_max_rad_s=1e3, a_max_rad_s2=1e4,
               s_safe=1e6)
    mpc = SafeMPC(solver=solver, tol=TIGHT, **far)
    rng = np.random.default_rng(1)
    for _ in range(5):
        case = random_case(promp, rng)
        case["s_safe"] = 1e6
        res = mpc.solve(**case)
        assert res.ok
        U = condensed_oracle(mpc, case["x0"], case["g"], case["y_ref"], case["d_s"])
        np.testing.assert_allclose(res.U, U, rtol=0, atol=1e-6)
        assert np.abs(res.eps).max() < 1e-7


def test_a_parameter_change_moves_the_solution(promp, solvers):
    fast = solvers["fast"]
    rng = np.random.default_rng(2)
    case = random_case(promp, rng)
    case["x0"][0] = 2.0
    base = fast.solve(**case)
    for key, value in (("g", case["g"] + 1.0), ("y_ref", case["y_ref"] + 0.05),
                       ("s_safe", 1.5), ("d_s", 0.1)):
        moved = fast.solve(**{**case, key: value})
        assert moved.ok and np.abs(moved.U - base.U).max() > 1e-3, key
    # the score term pulls the plan against g: moving along -g lowers the predicted s
    zero_g = fast.solve(**{**case, "g": np.zeros(3)})
    g = case["g"]
    assert g @ base.X[4:, :].sum(1) < g @ zero_g.X[4:, :].sum(1)


def test_constraints_are_active_where_expected(promp, solvers):
    x0 = np.array([0.0, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0])
    g = np.zeros(3)
    q_max = solvers["fast"].q_max
    for mpc in solvers.values():
        # a reference beyond q_max on joint 1 and a step on joint 3
        y = np.zeros((6, N))
        y[0] = q_max[0] + 1.0
        y[1] = 0.5
        y[2] = 1.5
        res = mpc.solve(x0, g, y)
        q1, v, u = res.X[1], res.X[4:], res.U
        assert q1.max() <= q_max[0] + 1e-7
        assert np.abs(v).max() <= 1.5 + 1e-7 and np.abs(v).max() > 1.5 - 1e-6   # v_max active
        assert abs(u[2, 0]) == pytest.approx(5.0, abs=1e-6)                        # a_max active
        # soft score bound: s_1 = s_0 + dt g.v_0 + d_s is fixed by x0, so eps_1 = s_1 - s_safe
        x_hot = x0.copy()
        x_hot[0] = 3.5
        res = mpc.solve(x_hot, np.array([2.0, 0.0, 0.0]), np.vstack([x0[1:4, None] * np.ones(N),
                                                                     np.zeros((3, N))]),
                        d_s=0.01, s_safe=3.0)
        assert res.eps[0] == pytest.approx(3.5 + 0.01 - 3.0, abs=1e-6)
        # the plan lowers s as fast as it may: joint 1 decelerates at -a_max at first, and s
        # falls once -dt g v outweighs d_s
        np.testing.assert_allclose(res.U[0, :3], -5.0, atol=1e-6)
        assert res.X[0, -1] < res.X[0, 1] - 0.5
        assert np.all(res.X[0, 1:] <= 3.0 + res.eps + 1e-7)
        # far above q_max within the horizon the joint rests at q_max
        assert q1[-1] == pytest.approx(q_max[0], abs=1e-6) or q1[-1] < q_max[0]


def test_a_failed_solve_returns_its_status_and_never_raises(promp):
    expected = {"fast": "MaxIterations", "clarabel": "PrimalInfeasible", "cvxpy": "infeasible"}
    for solver, status in expected.items():
        mpc = SafeMPC(solver=solver)
        x0 = np.array([0.0, 2.2, 0.0, 0.0, 1.5, 0.0, 0.0])      # beyond q_max and rising
        res = mpc.solve(x0, np.zeros(3), np.zeros((6, N)))
        assert not res.ok and res.status == status and np.all(res.u0 == 0)
        res = mpc.solve(np.full(7, np.nan), np.zeros(3), np.zeros((6, N)))
        assert not res.ok and res.status == "non-finite input: x0"
        ok = mpc.solve(np.zeros(7), np.zeros(3), np.zeros((6, N)))      # and it recovers
        assert ok.ok
    with pytest.raises(MPCError, match=r"expected x0 \(7,\), g \(3,\), y_ref \(6, 25\)"):
        mpc.solve(np.zeros(6), np.zeros(3), np.zeros((6, N)))


@pytest.mark.parametrize("bad, message", [
    (dict(q_min_rad=[0.0, 0.0]), "q_min_rad: expected 3 finite values"),
    (dict(q_min_rad=[1.0, 0.0, 0.0], q_max_rad=[0.5, 1.0, 1.0]), "below q_max_rad"),
    (dict(r_weight=0.0), "r_weight must be > 0"),
    (dict(v_max_rad_s=[1.0, -1.0, 1.0]), "v_max_rad_s must be > 0"),
    (dict(horizon=0), "horizon"),
    (dict(q_pos_wieght=1.0), "Extra inputs are not permitted"),
])
def test_settings_are_checked(bad, message):
    with pytest.raises(ValueError, match=message):
        MPCSettings(**bad)
