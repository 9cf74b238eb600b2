"""The reduced model's M, Christoffel C and g (plant/sea_arm/model.py) as one numba kernel.

The numpy methods of :class:`plant.sea_arm.model.SeaArmModel` are the reference; this kernel
computes the same quantities with the same formulas in scalar loops without temporary arrays
(kinematics of the chain, the composite-Jacobian M, the exact dM/dq_k of a revolute chain,
Christoffel symbols, dV/dq): a few microseconds for three joints, where the numpy reference
takes about 0.7 ms. tests/plant/sea_arm/test_kernels.py checks it against the reference to
1e-12.

``terms(axis, transform, offset, base, mass, com, inertia, gravity, q, qd, M, C, g, work)``
fills M (n, n), C (n, n) and g (n,) (gravity only; J0's spring is added by the caller);
``work`` is scratch of :func:`work_size` floats. With ``want_c`` false only M and g are made.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def work_size(n: int) -> int:
    """Scratch floats :func:`terms` needs for n coordinates."""
    return n * (9 + 3 + 3 + 3 + 9) + n * 3 * n + n * n * n


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def terms(axis, transform, offset, base, mass, com, inertia, gravity, q, qd, M, C, g, work,
          want_c):
    n = q.shape[0]
    R = work[: 9 * n].reshape((n, 3, 3))
    o = work[9 * n: 12 * n].reshape((n, 3))
    z = work[12 * n: 15 * n].reshape((n, 3))
    p = work[15 * n: 18 * n].reshape((n, 3))
    iw = work[18 * n: 27 * n].reshape((n, 3, 3))
    jv = work[27 * n: 27 * n + 3 * n * n].reshape((n, 3, n))
    dm = work[27 * n + 3 * n * n: 27 * n + 3 * n * n + n * n * n].reshape((n, n, n))
    rt = np.empty((3, 3))
    # kinematics: R_i = R_parent T_i Rot_axis(q_i), o_i = o_parent + R_parent offset_i
    for i in range(n):
        for a in range(3):
            acc = base[a] if i == 0 else o[i - 1, a]
            for b in range(3):
                acc += (1.0 if (i == 0 and a == b) else (0.0 if i == 0 else R[i - 1, a, b])) \
                    * offset[i, b]
            o[i, a] = acc
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for c in range(3):
                    par = (1.0 if a == c else 0.0) if i == 0 else R[i - 1, a, c]
                    acc += par * transform[i, c, b]
                rt[a, b] = acc
        ax = axis[i]
        cq, sq = np.cos(q[i]), np.sin(q[i])
        for a in range(3):
            z[i, a] = rt[a, ax]
        # R_i = rt Rot_axis(q): columns of rt mixed in the plane normal to the axis
        u, v = (ax + 1) % 3, (ax + 2) % 3
        for a in range(3):
            R[i, a, ax] = rt[a, ax]
            R[i, a, u] = cq * rt[a, u] + sq * rt[a, v]
            R[i, a, v] = -sq * rt[a, u] + cq * rt[a, v]
        for a in range(3):
            acc = o[i, a]
            for b in range(3):
                acc += R[i, a, b] * com[i, b]
            p[i, a] = acc
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for c in range(3):
                    for d in range(3):
                        acc += R[i, a, c] * inertia[i, c, d] * R[i, b, d]
                iw[i, a, b] = acc
    # linear Jacobians of the CoMs: jv[b, :, i] = z_i x (p_b - o_i), i <= b
    for b in range(n):
        for i in range(n):
            if i <= b:
                x, y, w = _cross(z[i, 0], z[i, 1], z[i, 2], p[b, 0] - o[i, 0],
                                 p[b, 1] - o[i, 1], p[b, 2] - o[i, 2])
            else:
                x, y, w = 0.0, 0.0, 0.0
            jv[b, 0, i], jv[b, 1, i], jv[b, 2, i] = x, y, w
    M[:, :] = 0.0
    g[:] = 0.0
    dm[:, :, :] = 0.0
    for b in range(n):
        m = mass[b]
        for i in range(b + 1):
            g[i] -= m * (gravity[0] * jv[b, 0, i] + gravity[1] * jv[b, 1, i]
                         + gravity[2] * jv[b, 2, i])
            for j in range(b + 1):
                acc = m * (jv[b, 0, i] * jv[b, 0, j] + jv[b, 1, i] * jv[b, 1, j]
                           + jv[b, 2, i] * jv[b, 2, j])
                for a in range(3):
                    for c in range(3):
                        acc += z[i, a] * iw[b, a, c] * z[j, c]
                M[i, j] += acc
        if not want_c:
            continue
        for k in range(b + 1):
            zk0, zk1, zk2 = z[k, 0], z[k, 1], z[k, 2]
            for i in range(b + 1):
                # dJv_i/dq_k = z_k x Jv_i (i >= k), z_i x Jv_k (i < k)
                if i >= k:
                    di = _cross(zk0, zk1, zk2, jv[b, 0, i], jv[b, 1, i], jv[b, 2, i])
                else:
                    di = _cross(z[i, 0], z[i, 1], z[i, 2], jv[b, 0, k], jv[b, 1, k],
                                jv[b, 2, k])
                # dz_i/dq_k = z_k x z_i (i > k)
                if i > k:
                    dzi = _cross(zk0, zk1, zk2, z[i, 0], z[i, 1], z[i, 2])
                else:
                    dzi = (0.0, 0.0, 0.0)
                for j in range(b + 1):
                    lin = m * (di[0] * jv[b, 0, j] + di[1] * jv[b, 1, j] + di[2] * jv[b, 2, j])
                    rot = 0.0
                    for a in range(3):
                        for c in range(3):
                            rot += dzi[a] * iw[b, a, c] * z[j, c]
                    dm[k, i, j] += lin + rot
                    dm[k, j, i] += lin + rot
            # z^T dIw z with dIw = [z_k] Iw - Iw [z_k]
            for i in range(b + 1):
                zi = (z[i, 0], z[i, 1], z[i, 2])
                czi = _cross(zk0, zk1, zk2, zi[0], zi[1], zi[2])       # [z_k] z_i
                for j in range(b + 1):
                    czj = _cross(zk0, zk1, zk2, z[j, 0], z[j, 1], z[j, 2])
                    acc = 0.0
                    for a in range(3):
                        for c in range(3):
                            # z_i^T ([z_k] Iw - Iw [z_k]) z_j = -(z_k x z_i)^T Iw z_j
                            #                                   - z_i^T Iw (z_k x z_j)
                            acc -= czi[a] * iw[b, a, c] * z[j, c] + zi[a] * iw[b, a, c] * czj[c]
                    dm[k, i, j] += acc
    if want_c:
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
