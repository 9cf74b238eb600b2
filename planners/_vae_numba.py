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
def score_grad(q, tau, theta, mean, sd, kappa, n, H, L, out):  # noqa: ANN001, ANN201
    m = 2 * n
    # offsets of W1 b1 W2 b2 Wmu bmu Wlv blv D1 d1 D2 d2 D3 d3 in theta
    oW1 = 0
    ob1 = oW1 + H * m
    oW2 = ob1 + H
    ob2 = oW2 + H * H
    oWmu = ob2 + H
    obmu = oWmu + L * H
    oWlv = obmu + L
    oblv = oWlv + L * H
    oD1 = oblv + L
    od1 = oD1 + H * L
    oD2 = od1 + H
    od2 = oD2 + H * H
    oD3 = od2 + H
    od3 = oD3 + m * H
    x = np.empty(m)
    for i in range(n):
        x[i] = (q[i] - mean[i]) / sd[i]
        x[n + i] = (tau[i] - mean[n + i]) / sd[n + i]
    h1 = np.empty(H)
    for j in range(H):
        a = theta[ob1 + j]
        for i in range(m):
            a += theta[oW1 + j * m + i] * x[i]
        h1[j] = math.tanh(a)
    h2 = np.empty(H)
    for j in range(H):
        a = theta[ob2 + j]
        for i in range(H):
            a += theta[oW2 + j * H + i] * h1[i]
        h2[j] = math.tanh(a)
    mu = np.empty(L)
    for j in range(L):
        a = theta[obmu + j]
        for i in range(H):
            a += theta[oWmu + j * H + i] * h2[i]
        mu[j] = a
    g1 = np.empty(H)
    for j in range(H):
        a = theta[od1 + j]
        for i in range(L):
            a += theta[oD1 + j * L + i] * mu[i]
        g1[j] = math.tanh(a)
    g2 = np.empty(H)
    for j in range(H):
        a = theta[od2 + j]
        for i in range(H):
            a += theta[oD2 + j * H + i] * g1[i]
        g2[j] = math.tanh(a)
    r = np.empty(m)
    e = 0.0
    for j in range(m):
        a = theta[od3 + j]
        for i in range(H):
            a += theta[oD3 + j * H + i] * g2[i]
        r[j] = a - x[j]
        e += r[j] * r[j]
    # backpropagate r = x_hat - x through the decoder and the encoder's mean path
    dc2 = np.zeros(H)
    for j in range(m):
        for i in range(H):
            dc2[i] += r[j] * theta[oD3 + j * H + i]
    for i in range(H):
        dc2[i] *= 1.0 - g2[i] * g2[i]
    dc1 = np.zeros(H)
    for j in range(H):
        for i in range(H):
            dc1[i] += dc2[j] * theta[oD2 + j * H + i]
    for i in range(H):
        dc1[i] *= 1.0 - g1[i] * g1[i]
    dmu = np.zeros(L)
    for j in range(H):
        for i in range(L):
            dmu[i] += dc1[j] * theta[oD1 + j * L + i]
    da2 = np.zeros(H)
    for j in range(L):
        for i in range(H):
            da2[i] += dmu[j] * theta[oWmu + j * H + i]
    for i in range(H):
        da2[i] *= 1.0 - h2[i] * h2[i]
    da1 = np.zeros(H)
    for j in range(H):
        for i in range(H):
            da1[i] += da2[j] * theta[oW2 + j * H + i]
    for i in range(H):
        da1[i] *= 1.0 - h1[i] * h1[i]
    out[0] = kappa * 0.5 * e
    for i in range(m):
        a = -r[i]
        for j in range(H):
            a += da1[j] * theta[oW1 + j * m + i]
        out[1 + i] = kappa * a / sd[i]
    return out
