"""w(s) of Eq. (17), F4: the unit values of paper B's two parameter sets, against the
exponential form of tanh evaluated independently (math.exp, not numpy.tanh)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.impedance import (
    W_EXPERIMENT,
    W_FIG5,
    VariableImpedanceController,
    weight,
    weight_range,
)


def w_oracle(s: float, lambda1: float, lambda2: float, m: float, h: float) -> float:
    """lambda1 tanh(x) + lambda2 with tanh(x) = sign(x) (1 - e^-2|x|) / (1 + e^-2|x|)."""
    if math.isinf(s):
        x = -math.copysign(math.inf, s)
    else:
        x = -s / m + h
    if math.isinf(x):
        th = math.copysign(1.0, x)
    else:
        e = math.exp(-2.0 * abs(x))
        th = math.copysign((1.0 - e) / (1.0 + e), x)
    return lambda1 * th + lambda2


@pytest.mark.parametrize("s, paper", [(0.0, 6.0), (3.6, 10.5), (math.inf, 15.0)])
def test_experiment_set_F4(s, paper):
    w = weight(s, **W_EXPERIMENT)
    assert abs(w - w_oracle(s, **W_EXPERIMENT)) <= 1e-12
    assert abs(w - paper) <= 1e-12          # these three are exact in the paper


@pytest.mark.parametrize("s, paper", [(3.0, 1.06), (4.0, 5.5), (5.0, 9.94)])
def test_fig5_set_F4(s, paper):
    w = weight(s, **W_FIG5)
    assert abs(w - w_oracle(s, **W_FIG5)) <= 1e-12
    assert abs(w - paper) <= 0.005          # the paper prints two decimals


def test_range_midpoint_and_transition():
    lo, hi = weight_range(W_EXPERIMENT["lambda1"], W_EXPERIMENT["lambda2"])
    assert (lo, hi) == (6.0, 15.0)
    s = np.linspace(0.0, 10.0, 2001)
    w = weight(s, **W_EXPERIMENT)
    assert np.all(np.diff(w) >= 0.0) and np.all((w >= lo) & (w <= hi))
    # 10-90 % of the swing at s = m (h -+ atanh(0.8)) = 3.49 .. 3.71 (PAPER_B.md Sec. 1 (17))
    m, h = W_EXPERIMENT["m"], W_EXPERIMENT["h"]
    for frac, s_at in ((0.1, m * (h - math.atanh(0.8))), (0.9, m * (h + math.atanh(0.8)))):
        assert abs(weight(s_at, **W_EXPERIMENT) - (lo + frac * (hi - lo))) <= 1e-12
    assert round(m * (h - math.atanh(0.8)), 2) == 3.49 and round(m * (h + math.atanh(0.8)),
                                                                   2) == 3.71


def test_block_outputs_w_of_its_score_input():
    c = VariableImpedanceController({"saturate": False, **W_FIG5})
    for s in (0.0, 3.0, 4.0, 5.0, 8.0):
        c.s.v[0] = s
        c.step(0.0)
        assert abs(c.w_out.v[0] - w_oracle(s, **W_FIG5)) <= 1e-12
