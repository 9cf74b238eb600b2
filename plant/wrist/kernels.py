"""The closed forms of :mod:`plant.wrist.reduced` as numba-compiled kernels (paper A, Eq. (1),
(2) and (13) for the wrist).

The pure-Python methods of :class:`plant.wrist.reduced.WristModel` are the reference; each
kernel here repeats their floating-point operations one for one (same order, same
parenthesisation, no fastmath and hence no FMA contraction), so the results agree to the last
bit except where a math function rounds differently (``hypot``: CPython has its own, numba
calls libm's; a difference of one ulp there moves the results by about 1e-16 relative).
tests/plant/wrist/test_kernels.py checks them against the reference to 1e-12.

Every kernel takes ``consts``, the model's constants in the order of :data:`CONSTS`, and
returns 0, or ``i + 1`` when loop ``i`` cannot close at the given q_RUD (the caller raises the
reference's ValueError). The signatures are explicit, so the kernels are compiled (or loaded
from numba's cache next to this file) when this module is imported, never in a step.

Layout of :func:`control_terms` (what :class:`controllers.adaptive.AdaptiveController` needs
at one (q, qd), for n_q = n_u = 2, all 2x2 blocks row-major):

    out[0:4] M,  out[4:8] C(q, qd),  out[8:10] h(q, qd),  out[10:14] J_ue,
    then per entry l of ``rows``, at 14 + 10 j:  A_l (4), B_l (4), c_l (2)

with row ``rows[j]`` of the regressor equal to ``A_l zeta_d + B_l zeta + c_l`` (Eq. (13) is
linear in zeta and zeta_d), evaluated in that order as ``(A zd) + (B z) + c``, which is the
reference regressor's order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

__all__ = ["CONSTS", "N_TERMS_HEAD", "N_TERMS_ROW", "kinematics", "regressor", "h_terms",
           "control_terms", "pack_consts"]

#: the model constants, in the order the kernels read them from ``consts``
CONSTS = ("d", "gx", "gy", "gz", "ax0", "ay0", "az0", "ax1", "ay1", "az1", "pivot_y0",
          "pivot_y1", "L0", "L1", "theta0", "r", "branch0", "branch1", "k_rud", "k_coupling",
          "k_fe", "d_rud", "d_coupling", "d_fe", "lo_rud", "lo_fe", "hi_rud", "hi_fe")
_P0 = len(CONSTS)              # consts[_P0:_P0 + 24] = the parameter vector p
N_TERMS_HEAD = 14
N_TERMS_ROW = 10

_f8 = types.float64
_a1 = types.float64[::1]
_a2 = types.float64[:, ::1]
_i1 = types.int64[::1]


def pack_consts(d: float, g: tuple[float, float, float], attach: list[tuple[float, ...]],
                pivot_y: list[float], lengths: list[float], theta0: float, r: float,
                branch: list[float], k: tuple[float, ...], dmp: tuple[float, ...],
                lo: tuple[float, float], hi: tuple[float, float], p: np.ndarray) -> np.ndarray:
    """``consts`` for the kernels from the model's attributes (see :data:`CONSTS`)."""
    vals = [d, *g, *attach[0], *attach[1], *pivot_y, *lengths, theta0, r, *branch, *k, *dmp,
            *lo, *hi]
    if len(vals) != _P0 or p.shape != (24,):
        raise ValueError(f"pack_consts: {len(vals)} constants and p of shape {p.shape}, "
                         f"expected {_P0} and (24,)")
    return np.ascontiguousarray(np.concatenate([np.asarray(vals, dtype=float), p]))


@njit(cache=True)
def _psi(cs, s, c, i):
    """psi_i, psi_i', psi_i'' and a flag (1: the loop cannot close); WristModel._psi."""
    ax, ay, az = cs[4 + 3 * i], cs[5 + 3 * i], cs[6 + 3 * i]
    d, r, big_l = cs[0], cs[15], cs[12 + i]
    rcx, rcy = c * ax - s * ay, s * ax + c * ay
    ex, ey, ez = d + rcx, rcy - cs[10 + i], az
    k = (ex * ex + ey * ey + ez * ez + r * r - big_l * big_l) / (2.0 * r)
    beta = math.atan2(ex, ez)
    cos_ = k / math.hypot(ex, ez)
    if abs(cos_) > 1.0:
        return 0.0, 0.0, 0.0, 1
    phi = beta + cs[16 + i] * math.acos(cos_)
    ux, uz = r * math.sin(phi), r * math.cos(phi)
    dux, duz = uz, -ux
    dex, dey = -rcy, rcx
    fx, fy, fz = ex - ux, ey, ez - uz
    g_q = 2.0 * (fx * dex + fy * dey)
    g_t = -2.0 * (fx * dux + fz * duz)
    dpsi = -g_q / g_t
    g_qq = 2.0 * (dex * dex + dey * dey - fx * rcx - fy * rcy)
    g_qt = -2.0 * dex * dux
    g_tt = 2.0 * (dux * dux + duz * duz + fx * ux + fz * uz)
    ddpsi = -(g_qq + 2.0 * g_qt * dpsi + g_tt * dpsi * dpsi) / g_t
    return phi - cs[14], dpsi, ddpsi, 0


@njit(types.int64(_a1, _f8, _f8, _a1), cache=True)
def kinematics(cs, rud, fe, out):
    """out (16,) = s, c, sf, cf, psi (2), psi' (2), psi'' (2), (M11, M12, M22),
    (dM11, dM12, dM22) at q = (rud, fe); WristModel._kinematics."""
    s, c = math.sin(rud), math.cos(rud)
    p0, d0, dd0, bad0 = _psi(cs, s, c, 0)
    if bad0:
        return 1
    p1, d1, dd1, bad1 = _psi(cs, s, c, 1)
    if bad1:
        return 2
    pl = cs[_P0:]
    m, mcx, mcy, ixx, ixy, ixz = pl[0], pl[1], pl[2], pl[4], pl[5], pl[6]
    iyy, iyz, izz, i1, i2 = pl[7], pl[8], pl[9], pl[10], pl[13]
    d = cs[0]
    out[0], out[1], out[2], out[3] = s, c, math.sin(fe), math.cos(fe)
    out[4], out[5], out[6], out[7], out[8], out[9] = p0, p1, d0, d1, dd0, dd1
    out[10] = izz + i1 * d0 * d0 + i2 * d1 * d1
    out[11] = ixz * s + iyz * c + i1 * d0 + i2 * d1
    out[12] = (ixx * s * s + 2.0 * ixy * s * c + iyy * c * c + m * d * d
               + 2.0 * d * (c * mcx - s * mcy) + i1 + i2)
    out[13] = 2.0 * (i1 * d0 * dd0 + i2 * d1 * dd1)
    out[14] = ixz * c - iyz * s + i1 * dd0 + i2 * dd1
    out[15] = (2.0 * (ixx - iyy) * s * c + 2.0 * ixy * (c * c - s * s)
               - 2.0 * d * (s * mcx + c * mcy))
    return 0


@njit(cache=True)
def _gravity(cs, kin, fe, g):
    """g (12,): dV/dq per unit parameter; WristModel._gravity_terms."""
    gx, gy, gz = cs[1], cs[2], cs[3]
    s, c, sf, cf = kin[0], kin[1], kin[2], kin[3]
    g1, g2 = gx * cf - gz * sf, gx * sf + gz * cf
    g[0], g[1], g[2], g[3] = 0.0, g2 * cs[0], g1 * s - gy * c, g2 * c
    g[4], g[5], g[6], g[7] = g1 * c + gy * s, -g2 * s, 0.0, -g1
    for i in range(2):
        st, ct = math.sin(kin[4 + i] + fe), math.cos(kin[4 + i] + fe)
        g[8 + 2 * i] = gx * st + gz * ct
        g[9 + 2 * i] = -gx * ct + gz * st


@njit(cache=True)
def _stops(cs, q0, q1, qd0, qd1):
    """Penetration beyond the ROM and the velocity while penetrating; WristModel._stops."""
    pen0 = pen1 = vel0 = vel1 = 0.0
    if q0 > cs[26]:
        pen0, vel0 = q0 - cs[26], qd0
    elif q0 < cs[24]:
        pen0, vel0 = q0 - cs[24], qd0
    if q1 > cs[27]:
        pen1, vel1 = q1 - cs[27], qd1
    elif q1 < cs[25]:
        pen1, vel1 = q1 - cs[25], qd1
    return pen0, pen1, vel0, vel1


@njit(cache=True)
def _h(cs, kin, g, q0, q1, qd0, qd1):
    """h(q, qd) (2 floats) with g filled by _gravity; WristModel._h."""
    pl = cs[_P0:]
    m, mcx, mcy, mcz = pl[0], pl[1], pl[2], pl[3]
    h0 = mcx * g[2] + mcy * g[4]
    h1 = m * g[1] + mcx * g[3] + mcy * g[5] + mcz * g[7]
    for i in range(2):
        cx, cz = pl[11 + 3 * i], pl[12 + 3 * i]
        dv = cx * g[8 + 2 * i] + cz * g[9 + 2 * i]
        h0 += dv * kin[6 + i]
        h1 += dv
    p0, p1, v0, v1 = _stops(cs, q0, q1, qd0, qd1)
    ks, ds = pl[22], pl[23]
    h0 += cs[18] * q0 + cs[19] * q1 + cs[21] * qd0 + cs[22] * qd1 + ks * p0 + ds * v0
    h1 += cs[19] * q0 + cs[20] * q1 + cs[22] * qd0 + cs[23] * qd1 + ks * p1 + ds * v1
    return h0, h1


@njit(types.int64(_a1, _f8, _f8, _f8, _f8, _a1), cache=True)
def h_terms(cs, q0, q1, qd0, qd1, out):
    """out (2,) = h(q, qd); WristModel.h."""
    kin = np.empty(16)
    bad = kinematics(cs, q0, q1, kin)
    if bad:
        return bad
    g = np.empty(12)
    _gravity(cs, kin, q1, g)
    out[0], out[1] = _h(cs, kin, g, q0, q1, qd0, qd1)
    return 0


@njit(cache=True)
def _basis(kin, d, col, mb, db):
    """(M11, M12, M22) and (dM11, dM12, dM22) of inertial parameter ``col`` (all zero for the
    parameters outside the basis of WristModel.regressor); returns whether col is in it."""
    s, c = kin[0], kin[1]
    p0, p1, dd0, dd1 = kin[6], kin[7], kin[8], kin[9]
    for j in range(3):
        mb[j] = 0.0
        db[j] = 0.0
    if col == 0:
        mb[2] = d * d
    elif col == 1:
        mb[2], db[2] = 2.0 * d * c, -2.0 * d * s
    elif col == 2:
        mb[2], db[2] = -2.0 * d * s, -2.0 * d * c
    elif col == 4:
        mb[2], db[2] = s * s, 2.0 * s * c
    elif col == 5:
        mb[2], db[2] = 2.0 * s * c, 2.0 * (c * c - s * s)
    elif col == 6:
        mb[1], db[1] = s, c
    elif col == 7:
        mb[2], db[2] = c * c, -2.0 * s * c
    elif col == 8:
        mb[1], db[1] = c, -s
    elif col == 9:
        mb[0] = 1.0
    elif col == 10:
        mb[0], mb[1], mb[2], db[0], db[1] = p0 * p0, p0, 1.0, 2.0 * p0 * dd0, dd0
    elif col == 13:
        mb[0], mb[1], mb[2], db[0], db[1] = p1 * p1, p1, 1.0, 2.0 * p1 * dd1, dd1
    else:
        return False
    return True


@njit(cache=True)
def _constant_part(kin, g, col, q0, q1, qd0, qd1, pen0, pen1, vel0, vel1):
    """The part of regressor column ``col`` that does not multiply zeta or zeta_d."""
    p0, p1 = kin[6], kin[7]
    if col < 4:
        return g[2 * col], g[2 * col + 1]
    if col == 11:
        return g[8] * p0, g[8]
    if col == 12:
        return g[9] * p0, g[9]
    if col == 14:
        return g[10] * p1, g[10]
    if col == 15:
        return g[11] * p1, g[11]
    if col == 16:
        return q0, 0.0
    if col == 17:
        return q1, q0
    if col == 18:
        return 0.0, q1
    if col == 19:
        return qd0, 0.0
    if col == 20:
        return qd1, qd0
    if col == 21:
        return 0.0, qd1
    if col == 22:
        return pen0, pen1
    if col == 23:
        return vel0, vel1
    return 0.0, 0.0


@njit(types.int64(_a1, _f8, _f8, _f8, _f8, _f8, _f8, _f8, _f8, _a2), cache=True)
def regressor(cs, q0, q1, qd0, qd1, z0, z1, a0, a1, out):
    """out (24, 2) = J_p of Eq. (13) with u_f = 0 at q, qd, zeta = (z0, z1), zeta_d = (a0,
    a1); WristModel.regressor."""
    kin = np.empty(16)
    bad = kinematics(cs, q0, q1, kin)
    if bad:
        return bad
    g = np.empty(12)
    _gravity(cs, kin, q1, g)
    p0, p1, v0, v1 = _stops(cs, q0, q1, qd0, qd1)
    mb, db = np.empty(3), np.empty(3)
    d = cs[0]
    for col in range(24):
        if _basis(kin, d, col, mb, db):
            d11, d12, d22 = db[0], db[1], db[2]
            mq1 = d12 * qd0 + d22 * qd1
            c0 = 0.5 * d11 * qd0 * z0 + 0.5 * (d12 * qd0 - mq1) * z1
            c1 = 0.5 * (d12 * qd0 + mq1) * z0 + 0.5 * d22 * qd0 * z1
            out[col, 0] = mb[0] * a0 + mb[1] * a1 + c0
            out[col, 1] = mb[1] * a0 + mb[2] * a1 + c1
            if col < 4:
                out[col, 0] += g[2 * col]
                out[col, 1] += g[2 * col + 1]
        else:
            out[col, 0], out[col, 1] = _constant_part(kin, g, col, q0, q1, qd0, qd1,
                                                        p0, p1, v0, v1)
    return 0


@njit(cache=True)
def kinematics_and_gravity(cs, q0, q1, kin, g):
    """kin (16,) of :func:`kinematics` and g (12,) of the gravity terms at q; returns 0 or the
    loop that cannot close."""
    bad = kinematics(cs, q0, q1, kin)
    if bad:
        return bad
    _gravity(cs, kin, q1, g)
    return 0


@njit(cache=True)
def head_terms(cs, kin, g, q0, q1, qd0, qd1, out):
    """out[0:14] = M, C(q, qd), h(q, qd), J_ue (the head of :func:`control_terms`' layout)
    from kin and g of :func:`kinematics_and_gravity`."""
    d11, d12, d22 = kin[13], kin[14], kin[15]
    mq1 = d12 * qd0 + d22 * qd1
    out[0], out[1], out[2], out[3] = kin[10], kin[11], kin[11], kin[12]
    out[4], out[5] = 0.5 * d11 * qd0, 0.5 * (d12 * qd0 - mq1)
    out[6], out[7] = 0.5 * (d12 * qd0 + mq1), 0.5 * d22 * qd0
    out[8], out[9] = _h(cs, kin, g, q0, q1, qd0, qd1)
    out[10], out[11], out[12], out[13] = kin[6], 1.0, kin[7], 1.0


@njit(types.int64(_a1, _f8, _f8, _f8, _f8, _i1, _a1), cache=True)
def control_terms(cs, q0, q1, qd0, qd1, rows, out):
    """M, C, h, J_ue and the linear parts of the regressor rows ``rows`` at (q, qd), in the
    layout of the module docstring."""
    kin = np.empty(16)
    g = np.empty(12)
    bad = kinematics_and_gravity(cs, q0, q1, kin, g)
    if bad:
        return bad
    head_terms(cs, kin, g, q0, q1, qd0, qd1, out)
    p0, p1, v0, v1 = _stops(cs, q0, q1, qd0, qd1)
    mb, db = np.empty(3), np.empty(3)
    d = cs[0]
    for j in range(rows.size):
        col = rows[j]
        o = N_TERMS_HEAD + N_TERMS_ROW * j
        for i in range(8):
            out[o + i] = 0.0
        if _basis(kin, d, col, mb, db):
            out[o], out[o + 1], out[o + 2], out[o + 3] = mb[0], mb[1], mb[1], mb[2]
            b11, b12, b22 = db[0], db[1], db[2]
            bq1 = b12 * qd0 + b22 * qd1
            out[o + 4], out[o + 5] = 0.5 * b11 * qd0, 0.5 * (b12 * qd0 - bq1)
            out[o + 6], out[o + 7] = 0.5 * (b12 * qd0 + bq1), 0.5 * b22 * qd0
            if col < 4:
                out[o + 8], out[o + 9] = g[2 * col], g[2 * col + 1]
            else:
                out[o + 8], out[o + 9] = 0.0, 0.0
        else:
            out[o + 8], out[o + 9] = _constant_part(kin, g, col, q0, q1, qd0, qd1,
                                                        p0, p1, v0, v1)
    return 0
