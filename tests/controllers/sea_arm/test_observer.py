"""InteractionObserver (generalized momentum, PAPER_B.md Sec. 4.6): on synthetic data against
the continuous observer's solution (scipy), its second-order convergence in the period, and
the step response on the Exudyn arm: 63 % at 1/K_O within 5 %."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.observer import InteractionObserver
from plant.sea_arm.model import SeaArmModel

MODEL = SeaArmModel()                 # numpy reference M, C, g for the oracle data
Q0 = np.array([0.4, 0.6, 1.0])
AMP, OMEGA = np.array([0.3, 0.2, 0.5]), np.array([1.3, 1.7, 2.1])


def motion(t):
    s, c = np.sin(OMEGA * t), np.cos(OMEGA * t)
    return Q0 + AMP * s, AMP * OMEGA * c, -AMP * OMEGA**2 * s


def tau_e(t):
    """A smooth, fast interaction torque (N.m): a 30 ms rise on J4, a slow push on J1."""
    return np.array([1.5 * np.sin(0.9 * t), 0.0, 3.0 / (1.0 + np.exp(-(t - 0.3) / 0.01))])


def samples(T, t_end, tau_f_miss=lambda t: np.zeros(3)):
    """tau_o from Eq. (1): M qdd + C qd + g = tau_o + tau_e + (tau_f - tau_f_hat)."""
    for k in range(round(t_end / T) + 1):
        t = k * T
        q, qd, qdd = motion(t)
        tau_o = MODEL.M(q) @ qdd + MODEL.C(q, qd) @ qd + MODEL.g(q) - tau_e(t) - tau_f_miss(t)
        yield t, q, qd, tau_o


def run_observer(T, t_end, K_O=30.0, **kw):
    obs = InteractionObserver({"K_O": K_O}, period_s=T)
    obs.reset()
    out = []
    for t, q, qd, tau_o in samples(T, t_end, **kw):
        obs.q.v[:], obs.qd.v[:], obs.tau_o.v[:] = q, qd, tau_o
        obs.step(t)
        out.append(obs.tau_e_hat.v.copy())
    return np.array(out)


def continuous_oracle(T, t_end, K_O=30.0):
    """r' = K_O (tau_e - r), r(0) = 0 (the observer's law with the model exact)."""
    t = np.arange(round(t_end / T) + 1) * T
    sol = solve_ivp(lambda s, r: K_O * (tau_e(s) - r), (0, t_end), np.zeros(3), t_eval=t,
                    rtol=1e-10, atol=1e-12, max_step=1e-3)
    return sol.y.T


def test_matches_the_continuous_observer():
    T, t_end = 0.004, 1.0
    r = run_observer(T, t_end)
    err = np.abs(r - continuous_oracle(T, t_end)).max()
    print(f"max |r - r_continuous| = {err:.3g} N.m for a 3 N.m interaction")
    assert err < 0.005


def test_second_order_in_the_period():
    errs = []
    periods = (0.004, 0.002, 0.001)
    for T in periods:
        errs.append(np.abs(run_observer(T, 1.0) - continuous_oracle(T, 1.0)).max())
    order = np.polyfit(np.log(periods), np.log(errs), 1)[0]
    print(f"errors {errs}, order {order:.2f}")
    assert 1.8 < order < 2.3


def test_friction_estimate_is_an_input():
    """tau_f - tau_f_hat appears in tau_e_hat; given tau_f_hat it is removed."""
    miss = lambda t: np.array([0.0, 0.8, 0.0])              # noqa: E731
    r = run_observer(0.004, 1.0, tau_f_miss=miss)
    assert np.allclose(r[-1] - continuous_oracle(0.004, 1.0)[-1], [0.0, 0.8, 0.0], atol=0.02)


@pytest.mark.parametrize("K_O", [30.0, 15.0])
def test_step_response_on_the_arm(sea_loop, K_O):
    """A 3 N.m step of the wearer on J4 while the controller holds the arm (Exudyn plant, no
    friction): tau_e_hat reaches 63.2 % of its final value at 1/K_O within 5 %."""
    hold = (np.array([0.4, 0.5, 1.0]), np.zeros(3), np.zeros(3))
    loop = sea_loop(plant_friction=False, observer={"K_O": K_O})
    t_step, step = 0.2, np.array([0.0, 0.0, 3.0])
    r = loop.run(0.2 + 8.0 / K_O, lambda t: hold, record=("t", "tau_e_hat", "tau_e", "q"),
                 tau_e=lambda t, q, qd: step if t >= t_step - 1e-12 else np.zeros(3))
    t, est = r["t"], r["tau_e_hat"]
    assert np.abs(est[t < t_step]).max() < 0.01             # nothing before the step
    final = est[-1, 2]
    assert abs(final - 3.0) < 0.03
    after = t >= t_step
    x, y = t[after] - t_step, est[after, 2] / final
    i = np.argmax(y >= 1.0 - np.exp(-1.0))
    t63 = x[i - 1] + (1.0 - np.exp(-1.0) - y[i - 1]) * (x[i] - x[i - 1]) / (y[i] - y[i - 1])
    print(f"K_O = {K_O}: 63 % after {t63 * 1e3:.2f} ms, 1/K_O = {1e3 / K_O:.2f} ms")
    assert abs(t63 * K_O - 1.0) < 0.05
    assert np.abs(est[after, :2]).max() < 0.05 * 3.0        # no leak to J1, J2
