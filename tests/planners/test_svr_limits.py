"""The SVR planner's motion limits and kernel-floor fallback (planners/svr.py, MotionLimits;
issue 15: after the update stops, the paper's planner commanded 6 rad in RUD).

Oracles: the unbounded planner (the limits change nothing while they do not act, bit for bit),
Eq. (21) recomputed by hand with the bounded gamma, and the impedance law gamma = C_p xi."""

from __future__ import annotations

import numpy as np
import pytest

from planners.svr import MotionLimits, SVRMotionPlanner, SVRPlanner

CS = 250.0
CP = np.array([[1.0, 0.2], [0.2, 0.8]])


def drive(pl, n, seed=0, amp=0.3, stop=None, xi_scale=0.05):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / CS
    f = rng.uniform(0.2, 0.6, size=(3, 2))
    q = amp * np.sin(2 * np.pi * f[0] * t[:, None])
    zd = 0.2 * np.cos(2 * np.pi * f[1] * t[:, None])
    xi = xi_scale * np.sin(2 * np.pi * f[2] * t[:, None])
    out = []
    for j in range(n):
        learn = stop is None or j < stop
        out.append(pl.step(q[j], zd[j], xi[j], learn).copy())
        out[-1] = np.concatenate([out[-1], [pl.limited, pl.fallback, pl.psi_max]])
    return np.array(out), q, xi


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_limits_that_never_act_change_nothing(backend):
    free = SVRMotionPlanner(2, 6, 8, 1e-4, 1.0, CP, CS, backend=backend)
    wide = SVRMotionPlanner(2, 6, 8, 1e-4, 1.0, CP, CS, backend=backend,
                            limits=MotionLimits((-5.0, -5.0), (5.0, 5.0), 50.0, 1e4, 1e-12))
    a, _, _ = drive(free, 400)
    b, _, _ = drive(wide, 400)
    np.testing.assert_array_equal(a[:, :6], b[:, :6])
    assert wide.n_limited == 0 and wide.n_fallback == 0


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_r2_and_its_rates_stay_inside_the_bounds(backend):
    """A drive far beyond the range (amplitude 2 rad, fast xi) against a small range: r2
    never leaves it, |r2_dot| and |gamma| never exceed theirs, and the state that Eq. (21)
    produces is the bounded one."""
    lim = MotionLimits((-0.5, -1.2), (0.35, 1.4), 0.8, 6.0)
    pl = SVRMotionPlanner(2, 6, 8, 1e-4, 1.0, 4.0 * CP, CS, backend=backend, limits=lim)
    out, _, _ = drive(pl, 1500, seed=2, amp=2.0, xi_scale=3.0)
    r, rd, g = out[:, :2], out[:, 2:4], out[:, 4:6]
    assert np.all(r >= np.array(lim.r_min) - 1e-15) and np.all(r <= np.array(lim.r_max) + 1e-15)
    assert np.all(np.abs(rd) <= 0.8 + 1e-15) and np.all(np.abs(g) <= 6.0 + 1e-15)
    assert 0.05 < out[:, 6].mean() < 1.0                     # the bounds acted, and not always
    # Eq. (21) from the bounded gamma, then the bounds: the next step's r2, r2_dot
    h = 1.0 / CS
    nxt_r = np.clip(r[:-1] + h * rd[:-1], lim.r_min, lim.r_max)
    nxt_rd = np.clip(rd[:-1] + h * g[:-1], -0.8, 0.8)
    at = (nxt_r <= np.array(lim.r_min)) & (nxt_rd < 0) | (nxt_r >= np.array(lim.r_max)) & (
        nxt_rd > 0)
    nxt_rd[at] = 0.0
    np.testing.assert_allclose(r[1:], nxt_r, rtol=0, atol=1e-14)
    np.testing.assert_allclose(rd[1:], nxt_rd, rtol=0, atol=1e-14)
    assert pl.n_limited == int(out[:, 6].sum())


def test_fallback_fades_the_svr_term_out_far_from_the_frozen_window():
    """Update stopped, then the input moves away from every support input: below the floor
    gamma = C_fb xi exactly; above (1 + floor) / 2 the frozen SVR prediction (the unbounded
    planner's, bit for bit until the first difference); between, the linear blend."""
    floor, c_fb = 0.5, 7.0
    free = SVRMotionPlanner(2, 6, 8, 1e-4, 1.0, CP, CS)
    lim = SVRMotionPlanner(2, 6, 8, 1e-4, 1.0, CP, CS,
                           limits=MotionLimits(kernel_floor=floor, fallback_C_p=c_fb))
    a, q, xi = drive(free, 900, seed=4, amp=0.8, stop=300)
    b, _, _ = drive(lim, 900, seed=4, amp=0.8, stop=300)
    psi, fb = b[:, 8], b[:, 7]
    full = np.arange(len(b)) > 6 + 8                          # the window is full: m + mu
    w = np.clip(2 * (psi - floor) / (1 - floor), 0, 1)
    np.testing.assert_allclose(fb[full], 1 - w[full], rtol=0, atol=1e-15)
    far, mid = fb == 1.0, (fb > 0.0) & (fb < 1.0)
    assert far.sum() > 50 and mid.sum() > 3 and not fb[:300].any()    # every case happens
    np.testing.assert_allclose(b[far, 4:6], c_fb * xi[far], rtol=1e-14, atol=1e-16)
    first = np.argmax(fb > 0)                                  # until then, identical
    np.testing.assert_array_equal(a[:first, :6], b[:first, :6])
    assert np.all(np.abs(b[:, :2]) < np.abs(a[:, :2]).max() + 1.0)


def test_block_parameters_and_outputs():
    blk = SVRPlanner({"r_min_rad": [-0.5, -1.2], "r_max_rad": [0.35, 1.4], "rd_max_rad_s": 5,
                      "kernel_floor": 0.9})
    assert blk.core.limits == MotionLimits((-0.5, -1.2), (0.35, 1.4), (5.0, 5.0), None, 0.9,
                                           None)
    assert SVRPlanner().core.limits is None
    blk.reset()
    blk.q.v[:] = [0.3, 0.2]
    blk.step(0.0)
    assert blk.limited.v[0] == 0.0 and blk.fallback.v[0] == 0.0 and blk.psi_max.v[0] == 0.0


@pytest.mark.parametrize("params, fragment", [
    ({"r_min_rad": [-0.5, -1.0]}, "give both r_min_rad and r_max_rad"),
    ({"r_min_rad": [0.5, -1.0], "r_max_rad": [0.3, 1.0]}, "r_min_rad must be below r_max_rad"),
    ({"r_min_rad": [-0.5], "r_max_rad": [0.3]}, "r_min_rad must have n_q = 2 entries"),
    ({"rd_max_rad_s": -1.0}, "rd_max_rad_s must be > 0"),
    ({"kernel_floor": 1.0}, "kernel_floor"),
])
def test_bad_limits_are_located_errors(params, fragment):
    with pytest.raises(ValueError, match=fragment):
        SVRPlanner(params)
