"""Paper B's MPC (Eq. (10)-(13), finding F13) on QPs recorded in the closed-loop episode,
against an exact oracle: the equality-constrained QP on the active set, solved densely by
numpy, with the active set corrected until the KKT conditions hold (primal feasibility,
nonnegative multipliers; stationarity holds by construction).

The QPs (tests/planners/data/mpc_closed_loop_qps.npz) are every 10th solve of
scenarios/paper_b/episode.yaml and of its soft-bound variant (score above s_safe), written by
``python benchmarks/bench_paper_b_episode.py --save-qps ...``. They are harder than random
ones: |ds/dq| up to 130 (the wearer-closed score rate), the soft constraint's slack active,
bounds active with multipliers near zero, so a gap-based stop leaves U visibly off (R = 1e-2
makes the cost flat along U): the interior point alone at tol 1e-8 was up to 0.09 rad/s^2
off, cvxpy/Clarabel at 1e-13 up to 2e-4."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planners.mpc import SafeMPC

QPS = Path(__file__).parent / "data" / "mpc_closed_loop_qps.npz"
KEYS = ("x0", "g", "y_ref", "d_s", "s_safe")


@pytest.fixture(scope="module")
def cases() -> list[dict]:
    data = np.load(QPS)
    return [{k: (float(data[k][i]) if data[k].ndim == 1 else data[k][i]) for k in KEYS}
            for i in range(len(data["x0"]))]


def g_matrix(d) -> np.ndarray:  # noqa: ANN001 - QPData
    G = np.zeros((d.n_in, d.n_var))
    for r in range(d.n_in):
        G[r, d.pos1[r]] += d.coef1[r]
        if d.pos2[r] >= 0:
            G[r, d.pos2[r]] += d.coef2[r]
    return G


def kkt_solve(d, G: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """min 1/2 z^T P z + c^T z s.t. A_eq z = b_eq, G_A z = h_A: one dense KKT solve."""
    A_eq, b_eq = d.A[:d.n_eq].toarray(), d.b[:d.n_eq]
    GA = G[active]
    nv, ne, na = d.n_var, d.n_eq, int(active.sum())
    K = np.zeros((nv + ne + na, nv + ne + na))
    K[:nv, :nv] = np.diag(d.P_diag)
    K[:nv, nv:nv + ne], K[nv:nv + ne, :nv] = A_eq.T, A_eq
    K[:nv, nv + ne:], K[nv + ne:, :nv] = GA.T, GA
    sol = np.linalg.solve(K, np.concatenate([-d.c, b_eq, d.h[active]]))
    return sol[:nv], sol[nv + ne:]


def exact_solution(d, z_guess: np.ndarray, rounds: int = 40) -> np.ndarray:  # noqa: ANN001
    """The QP's solution from an active-set guess (rows within 1e-6 of their bound at
    ``z_guess``): add the most violated row or drop the most negative multiplier until the
    KKT conditions hold to 1e-10."""
    G = g_matrix(d)
    active = d.h - G @ z_guess < 1e-6
    for _ in range(rounds):
        z, lam = kkt_solve(d, G, active)
        viol = G[~active] @ z - d.h[~active]
        worst_v = viol.max() if viol.size else -np.inf
        worst_l = -lam.min() if lam.size else -np.inf
        if worst_v <= 1e-10 and worst_l <= 1e-10:
            return z
        if worst_l >= worst_v:
            active[np.flatnonzero(active)[lam.argmin()]] = False
        else:
            active[np.flatnonzero(~active)[viol.argmax()]] = True
    raise AssertionError("the active-set oracle did not reach the KKT conditions")


@pytest.fixture(scope="module")
def exact(cases) -> list[np.ndarray]:
    """The exact solutions, started from cvxpy's (Clarabel at tolerance 1e-13)."""
    cv = SafeMPC(solver="cvxpy", tol=1e-13)
    d = SafeMPC(solver="clarabel")._qp_solver("clarabel").data
    out = []
    for case in cases:
        b = cv.solve(**case)
        d.update(case["x0"], case["g"], case["d_s"], cv._wy * case["y_ref"], case["s_safe"])
        z_guess = np.concatenate([b.X[:, 1:].T.ravel(), b.U.T.ravel(), b.eps])
        out.append(exact_solution(d, z_guess))
    return out


def test_the_recorded_qps_are_the_hard_closed_loop_ones(cases, exact):
    d = SafeMPC(solver="clarabel")._qp_solver("clarabel").data
    eps = np.array([d.unpack(z, c["x0"])[2].max() for z, c in zip(exact, cases)])
    g = np.array([np.linalg.norm(c["g"]) for c in cases])
    assert len(cases) == 70
    assert (eps > 1e-3).sum() >= 10               # the soft bound's slack is active
    assert g.max() > 50.0                         # the wearer-closed score rate


def test_fast_path_equals_the_exact_solution_at_its_default_tolerance(cases, exact):
    mpc = SafeMPC()                                                  # "fast", tol 1e-8
    d = mpc._qp_solver("fast").data
    polished = 0
    for case, z in zip(cases, exact):
        res = mpc.solve(**case)
        assert res.ok and res.status == "Solved", res.status
        X, U, eps = d.unpack(z, case["x0"])
        np.testing.assert_allclose(res.U, U, rtol=0, atol=1e-8)
        np.testing.assert_allclose(res.X, X, rtol=0, atol=1e-8)
        np.testing.assert_allclose(res.eps, eps, rtol=0, atol=1e-8)
        polished += res.polishes > 0
        assert res.iterations <= 20                  # closed-loop solves converge quickly
    assert polished == len(cases)


def test_a_gap_based_stop_is_not_enough_on_these_qps(cases, exact):
    """Why the fast path polishes: Clarabel on the same data at its default tolerance (a gap
    test, as the interior point alone) is far from the exact solution on some solves."""
    clarabel = SafeMPC(solver="clarabel")
    d = clarabel._qp_solver("clarabel").data
    worst = max(float(np.abs(clarabel.solve(**c).U - d.unpack(z, c["x0"])[1]).max())
                for c, z in zip(cases, exact))
    assert worst > 1e-5


@pytest.fixture(scope="module")
def solvers() -> dict[str, SafeMPC]:
    return {"fast": SafeMPC(), "cvxpy": SafeMPC(solver="cvxpy", tol=1e-13)}


def cost(d, z: np.ndarray) -> float:  # noqa: ANN001 - QPData
    return float(0.5 * z @ (d.P_diag * z) + d.c @ z)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31 - 1), g_scale=st.sampled_from([0.5, 5.0, 50.0, 150.0]),
       s0=st.floats(0.0, 12.0), s_safe=st.floats(0.5, 4.0))
def test_fast_path_on_random_problems_across_scales(solvers, seed, g_scale, s0, s_safe):
    """Any score, gradient scale (the closed loop reaches |ds/dq| ~ 130) and bound, with the
    plan starting inside its bounds: the fast path's point is feasible and optimal to its
    tolerance (cost within 1e-8 of the exact one, relative); where its polish was accepted it
    is the exact solution (1e-8). A polish rejected on a degenerate set (a bound met with a
    multiplier near zero) leaves the interior point's accuracy: on 400 examples U was then up
    to 6.5e-6 rad/s^2 off, as the cost is flat along U."""
    rng = np.random.default_rng(seed)
    mpc = solvers["fast"]
    q0 = rng.uniform(mpc.q_min + 0.1, mpc.q_max - 0.1)
    x0 = np.concatenate([[s0], q0, rng.uniform(-1.0, 1.0, 3)])
    y_ref = np.vstack([q0[:, None] + rng.normal(0, 0.2, (3, 25)).cumsum(1) * 0.1,
                       rng.normal(0, 0.5, (3, 25))])
    case = dict(x0=x0, g=rng.normal(0, g_scale, 3), y_ref=y_ref, d_s=float(rng.normal(0, 0.02)),
                s_safe=s_safe)
    b = solvers["cvxpy"].solve(**case)
    assert b.ok
    d = SafeMPC(solver="clarabel")._qp_solver("clarabel").data
    d.update(x0, case["g"], case["d_s"], mpc._wy * y_ref, s_safe)
    z = exact_solution(d, np.concatenate([b.X[:, 1:].T.ravel(), b.U.T.ravel(), b.eps]))
    res = mpc.solve(**case)
    assert res.ok and res.status == "Solved" and res.polishes > 0
    zf = np.concatenate([res.X[:, 1:].T.ravel(), res.U.T.ravel(), res.eps])
    A_eq, b_eq = d.A[:d.n_eq].toarray(), d.b[:d.n_eq]
    assert np.abs(A_eq @ zf - b_eq).max() <= 1e-9 * (1 + np.abs(b_eq).max())
    assert (g_matrix(d) @ zf - d.h).max() <= 1e-9 * (1 + np.abs(d.h).max())
    c_exact, size = cost(d, z), max(1.0, abs(cost(d, z)))
    assert abs(cost(d, zf) - c_exact) <= 1e-8 * size     # (below only by its 1e-9 infeasibility)
    X, U, eps = d.unpack(z, x0)
    if np.abs(res.U - U).max() > 1e-8:            # not the exact point: the polish was rejected
        assert np.abs(res.U - U).max() < 1e-4
