"""The numba step of the SVR planner (planners/_svr_numba.py) against the numpy step.

Oracle: the numpy backend, the reference implementation of Eq. (20)-(48) (itself tested
against batch KKT solves in test_svr_planner.py), run on the same inputs. The two agree to
rounding, not to the bit (numpy's exp is its own SIMD code on AVX512F CPUs, numba's is libm's;
BLAS kernels differ per CPU), and the LS-SVR window amplifies rounding: with c_Q = 1e-4
(Eq. (49)) cond(Pi) ~ 3e5, so one ulp in one kernel entry moves Pi^-1 by ~1e-8 relative in a
single step and the planned motion by up to ~1e-7 of its scale over a run. The tolerance is
therefore measured, not assumed: a third planner runs the numpy step with every exp
perturbed by a random ulp (-1, 0, +1), and the backends must agree within 5 times that
planner's distance from numpy. In a well-conditioned configuration (c_Q = 0.1, smooth
inputs) they must agree within 1e-12.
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
from planners.svr import SVRMotionPlanner, SVRPlanner

CS = 250.0
CP = np.array([[1.0, 0.2], [0.2, 0.8]])
#: the backends may differ by this many times the effect of one-ulp noise on exp
ULP_FACTOR = 5.0


def inputs(n: int, seed: int, noise: float = 1e-4
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth q_bar with sensor-like noise, z_delta and xi (n x 2), at 250 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / CS
    f = rng.uniform(0.2, 0.6, size=(3, 2))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 2))
    q = (0.3 * np.sin(2 * np.pi * f[0] * t[:, None] + ph[0])
         + noise * rng.standard_normal((n, 2)))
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


def ulp_exp(seed: int):
    """numpy's exp, then each result moved by a random -1, 0 or +1 ulp."""
    rng = np.random.default_rng(seed)

    def exp(x, out):
        np.exp(x, out)
        step = rng.integers(-1, 2, size=out.shape)
        out[:] = np.where(step > 0, np.nextafter(out, np.inf),
                          np.where(step < 0, np.nextafter(out, -np.inf), out))
        return out

    return exp


class Three:
    """numpy, numba and the numpy step with one-ulp noise on exp, stepped on the same inputs."""

    def __init__(self, monkeypatch, m: int, mu: int, c_Q: float = 1e-4):
        self.pls = [SVRMotionPlanner(2, m, mu, c_Q, 1.0, CP, CS, backend=b)
                    for b in ("numpy", "numba", "numpy")]
        assert [p.backend for p in self.pls] == ["numpy", "numba", "numpy"]
        self.calls = counting(self.pls[1])
        self.monkeypatch = monkeypatch
        self.noisy = ulp_exp(0)

    def step(self, q, zd, xi, learn=True) -> np.ndarray:
        out = [p.step(q, zd, xi, learn).copy() for p in self.pls[:2]]
        with self.monkeypatch.context() as mp:
            mp.setattr(svr_module, "_exp", self.noisy)
            out.append(self.pls[2].step(q, zd, xi, learn).copy())
        return np.array(out)

    def run(self, Q, ZD, XI, learn=lambda j: True, events=None) -> np.ndarray:
        outs = []
        for j in range(len(Q)):
            if events and j in events:
                for pl in self.pls:
                    events[j](pl)
            outs.append(self.step(Q[j], ZD[j], XI[j], learn(j)))
        return np.array(outs).transpose(1, 0, 2)          # (planner, step, 6)


def assert_within_ulp_effect(got, ref, noisy, what: str) -> None:
    """|numba - numpy| <= ULP_FACTOR |numpy with ulp noise - numpy| (relative to |numpy|)."""
    bound = ULP_FACTOR * max(rel(noisy, ref), 1e-15)
    assert rel(got, ref) <= bound, f"{what}: {rel(got, ref):.3g} > {bound:.3g}"


def assert_same_state(three: Three) -> None:
    a, b, c = three.pls
    assert_within_ulp_effect(b.svr.P, a.svr.P, c.svr.P, "Pi^-1")      # Eq. (41)-(48)
    (ta, ba), (tb, bb), (tc, bc) = a.theta_b(), b.theta_b(), c.theta_b()
    assert_within_ulp_effect(tb, ta, tc, "Theta")                      # Eq. (36)
    assert_within_ulp_effect(bb, ba, bc, "b")
    np.testing.assert_array_equal(b.svr.slot_time, a.svr.slot_time)
    assert (b.k, b.n_updates, b.svr.n_added, b.hist.t) == (a.k, a.n_updates, a.svr.n_added,
                                                           a.hist.t)


def test_numba_equals_numpy_over_5000_steps_at_m_mu_50(monkeypatch):
    m = mu = 50
    n = 5000 + m + mu + 1
    three = Three(monkeypatch, m, mu)
    out = three.run(*inputs(n, seed=1))
    first = m + mu + 1                            # first steady step (window full, learning)
    assert len(three.calls) == n - first          # every steady step ran compiled
    for k, name in enumerate(("r2", "rd", "gamma")):
        sl = slice(2 * k, 2 * k + 2)
        assert_within_ulp_effect(out[1, :, sl], out[0, :, sl], out[2, :, sl], name)
    _, _, XI = inputs(n, 1)
    assert np.abs(out[0, first:, 4:] - XI[first:] @ CP.T).max() > 0.1    # the SVR term acts
    assert_same_state(three)
    assert three.pls[1].n_updates == n - m


def test_numba_equals_numpy_across_update_stops_and_resumes(monkeypatch):
    m, mu, n = 20, 30, 5000
    stopped = lambda j: 1500 <= j < 1800 or 3000 <= j < 3010
    three = Three(monkeypatch, m, mu)
    out = three.run(*inputs(n, seed=2), learn=lambda j: not stopped(j))
    assert_within_ulp_effect(out[1], out[0], out[2], "outputs")
    assert_same_state(three)
    # compiled after the start-up; not while frozen, nor for mu + 1 steps after each resume
    # (gapped window, numpy), nor in the next one (numpy rebuilds the lag sums)
    steady = sum(1 for j in range(m + mu + 1, n) if not stopped(j)) - 2 * (mu + 2)
    assert len(three.calls) == steady


def test_numba_equals_numpy_in_impedance_mode_and_when_switching(monkeypatch):
    m, mu, n = 10, 12, 1200
    events = {0: lambda pl: pl.set_svr_enabled(False), 300: lambda pl: pl.set_svr_enabled(True),
              800: lambda pl: pl.set_svr_enabled(False), 900: lambda pl: pl.set_svr_enabled(True)}
    three = Three(monkeypatch, m, mu)
    Q, ZD, XI = inputs(n, 3)
    out = three.run(Q, ZD, XI, events=events)
    assert_within_ulp_effect(out[1], out[0], out[2], "outputs")
    for j in list(range(300 + mu + 1)) + list(range(800, 900 + mu + 1)):
        np.testing.assert_array_equal(out[1, j, 4:], CP @ XI[j])     # gamma = C_p xi exactly
    # a restarted window fills from the switch on (the lag history is already long enough)
    assert len(three.calls) == (n - 900 - mu - 1) + (800 - 300 - mu - 1)
    assert_same_state(three)


def test_well_conditioned_window_agrees_to_1e_12():
    # c_Q = 0.1 and noise-free inputs: cond(Pi) ~ 10, so rounding is not amplified
    m = mu = 20
    Q, ZD, XI = inputs(2000, seed=8, noise=0.0)
    a, b = (SVRMotionPlanner(2, m, mu, 0.1, 1.0, CP, CS, backend=k) for k in ("numpy", "numba"))
    calls = counting(b)
    worst = max(rel(b.step(Q[j], ZD[j], XI[j]), a.step(Q[j], ZD[j], XI[j]))
                for j in range(len(Q)))
    assert worst <= 1e-12
    assert rel(b.svr.P, a.svr.P) <= 1e-12
    assert len(calls) == len(Q) - m - mu - 1


def test_the_oracle_catches_a_wrong_step(monkeypatch):
    # a numba step whose regularisation c_Q is off by 1e-4 relative (output ~2e-5 off) must
    # fail the bound (the rounding effect here is ~8e-8 of the output scale)
    m, mu, n = 20, 20, 600
    three = Three(monkeypatch, m, mu)
    three.pls[1].arena["nb.c_Q"][0] *= 1 + 1e-4
    out = three.run(*inputs(n, seed=9))
    with pytest.raises(AssertionError):
        assert_within_ulp_effect(out[1], out[0], out[2], "outputs")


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
    # the same backend gives the same bytes for a strided and a contiguous input
    Q, ZD, XI = inputs(200, 6)
    a = SVRMotionPlanner(2, 5, 5, 1e-4, 1.0, CP, CS, backend="numba")
    b = SVRMotionPlanner(2, 5, 5, 1e-4, 1.0, CP, CS, backend="numba")
    calls = counting(b)
    QF = np.asfortranarray(Q)                                 # rows are strided views
    for j in range(200):
        np.testing.assert_array_equal(b.step(QF[j], ZD[j], XI[j]), a.step(Q[j], ZD[j], XI[j]))
    assert len(calls) == 200 - 5 - 5 - 1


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


def test_block_backends_agree_through_an_update_stop(monkeypatch):
    params = {"m": 8, "mu": 10, "C_p": [[1.0, 0.2], [0.2, 0.8]]}
    blocks = [SVRPlanner({**params, "backend": b}) for b in ("numpy", "numba", "numpy")]
    assert [blk.backend for blk in blocks] == ["numpy", "numba", "numpy"]
    calls = counting(blocks[1].core)
    Q, ZD, XI = inputs(400, 7)
    for blk in blocks:
        blk.reset()
    outs = np.zeros((3, 400, 9))
    for j in range(400):
        for i, blk in enumerate(blocks):
            if j == 250:
                blk.set_parameter("update", False)
            blk.q.v[:], blk.z_delta.v[:], blk.xi.v[:] = Q[j], ZD[j], XI[j]
            with monkeypatch.context() as mp:
                if i == 2:
                    mp.setattr(svr_module, "_exp", ulp_exp(j))
                blk.step(j * 0.004)
            outs[i, j] = np.concatenate([blk.r.v, blk.rd.v, blk.rdd.v, blk.y.v,
                                         blk.window_full.v])
    assert_within_ulp_effect(outs[1], outs[0], outs[2], "block outputs")
    np.testing.assert_array_equal(outs[1, :, 8], outs[0, :, 8])      # window_full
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
