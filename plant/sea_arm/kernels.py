"""The reduced model's M, Christoffel C and g (plant/sea_arm/model.py) as one numba kernel.

The numpy methods of :class:`plant.sea_arm.model.SeaArmModel` are the reference; this kernel
computes the same quantities with the same formulas in loops (kinematics of the chain, the
composite-Jacobian M, the exact dM/dq_k of a revolute chain, Christoffel symbols, dV/dq), in
about 10 us for three joints where the numpy reference takes about 700 us.
tests/plant/sea_arm/test_kernels.py checks it against the reference to 1e-12.

Signature: ``terms(axis, transform, offset, base, mass, com, inertia, gravity, q, qd, M, C, g)``
fills M (n, n), C (n, n) and g (n,) (gravity only; J0's spring is added by the caller).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _rot(axis, angle, out):
    c, s = np.cos(angle), np.sin(angle)
    out[:, :] = 0.0
    if axis == 0:
        out[0, 0] = 1.0
        out[1, 1], out[1, 2], out[2, 1], out[2, 2] = c, -s, s, c
    elif axis == 1:
        out[1, 1] = 1.0
        out[0, 0], out[0, 2], out[2, 0], out[2, 2] = c, s, -s, c
    else:
        out[2, 2] = 1.0
        out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c, -s, s, c


@njit(cache=True)
def terms(axis, transform, offset, base, mass, com, inertia, gravity, q, qd, M, C, g):
    n = q.shape[0]
    R = np.empty((n, 3, 3))
    o = np.empty((n, 3))
    z = np.empty((n, 3))
    p = np.empty((n, 3))
    iw = np.empty((n, 3, 3))
    r_par = np.eye(3)
    o_par = base.copy()
    rj = np.empty((3, 3))
    for i in range(n):
        o[i] = o_par + r_par @ offset[i]
        rt = r_par @ transform[i]
        z[i] = rt[:, axis[i]]
        _rot(axis[i], q[i], rj)
        R[i] = rt @ rj
        r_par = R[i]
        o_par = o[i]
        p[i] = o[i] + R[i] @ com[i]
        iw[i] = R[i] @ inertia[i] @ R[i].T
    jv = np.zeros((n, 3, n))          # jv[b, :, i] = z_i x (p_b - o_i), i <= b
    tmp = np.empty(3)
    for b in range(n):
        for i in range(b + 1):
            _cross(z[i], p[b] - o[i], tmp)
            jv[b, :, i] = tmp
    M[:, :] = 0.0
    g[:] = 0.0
    dm = np.zeros((n, n, n))          # dm[k] = dM/dq_k
    djv = np.empty((3, n))
    dz = np.empty((n, 3))
    for b in range(n):
        nb = b + 1
        jvb = jv[b, :, :nb]
        zb = z[:nb]
        M[:nb, :nb] += mass[b] * (jvb.T @ jvb) + zb @ iw[b] @ zb.T
        for i in range(nb):
            g[i] -= mass[b] * (gravity[0] * jvb[0, i] + gravity[1] * jvb[1, i]
                               + gravity[2] * jvb[2, i])
        for k in range(nb):
            for i in range(nb):
                if i >= k:
                    _cross(z[k], jvb[:, i], tmp)
                else:
                    _cross(z[i], jvb[:, k], tmp)
                djv[:, i] = tmp
            d = mass[b] * (djv[:, :nb].T @ jvb)
            for i in range(nb):
                if i > k:
                    _cross(z[k], z[i], tmp)
                    dz[i] = tmp
                else:
                    dz[i] = 0.0
            zk = z[k]
            sk = np.array([[0.0, -zk[2], zk[1]], [zk[2], 0.0, -zk[0]], [-zk[1], zk[0], 0.0]])
            diw = sk @ iw[b] - iw[b] @ sk
            rp = dz[:nb] @ iw[b] @ zb.T
            dm[k, :nb, :nb] += d + d.T + rp + rp.T + zb @ diw @ zb.T
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += (dm[k, i, j] + dm[j, i, k] - dm[i, j, k]) * qd[k]
            C[i, j] = 0.5 * acc


def pack(chain) -> tuple:  # noqa: ANN001 - a plant.sea_arm.chain.Chain
    """The chain's constant arrays in the kernel's argument order (axis .. gravity)."""
    js = chain.joints
    return (np.array(["xyz".index(j.axis) for j in js], dtype=np.int64),
            np.array([j.transform for j in js]), np.array([j.offset for j in js]),
            np.asarray(chain.base_offset, dtype=float),
            np.array([j.link.mass for j in js]), np.array([j.link.com for j in js]),
            np.array([j.link.inertia_com for j in js]), np.asarray(chain.gravity, dtype=float))
