"""The numba step of EKFKinematics (controllers/_ekf_numba.py) against the numpy step of
KinematicKF, the reference that test_ekf_kinematics.py checks against a plain Kalman filter
and the DARE. Same noisy measurements into both; the estimates, covariances, the sample at
which the gain freezes and the frozen gain must agree to rounding: 1e-12 of each output's
scale while the gain varies; the gain's floating-point fixed point may be found a few samples
apart by two roundings (<= 20 asked), the frozen gains then agree to 1e-12 and the outputs to
1e-10 (see the kernel module). Where OpenBLAS's kernels are FMA chains, as on the development
machines, the two are bitwise equal, which the tolerances include."""

from __future__ import annotations

import numpy as np
import pytest

from controllers._common import ControllerConfigError
from controllers.ekf import EKFKinematics
from cosim import kernels
from cosim.errors import BlockError

H_S = 1e-3


def measurements(n: int, n_q: int, seed: int, std: float = 0.01) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * H_S
    f = rng.uniform(0.2, 2.0, n_q)
    return 0.4 * np.sin(2 * np.pi * f * t[:, None]) + std * rng.standard_normal((n, n_q))


def run_pair(params: dict, y: np.ndarray):
    blocks = [EKFKinematics({**params, "backend": b}) for b in ("numpy", "numba")]
    assert [b.backend for b in blocks] == ["numpy", "numba"]
    outs = np.zeros((2, len(y), 3, y.shape[1]))
    for b, out in zip(blocks, outs):
        b.reset()
        for k, yk in enumerate(y):
            b.y.v[:] = yk
            b.step(k * H_S)
            out[k] = b.q_hat.v, b.qd_hat.v, b.qdd_hat.v
    return blocks, outs


CASES = {
    "fig8": {"meas_std_rad": 0.005},
    "default": {},
    "two_tunings": {"process_psd": [1e3, 3e2], "meas_std_rad": [0.01, 0.02],
                    "init_std_rate": 0.5, "init_std_accel": 5.0},
    "constant_velocity": {"motion_model": "constant_velocity"},
    "steady_state": {"steady_state": True},
    "never_frozen": {"freeze_gain": False},
    "one_joint": {"n_q": 1},
    "three_joints": {"n_q": 3, "process_psd": [1e4, 3e3, 1e3]},
}


def assert_agree_to_rounding(ref, fast, outs):
    """1e-12 of the scale before the (earlier) freeze, 1e-10 after; freeze samples <= 20
    apart; frozen gains to 1e-12."""
    scale = np.max(np.abs(outs[0]), axis=(0, 2))
    frozen = [b.kf.frozen_at for b in (ref, fast)]
    assert (frozen[0] is None) == (frozen[1] is None)
    k = len(outs[0]) if frozen[0] is None else min(frozen) + 1
    err = np.abs(outs[1] - outs[0])
    assert np.all(np.max(err[:k], axis=(0, 2)) <= 1e-12 * scale)
    if frozen[0] is not None:
        assert abs(frozen[0] - frozen[1]) <= 20
        assert np.all(np.max(err[k:], axis=(0, 2)) <= 1e-10 * scale)
        np.testing.assert_allclose(fast.kf.K_ss, ref.kf.K_ss, rtol=1e-12)


@pytest.mark.parametrize("name", CASES)
def test_numba_equals_numpy_to_rounding(name):
    params = CASES[name]
    n_q = params.get("n_q", 2)
    (ref, fast), outs = run_pair(params, measurements(3000, n_q, seed=1))
    assert_agree_to_rounding(ref, fast, outs)
    scale = np.max(np.abs(ref.kf.P))
    assert np.max(np.abs(fast.kf.P - ref.kf.P)) <= 1e-10 * scale
    if name == "steady_state":
        np.testing.assert_array_equal(fast.kf.K_ss, ref.kf.K_ss)      # the same given gain
    if name in ("fig8", "default", "two_tunings", "one_joint", "constant_velocity"):
        assert ref.kf.frozen_at is not None and ref.kf.frozen_at < 2000


def test_the_tolerance_catches_a_wrong_step():
    # the oracle above fails for a step that differs by more than rounding: a gain off by
    # 1e-9 relative in one joint
    y = measurements(3000, 2, seed=2)
    (ref, fast), outs = run_pair({}, y)
    fast.reset()
    fast.kf.Q = fast.kf.Q * (1 + 1e-9)
    for k, yk in enumerate(y):
        fast.y.v[:] = yk
        fast.step(k * H_S)
        outs[1, k] = fast.q_hat.v, fast.qd_hat.v, fast.qdd_hat.v
    with pytest.raises(AssertionError):
        assert_agree_to_rounding(ref, fast, outs)


def test_switching_backends_mid_run_continues_the_same_filter():
    """Both steps keep their state in the same attributes: numpy, then numba, then numpy
    again equals numpy throughout, to rounding."""
    y = measurements(1500, 2, seed=3)
    ref = EKFKinematics({"backend": "numpy"})
    mixed = EKFKinematics({"backend": "numba"})
    for b in (ref, mixed):
        b.reset()
    nb = mixed._nb
    worst = 0.0
    for k, yk in enumerate(y):
        ref.y.v[:] = mixed.y.v[:] = yk
        ref.step(k * H_S)
        mixed._nb = nb if 300 <= k < 900 else None       # numba for samples 300..899
        mixed.step(k * H_S)
        worst = max(worst, float(np.max(np.abs(mixed.qd_hat.v - ref.qd_hat.v))))
    assert ref.kf.frozen_at is not None and 300 < ref.kf.frozen_at < 900
    assert worst <= 1e-10 * np.max(np.abs(ref.qd_hat.v))


def test_non_finite_measurement_is_refused_and_changes_nothing():
    blk = EKFKinematics({"backend": "numba"})
    blk.reset()
    for k in range(5):
        blk.y.v[:] = [0.1 * k, -0.1 * k]
        blk.step(k * H_S)
    x, P, q_hat = blk.kf.x.copy(), blk.kf.P.copy(), blk.q_hat.v.copy()
    blk.y.v[:] = [0.2, np.inf]
    with pytest.raises(BlockError, match=r"EKFKinematics at t = 0.005 s: measurement y is not "
                                         r"finite: \[0.2, inf\]"):
        blk.step(5 * H_S)
    np.testing.assert_array_equal(blk.kf.x, x)
    np.testing.assert_array_equal(blk.kf.P, P)
    np.testing.assert_array_equal(blk.q_hat.v, q_hat)


def test_reset_restarts_the_numba_filter():
    y = measurements(800, 2, seed=4)
    blk = EKFKinematics()
    runs = []
    for _ in range(2):
        blk.reset()
        for k, yk in enumerate(y):
            blk.y.v[:] = yk
            blk.step(k * H_S)
        runs.append((blk.qd_hat.v.copy(), blk.kf.frozen_at))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1] is not None


def test_numba_backend_without_numba_is_an_error(monkeypatch):
    monkeypatch.setitem(kernels._kernels, "controllers._ekf_numba",
                        {"error": ImportError("No module named 'numba'")})
    with pytest.raises(ControllerConfigError, match=r"EKFKinematics: backend 'numba' needs "
                                                    r"numba, which does not import"):
        EKFKinematics({"backend": "numba"})
    assert EKFKinematics().backend == "numpy"


def test_without_numba_both_blocks_fall_back_to_numpy_in_a_fresh_process():
    import subprocess
    import sys
    from pathlib import Path

    code = """
import sys, logging
logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
sys.modules["numba"] = None
from controllers.adaptive import AdaptiveController
from controllers.ekf import EKFKinematics
blocks = [AdaptiveController(), AdaptiveController(), EKFKinematics(), EKFKinematics()]
print([b.backend for b in blocks])
blocks[2].reset()
blocks[2].step(0.0)
blocks[0].step(0.0)
print(blocks[0].tau.v.tolist() != [0.0, 0.0])
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).parents[2])
    assert out.stdout.splitlines() == ["['numpy', 'numpy', 'numpy', 'numpy']", "True"]
    warned = [ln for ln in out.stderr.splitlines()
              if ln.startswith("cosim.kernels:") and "numba does not import" in ln
              and "WristModel" not in ln]
    assert len(warned) == 2, out.stderr          # once per kernel module
    assert any("AdaptiveController" in ln for ln in warned)
    assert any("EKFKinematics" in ln for ln in warned)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_continue_like_the_original(how):
    import copy
    import pickle

    y = measurements(1200, 2, seed=5)
    blk = EKFKinematics()
    blk.reset()
    for k in range(400):
        blk.y.v[:] = y[k]
        blk.step(k * H_S)
    twin = copy.deepcopy(blk) if how == "deepcopy" else pickle.loads(pickle.dumps(blk))
    assert twin.backend == "numba"
    for b in (twin, blk):
        for k in range(400, 1200):
            b.y.v[:] = y[k]
            b.step(k * H_S)
    np.testing.assert_array_equal(twin.qdd_hat.v, blk.qdd_hat.v)
    assert twin.kf.frozen_at == blk.kf.frozen_at is not None
