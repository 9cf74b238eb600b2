"""The numba step of the SVR planner (planners/_svr_numba.py) against the numpy step.

Oracle: the numpy backend, the reference implementation of Eq. (20)-(48) (itself tested
against batch KKT solves in test_svr_planner.py), run on the same inputs. The numba step
repeats its operations in the same order (see the module docstring), so the two agree to
rounding: 1e-12 relative is asked for, 0 is found where numba's exp is numpy's.
"""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import planners.svr as svr_module
from cosim import kernels
from planners import _svr_numba
from planners.svr import SVRMotionPlanner, SVRPlanner

CS = 250.0
CP = np.array([[1.0, 0.2], [0.2, 0.8]])
# 1e-12 holds when numba's exp rounds like numpy's (libm on both sides, CPUs without AVX512F);
# otherwise a one-ulp difference in exp is amplified by cond(Pi) ~ 3e5 (Eq. (49)) to the
# recursion's own rounding level, ~1e-7 in Pi^-1 (see planners/_svr_math.py, "Accuracy")
TOL = 1e-12 if _svr_numba.exp_matches_numpy() else 1e-6


def inputs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth q_bar with sensor-like noise, z_delta and xi (n x 2), at 250 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / CS
    f = rng.uniform(0.2, 0.6, size=(3, 2))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 2))
    q = 0.3 * np.sin(2 * np.pi * f[0] * t[:, None] + ph[0]) + 1e-4 * rng.standard_normal((n, 2))
    zd = 0.2 * np.cos(2 * np.pi * f[1] * t[:, None] + ph[1])
    xi = 0.05 * np.sin(2 * np.pi * f[2] * t[:, None] + ph[2])
    return q, zd, xi


def counting(pl: SVRMotionPlanner) -> list[int]:
    """Count the calls of the planner's compiled step (to prove the fast path ran)."""
    calls: list[int] = []
    kernel = pl._kernel

    def wrapped(*args):
        calls.append(1)
        return kernel(*args)

    pl._kernel = wrapped
    return calls


def rel(a, b) -> float:
    b = np.asarray(b)
    return float(np.abs(np.asarray(a) - b).max() / max(np.abs(b).max(), 1e-300))


def run_both(m: int, mu: int, n: int, seed: int, learn=lambda j: True, c_Q: float = 1e-4,
             events=None):
    """Step a numpy and a numba planner on the same inputs; return both and their outputs."""
    Q, ZD, XI = inputs(n, seed)
    pls = [SVRMotionPlanner(2, m, mu, c_Q, 1.0, CP, CS, backend=b) for b in ("numpy", "numba")]
    assert [p.backend for p in pls] == ["numpy", "numba"]
    calls = counting(pls[1])
    out = np.zeros((2, n, 6))
    for j in range(n):
        for k, pl in enumerate(pls):
            if events and j in events:
                events[j](pl)
            out[k, j] = pl.step(Q[j], ZD[j], XI[j], learn(j))
    return pls, out, calls


def assert_same_state(a: SVRMotionPlanner, b: SVRMotionPlanner) -> None:
    assert rel(b.svr.P, a.svr.P) <= TOL                       # Pi^-1, Eq. (41)-(48)
    ta, ba = a.theta_b()
    tb, bb = b.theta_b()
    assert rel(tb, ta) <= TOL and rel(bb, ba) <= TOL          # Eq. (36)
    np.testing.assert_array_equal(b.svr.slot_time, a.svr.slot_time)
    assert (b.k, b.n_updates, b.svr.n_added, b.hist.t) == (a.k, a.n_updates, a.svr.n_added,
                                                           a.hist.t)


def test_numba_equals_numpy_over_5000_steps_at_m_mu_50():
    m = mu = 50
    n = 5000 + m + mu + 1
    (a, b), out, calls = run_both(m, mu, n, seed=1)
    first = m + mu + 1                            # first steady step (window full, learning)
    assert len(calls) == n - first                # every steady step ran compiled
    for k, name in enumerate(("r2", "rd", "gamma")):
        sl = slice(2 * k, 2 * k + 2)
        assert rel(out[1, :, sl], out[0, :, sl]) <= TOL, name
    _, _, XI = inputs(n, 1)
    assert np.abs(out[0, first:, 4:] - XI[first:] @ CP.T).max() > 0.1    # the SVR term acts
    assert_same_state(a, b)
    assert b.n_updates == n - m


def test_numba_equals_numpy_across_update_stops_and_resumes():
    m, mu, n = 20, 30, 5000
    stopped = lambda j: 1500 <= j < 1800 or 3000 <= j < 3010
    (a, b), out, calls = run_both(m, mu, n, seed=2, learn=lambda j: not stopped(j))
    assert rel(out[1], out[0]) <= TOL
    assert_same_state(a, b)
    # compiled after the start-up; not while frozen, nor for mu + 1 steps after each resume
    # (gapped window, numpy), nor in the next one (numpy rebuilds the lag sums)
    steady = sum(1 for j in range(m + mu + 1, n) if not stopped(j)) - 2 * (mu + 2)
    assert len(calls) == steady


def test_numba_equals_numpy_in_impedance_mode_and_when_switching():
    m, mu, n = 10, 12, 1200
    events = {0: lambda pl: pl.set_svr_enabled(False), 300: lambda pl: pl.set_svr_enabled(True),
              800: lambda pl: pl.set_svr_enabled(False), 900: lambda pl: pl.set_svr_enabled(True)}
    (a, b), out, calls = run_both(m, mu, n, seed=3, events=events)
    assert rel(out[1], out[0]) <= TOL
    Q, ZD, XI = inputs(n, 3)
    for j in list(range(300 + mu + 1)) + list(range(800, 900 + mu + 1)):
        np.testing.assert_array_equal(out[1, j, 4:], CP @ XI[j])     # gamma = C_p xi exactly
    # a restarted window fills from the switch on (the lag history is already long enough)
    assert len(calls) == (n - 900 - mu - 1) + (800 - 300 - mu - 1)
    assert_same_state(a, b)


@pytest.mark.parametrize("loops", [0, 1])
def test_both_ways_of_the_rank_5_product_equal_numpy(loops):
    # the layout's last entry picks the FMA loops (used where gemm_loops_match_blas() holds)
    # or BLAS for the two small products of the update; both must give numpy's numbers
    m, mu, n = 20, 20, 1500
    Q, ZD, XI = inputs(n, 8)
    a = SVRMotionPlanner(2, m, mu, 1e-4, 1.0, CP, CS, backend="numpy")
    b = SVRMotionPlanner(2, m, mu, 1e-4, 1.0, CP, CS, backend="numba")
    b._layout[-1] = loops
    calls = counting(b)
    for j in range(n):
        assert rel(b.step(Q[j], ZD[j], XI[j]), a.step(Q[j], ZD[j], XI[j])) <= TOL, j
    assert len(calls) == n - m - mu - 1
    assert_same_state(a, b)


def test_refine_option_keeps_the_numpy_step():
    Q, ZD, XI = inputs(400, 4)
    pl = SVRMotionPlanner(2, 10, 10, 1e-4, 1.0, CP, CS, refine_every=50, backend="numba")
    calls = counting(pl)
    ref = SVRMotionPlanner(2, 10, 10, 1e-4, 1.0, CP, CS, refine_every=50, backend="numpy")
    for j in range(400):
        np.testing.assert_array_equal(pl.step(Q[j], ZD[j], XI[j]), ref.step(Q[j], ZD[j], XI[j]))
    assert calls == []


def test_numba_step_rejects_lists_and_wrong_sizes_by_name():
    Q, ZD, XI = inputs(40, 5)
    pl = SVRMotionPlanner(2, 3, 3, 1e-4, 1.0, CP, CS, backend="numba")
    for j in range(20):
        pl.step(Q[j], ZD[j], XI[j])
    assert pl._run >= pl.W                                     # the next step is steady
    with pytest.raises(TypeError, match=r"float64 numpy vectors, found list, ndarray of "
                                        r"float64 \(2,\), ndarray"):
        pl.step([0.1, 0.2], ZD[20], XI[20])
    with pytest.raises(ValueError, match=r"n_q = 2 entries, found 2, 3, 2"):
        pl.step(Q[20], np.zeros(3), XI[20])
    k = pl.k
    out = pl.step(Q[20], ZD[20], XI[20])                       # nothing was changed
    assert pl.k == k + 1 and np.isfinite(out).all()


def test_strided_inputs_are_accepted():
    Q, ZD, XI = inputs(200, 6)
    a = SVRMotionPlanner(2, 5, 5, 1e-4, 1.0, CP, CS, backend="numpy")
    b = SVRMotionPlanner(2, 5, 5, 1e-4, 1.0, CP, CS, backend="numba")
    QF = np.asfortranarray(Q)                                 # rows are strided views
    for j in range(200):
        np.testing.assert_array_equal(b.step(QF[j], ZD[j], XI[j]), a.step(Q[j], ZD[j], XI[j]))


def test_backend_choice_and_fallback(monkeypatch, caplog):
    with pytest.raises(ValueError, match=r"backend must be 'auto', 'numpy' or 'numba', "
                                         r"found 'fortran'"):
        SVRMotionPlanner(2, 3, 3, 1e-4, 1.0, CP, CS, backend="fortran")
    assert SVRMotionPlanner(2, 3, 3, 1e-4, 1.0, CP, CS).backend == "numba"
    monkeypatch.setitem(kernels._kernels, svr_module._KERNELS,
                        {"error": ImportError("No module 'numba'")})
    with pytest.raises(ImportError, match=r"backend 'numba' needs numba, which does not import "
                                          r"or compile here \(ImportError\(\"No module "
                                          r"'numba'\"\)\)"):
        SVRMotionPlanner(2, 3, 3, 1e-4, 1.0, CP, CS, backend="numba")
    with caplog.at_level(logging.WARNING, logger="cosim.kernels"):
        backends = [SVRMotionPlanner(2, 3, 3, 1e-4, 1.0, CP, CS).backend for _ in range(3)]
    assert backends == ["numpy"] * 3
    warnings = [r.getMessage() for r in caplog.records if r.name == "cosim.kernels"]
    assert len(warnings) == 1 and "using the numpy implementation" in warnings[0]  # once


def test_block_backends_agree_through_an_update_stop():
    params = {"m": 8, "mu": 10, "C_p": [[1.0, 0.2], [0.2, 0.8]]}
    blocks = [SVRPlanner({**params, "backend": b}) for b in ("numpy", "numba")]
    assert [blk.core.backend for blk in blocks] == ["numpy", "numba"]
    calls = counting(blocks[1].core)
    Q, ZD, XI = inputs(400, 7)
    for blk in blocks:
        blk.reset()
    for j in range(400):
        outs = []
        for blk in blocks:
            if j == 250:
                blk.set_parameter("update", False)
            blk.q.v[:], blk.z_delta.v[:], blk.xi.v[:] = Q[j], ZD[j], XI[j]
            blk.step(j * 0.004)
            outs.append(np.concatenate([blk.r.v, blk.rd.v, blk.rdd.v, blk.y.v,
                                        blk.window_full.v]))
        assert rel(outs[1], outs[0]) <= TOL, j
    assert len(calls) == 250 - (8 + 10 + 1)


def test_block_backend_parameter_is_checked_and_fixed_during_a_run():
    with pytest.raises(ValidationError, match=r"backend\n  Input should be 'auto', 'numpy' "
                                              r"or 'numba'"):
        SVRPlanner({"backend": "cuda"})
    blk = SVRPlanner({"backend": "numpy"})
    with pytest.raises(ValueError, match=r"parameter 'backend' is fixed during a run"):
        blk.set_parameter("backend", "numba")
    assert blk.p.backend == "numpy" and blk.core.backend == "numpy"


def test_without_numba_auto_falls_back_to_numpy_in_a_fresh_process():
    code = """
import logging, sys
sys.modules["numba"] = None                      # numba cannot be imported in this process
logging.basicConfig(level=logging.WARNING, format="%(name)s:%(message)s")
import numpy as np
from planners.svr import SVRMotionPlanner
print([SVRMotionPlanner(2, 3, 3, 1e-4, 1.0, np.eye(2), 250.0).backend for _ in range(2)])
try:
    SVRMotionPlanner(2, 3, 3, 1e-4, 1.0, np.eye(2), 250.0, backend="numba")
except ImportError as err:
    print("ImportError:", err)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).parents[2])
    assert out.stdout.splitlines()[0] == "['numpy', 'numpy']"
    assert "ImportError: SVRMotionPlanner: backend 'numba' needs numba" in out.stdout
    warned = [ln for ln in out.stderr.splitlines()
              if ln.startswith("cosim.kernels:") and "SVRMotionPlanner" in ln]
    assert len(warned) == 1 and "using the numpy implementation" in warned[0], out.stderr
