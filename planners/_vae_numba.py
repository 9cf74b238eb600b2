"""numba kernel of the VAE grader's score and its input gradient (planners/vae.py).

One call computes ``[s, ds/dq, ds/dtau_o]`` at one sample from the flat parameter vector in
the layout of :func:`planners.vae.layer_shapes`; the arithmetic is that of
``VAEGrader._score_grad_numpy`` written as loops (equal to rounding, tested). Importing this
module compiles it or loads it from numba's cache (``planners/__pycache__``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _layer(theta, o, rows, cols, x, tanh):  # noqa: ANN001, ANN202
    """y = W x + b with W (rows, cols) at theta[o:], b right after it; tanh(y) if asked."""
    y = np.empty(rows)
    ob = o + rows * cols
    for j in range(rows):
        a = theta[ob + j]
        for i in range(cols):
            a += theta[o + j * cols + i] * x[i]
        y[j] = math.tanh(a) if tanh else a
    return y, ob + rows


@njit(cache=True)
def _back(theta, o, rows, cols, dy, act):  # noqa: ANN001, ANN202
    """dx = W^T dy with W (rows, cols) at theta[o:], times tanh' = 1 - act^2 if act given."""
    dx = np.zeros(cols)
    for j in range(rows):
        for i in range(cols):
            dx[i] += dy[j] * theta[o + j * cols + i]
    if act.size:
        for i in range(cols):
            dx[i] *= 1.0 - act[i] * act[i]
    return dx


@njit(cache=True)
def score_grad(q, tau, theta, mean, sd, kappa, n, H, L, out):  # noqa: ANN001, ANN201
    m = 2 * n
    none = np.empty(0)
    x = np.empty(m)
    for i in range(n):
        x[i] = (q[i] - mean[i]) / sd[i]
        x[n + i] = (tau[i] - mean[n + i]) / sd[n + i]
    oW1 = 0                                              # W1 b1 W2 b2 Wmu bmu Wlv blv D1 ...
    h1, oW2 = _layer(theta, oW1, H, m, x, True)
    h2, oWmu = _layer(theta, oW2, H, H, h1, True)
    mu, oWlv = _layer(theta, oWmu, L, H, h2, False)
    oD1 = oWlv + L * H + L                               # the log-variance head is not used
    g1, oD2 = _layer(theta, oD1, H, L, mu, True)
    g2, oD3 = _layer(theta, oD2, H, H, g1, True)
    xh, _ = _layer(theta, oD3, m, H, g2, False)
    r = xh - x
    dc2 = _back(theta, oD3, m, H, r, g2)                 # backpropagate r = x_hat - x
    dc1 = _back(theta, oD2, H, H, dc2, g1)
    dmu = _back(theta, oD1, H, L, dc1, none)
    da2 = _back(theta, oWmu, L, H, dmu, h2)
    da1 = _back(theta, oW2, H, H, da2, h1)
    dx = _back(theta, oW1, H, m, da1, none)
    out[0] = kappa * 0.5 * np.dot(r, r)
    for i in range(m):
        out[1 + i] = kappa * (dx[i] - r[i]) / sd[i]
    return out
