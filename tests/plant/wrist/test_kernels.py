"""The numba kernels of the reduced wrist model (plant/wrist/kernels.py) against the pure-Python
closed forms of plant/wrist/reduced.py, which test_reduced.py checks against Exudyn, finite
differences and the model's identities. Every public method is compared on random
configurations inside and beyond the range-of-motion stops, to 1e-12 relative (the kernels
repeat the reference's operations; measured: ~1e-16)."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import plant.wrist.reduced as wm
from cosim import kernels
from plant import wrist as w
from plant.wrist import WristModel

P = w.WristParams(axis_offset_m=0.006)
TOL = 1e-12


def close(a, b, what: str) -> None:
    """|a - b| <= TOL max|b| (relative to the array's scale: entries may cancel to zero)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    assert np.max(np.abs(a - b)) <= TOL * scale, (what, a, b)


def states(n: int, seed: int, reach: float = 1.15):
    """q spread over (and, with reach > 1, beyond) the range of motion; qd, zeta, zeta_d."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(P.rom_lower), np.array(P.rom_upper)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    for _ in range(n):
        q = mid + reach * half * rng.uniform(-1, 1, 2)
        yield q, *rng.normal(scale=[[1.0, 2.0]], size=(3, 2))


@pytest.fixture(scope="module")
def models():
    ref, fast = WristModel(P, backend="python"), WristModel(P, backend="numba")
    assert (ref.backend, fast.backend) == ("python", "numba")
    return ref, fast


def test_every_public_method_equals_the_python_reference(models):
    ref, fast = models
    seen_stop = False
    for q, qd, z, zd in states(400, seed=1):
        seen_stop |= bool(np.any(q < P.rom_lower) or np.any(q > P.rom_upper))
        calls = (("M", (q,)), ("C", (q, qd)), ("h", (q, qd)), ("J_ue", (q,)), ("dM", (q,)),
                 ("gravity", (q,)), ("crank_angles", (q,)), ("regressor", (q, qd, z, zd)),
                 ("forward_dynamics", (q, qd, z, zd)), ("energy", (q, qd)))
        for name, args in calls:
            close(getattr(fast, name)(*args), getattr(ref, name)(*args), name)
    assert seen_stop


def test_regressor_times_p_is_the_dynamics_with_numba(models):
    """Eq. (13) with the numba regressor and the reference M, C, h (independent paths)."""
    ref, fast = models
    p = ref.parameters()
    for q, qd, z, zd in states(100, seed=2):
        close(fast.regressor(q, qd, z, zd).T @ p, ref.M(q) @ zd + ref.C(q, qd) @ z
              + ref.h(q, qd), "J_p^T p")


def test_equilibrium_is_the_same(models):
    ref, fast = models
    tau_q, tau_e = np.array([0.05, -0.1]), np.array([0.2, -0.15])
    close(fast.equilibrium(tau_q, tau_e), ref.equilibrium(tau_q, tau_e), "equilibrium")


@pytest.mark.parametrize("rows", [list(range(24)), [4, 7, 9, 16, 18, 19, 21], [23, 0, 12], []])
def test_control_terms_reproduce_the_reference_methods(models, rows):
    """Blocks M, C, h, J_ue equal the reference methods; per row, A zd + B z + c equals the
    reference regressor's row; the Python backend's control_terms equals the kernel's."""
    ref, fast = models
    for q, qd, z, zd in states(60, seed=3):
        out = fast.control_terms(q, qd, rows)
        close(out[0:4].reshape(2, 2), ref.M(q), "M")
        close(out[4:8].reshape(2, 2), ref.C(q, qd), "C")
        close(out[8:10], ref.h(q, qd), "h")
        close(out[10:14], ref.J_ue(q).ravel(), "J_ue")
        Y = ref.regressor(q, qd, z, zd)
        for j, row in enumerate(rows):
            A, B, c = (out[14 + 10 * j: 18 + 10 * j].reshape(2, 2),
                       out[18 + 10 * j: 22 + 10 * j].reshape(2, 2), out[22 + 10 * j: 24 + 10 * j])
            close(A @ zd + B @ z + c, Y[row], f"row {row}")
        close(ref.control_terms(q, qd, rows), out, "python backend")


def test_bound_control_terms_write_into_the_buffer(models):
    _, fast = models
    rows = [16, 4]
    fill = fast.bind_control_terms(rows)
    buf = np.full(34, np.nan)
    q, qd = np.array([0.1, 0.3]), np.array([0.5, -1.0])
    fill(q, qd, buf)
    np.testing.assert_array_equal(buf, fast.control_terms(q, qd, rows))
    np.testing.assert_array_equal(buf[22 + 10 * 0: 24], [q[0], 0.0])      # K_rud: (q_RUD, 0)


def test_bad_arguments_are_named(models):
    ref, fast = models
    for m in models:
        with pytest.raises(ValueError, match=r"rows must be in \[0, 24\), found \[3, 24\]"):
            m.control_terms(np.zeros(2), np.zeros(2), [3, 24])
        with pytest.raises(ValueError, match=r"out must be a contiguous float64 array of shape "
                                             r"\(24,\) for 1 rows, found float64 \(14,\)"):
            m.control_terms(np.zeros(2), np.zeros(2), [3], np.zeros(14))
    with pytest.raises(ValueError, match=r"backend must be 'auto', 'python' or 'numba', found "
                                         r"'fortran'"):
        WristModel(backend="fortran")


def test_loop_closure_failure_gives_the_reference_message(models):
    ref, fast = models
    q = np.array([1.5, 0.0])
    messages = []
    for m in models:
        for name, args in (("M", (q,)), ("h", (q, q)), ("regressor", (q, q, q, q)),
                           ("control_terms", (q, q, [1]))):
            with pytest.raises(ValueError, match=r"loop \d cannot close at q_RUD = 1.5 rad") as e:
                getattr(m, name)(*args)
            messages.append(str(e.value))
    assert len(set(messages)) == 1, messages


def test_copies_and_pickles_keep_the_backend(models):
    _, fast = models
    q, qd = np.array([0.2, -0.4]), np.array([0.3, 0.1])
    for other in (copy.deepcopy(fast), pickle.loads(pickle.dumps(fast))):
        assert other.backend == "numba"
        np.testing.assert_array_equal(other.regressor(q, qd, qd, q), fast.regressor(q, qd, qd, q))
        np.testing.assert_array_equal(other.h(q, qd), fast.h(q, qd))


def test_numba_backend_without_numba_is_an_error(monkeypatch):
    monkeypatch.setitem(kernels._kernels, wm._KERNELS,
                        {"error": ImportError("No module named 'numba'")})
    with pytest.raises(ImportError, match=r"backend 'numba' needs numba, which does not import"):
        WristModel(backend="numba")


def test_without_numba_auto_falls_back_to_python_in_a_fresh_process():
    code = """
import sys, logging
logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
sys.modules["numba"] = None
import numpy as np
from plant.wrist import WristModel
a, b = WristModel(), WristModel()
print([a.backend, b.backend])
print(a.control_terms(np.array([0.1, 0.2]), np.zeros(2), [16])[22:24].tolist())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).parents[3])
    assert out.stdout.splitlines() == ["['python', 'python']", "[0.1, 0.0]"]
    warned = [ln for ln in out.stderr.splitlines()
              if ln.startswith("cosim.kernels:") and "WristModel" in ln]
    assert len(warned) == 1 and "using the python implementation" in warned[0], out.stderr
