"""The reduced analytic model of the wrist plant in q = (q_RUD, q_FE): Eq. (1), (2) and (13).

    M(q) qdd + C(q, qd) qd + h(q, qd) = tau_human + tau_tremor + tau_dist + J_ue(q)^T tau_exo

It is exactly the mechanism that :mod:`plant.wrist.exudyn_model` builds in Exudyn (same
:class:`~plant.wrist.params.WristParams`, same frames; the package docstring describes the
mechanism):

* M(q) = sum over bodies of J_b^T M_b J_b: the hand link on the FE-RUD chain (its angular and
  origin velocities in hand axes are A(q_RUD) qd and B qd, both in closed form) plus the two
  cranks, each turning about a fixed axis with theta_i = psi_i(q_RUD) + q_FE.
* psi_i and its first two derivatives come from the loop closure |C_i - B_i| = L_i in closed
  form and by implicit differentiation, so J_ue = d theta / d q (Eq. (2)) and dM/dq are exact.
  M depends on q_RUD only (the linkage turns rigidly with FE).
* C(q, qd) holds the Christoffel symbols of M, so Mdot - 2 C is skew-symmetric.
* h(q, qd) = gravity + K q + D qd + soft stops (Exudyn's limit-stop law).
* The regressor J_p (Eq. (13) with u_f = 0): M, C and h are linear in the 24 parameters of
  :meth:`WristModel.parameter_names` (the standard inertial parameters of the hand link, the
  cranks' axial inertia and first moments, stiffness, damping and stop coefficients).

Controllers use it as their known model M0, C0, h0 (plant.model.RigidBodyModel). Everything
is written out in scalar closed form; the kinematics of the last configuration are cached, so
M, C, h, J_ue and the regressor at one q share them.

Backends: the pure-Python closed forms below are the reference (``backend="python"``). With
``backend="numba"`` (the default ``"auto"`` when numba imports) the kinematics, h and the
regressor run as compiled kernels (:mod:`plant.wrist.kernels`) that repeat the reference's
floating-point operations one for one (equal to about 1e-16; the tests ask 1e-12), and
:meth:`WristModel.control_terms` gives everything the adaptive controller needs at one
(q, qd) in one call. Medians at a new q (benchmarks/bench_controllers.py, AMD EPYC):
regressor 54 -> 5.9 us, M 11.7 -> 5.7 us (most of it is Python around a 1 us kernel),
M, C, h and J_ue together 30 -> 17 us; ``control_terms`` with the 7 rows of paper A's
Fig. 8 configuration 3.4 us.

Closed forms (s, c = sin, cos q_RUD; d = axis offset; hand parameters about the hand-frame
origin; I_i, psi_i', psi_i'' of crank i):

    M11 = Izz + sum I_i psi_i'^2          M12 = Ixz s + Iyz c + sum I_i psi_i'
    M22 = Ixx s^2 + 2 Ixy s c + Iyy c^2 + m d^2 + 2 d (c mcx - s mcy) + sum I_i

from omega_H = (s qd_FE, c qd_FE, qd_RUD) and v_origin = (0, 0, -d qd_FE) in hand axes.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

import numpy as np

from .geometry import (
    coupler_length,
    crank_link_inertia,
    crank_pivot,
    hand_attach_local,
    hand_link_inertia,
)
from .params import WristParams

try:  # inside the wrist_plant FMU this package runs without exocosim (and without numba)
    from cosim import kernels
except ImportError:  # pragma: no cover - exercised only inside the FMU
    kernels = None

log = logging.getLogger(__name__)
#: the compiled kernels, a sibling module (named relative to this package, which the FMU
#: build renames)
_KERNELS = f"{__package__}.kernels"


def _resolve_backend(backend: str) -> ModuleType | None:
    if kernels is None:
        if backend == "numba":
            raise ImportError("WristModel: backend 'numba' needs exocosim's cosim.kernels, "
                              "which does not import here; use backend 'python'")
        return None
    return kernels.resolve_backend(backend, _KERNELS, "WristModel", reference="python")


PARAMETER_NAMES = (
    "hand_m", "hand_mcx", "hand_mcy", "hand_mcz",
    "hand_Ixx", "hand_Ixy", "hand_Ixz", "hand_Iyy", "hand_Iyz", "hand_Izz",
    "crank1_Iyy", "crank1_mcx", "crank1_mcz", "crank2_Iyy", "crank2_mcx", "crank2_mcz",
    "K_rud", "K_coupling", "K_fe", "D_rud", "D_coupling", "D_fe", "stop_k", "stop_d",
)


class _Kinematics:
    """Everything that depends on q only, computed once per configuration."""

    __slots__ = ("key", "s", "c", "sf", "cf", "psi", "dpsi", "ddpsi", "mass", "dmass")


def _christoffel_times(dm: tuple[float, float, float], qd0: float, qd1: float, z0: float,
                       z1: float) -> tuple[float, float]:
    """C(q, qd) z with C from the Christoffel symbols of M, M depending on q_RUD only:
    C00 = d11 qd0 / 2, C01 = (d12 qd0 - (d12 qd0 + d22 qd1)) / 2,
    C10 = (d12 qd0 + (d12 qd0 + d22 qd1)) / 2, C11 = d22 qd0 / 2 (dM = (d11, d12, d22))."""
    d11, d12, d22 = dm
    mq1 = d12 * qd0 + d22 * qd1
    return (0.5 * d11 * qd0 * z0 + 0.5 * (d12 * qd0 - mq1) * z1,
            0.5 * (d12 * qd0 + mq1) * z0 + 0.5 * d22 * qd0 * z1)


class WristModel:
    """Reduced model of the wrist plant; implements :class:`plant.model.RigidBodyModel`.

    ``WristModel()`` uses the default :class:`WristParams`; ``WristModel(params)`` or
    ``WristModel(hand_mass_kg=0.5, ...)`` (overrides, as scenario ``model_params`` give them).
    ``backend``: "auto" (numba when it imports, else Python), "numba" or "python" (the
    reference); the resolved choice is :attr:`backend`.
    """

    n_q = 2
    n_u = 2
    n_p = len(PARAMETER_NAMES)

    def __init__(self, params: WristParams | None = None, *, backend: str = "auto",
                 **overrides: Any):
        p = params if params is not None else WristParams()
        if overrides:
            p = p.replace(**overrides)
        self.params = p
        self._d = p.axis_offset_m
        self._g = (p.gravity_x_mps2, p.gravity_y_mps2, p.gravity_z_mps2)
        self._attach = [tuple(float(x) for x in hand_attach_local(p, i)) for i in range(2)]
        self._pivot_y = [float(crank_pivot(p, i)[1]) for i in range(2)]
        self._L = [coupler_length(p, i) for i in range(2)]
        self._theta0 = p.crank_neutral_angle_rad
        self._r = p.crank_length_m
        self._p = self._parameter_vector(hand_link_inertia(p), crank_link_inertia(p))
        self._pl = self._p.tolist()
        #: the inertial parameters M(q) needs, unpacked once (mass_terms runs in every step
        #: of the plant's stepper, through AccelerationJump)
        pl = self._pl
        self._m_consts = (pl[0], pl[1], pl[2], pl[4], pl[5], pl[6], pl[7], pl[8], pl[9],
                          pl[10], pl[13], self._d)
        self._k = (p.stiffness_rud_nm_per_rad, p.stiffness_coupling_nm_per_rad,
                   p.stiffness_fe_nm_per_rad)
        self._dmp = (p.damping_rud_nms_per_rad, p.damping_coupling_nms_per_rad,
                     p.damping_fe_nms_per_rad)
        self._lo = (p.rom_rud_min_rad, p.rom_fe_min_rad)
        self._hi = (p.rom_rud_max_rad, p.rom_fe_max_rad)
        self._branch = [self._branch_sign(i) for i in range(2)]
        self._kin: _Kinematics | None = None
        self._nb = _resolve_backend(backend)
        self.backend = "python" if self._nb is None else "numba"
        if self._nb is not None:
            self._consts = self.kernel_constants()
            self._kbuf = np.empty(16)
            self._hbuf = np.empty(2)

    def kernel_constants(self) -> np.ndarray:
        """The constants ``cs`` the compiled kernels read (plant.wrist.kernels.CONSTS, then
        the parameter vector p): the numba backend's and the native FMU's (plant/wrist/
        native.py)."""
        from .kernels import pack_consts  # numba is needed only here (kernels import it)

        return pack_consts(self._d, self._g, self._attach, self._pivot_y, self._L,
                           self._theta0, self._r, self._branch, self._k, self._dmp, self._lo,
                           self._hi, self._p)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_nb"] = None                  # a module does not pickle; set again on load
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self.backend == "numba":
            self._nb = _resolve_backend("numba")

    def _parameter_vector(self, hand: Any, crank: Any) -> np.ndarray:
        p = self.params
        i_o = hand.about_origin()
        crank_i = crank.about_origin()[1, 1]
        mc_crank = crank.mass * crank.com
        return np.array([
            hand.mass, *(hand.mass * hand.com),
            i_o[0, 0], i_o[0, 1], i_o[0, 2], i_o[1, 1], i_o[1, 2], i_o[2, 2],
            crank_i, mc_crank[0], mc_crank[2], crank_i, mc_crank[0], mc_crank[2],
            p.stiffness_rud_nm_per_rad, p.stiffness_coupling_nm_per_rad,
            p.stiffness_fe_nm_per_rad, p.damping_rud_nms_per_rad,
            p.damping_coupling_nms_per_rad, p.damping_fe_nms_per_rad,
            p.stop_stiffness_nm_per_rad, p.stop_damping_nms_per_rad])

    # -- loop closure ------------------------------------------------------------------------
    def _loop_vectors(self, s: float, c: float, i: int) -> tuple[float, ...]:
        """At (RUD, FE = 0): R_z c_i (x, y) and e = C_i - A_i (x, y, z) of loop i."""
        ax, ay, az = self._attach[i]
        rcx, rcy = c * ax - s * ay, s * ax + c * ay
        return rcx, rcy, self._d + rcx, rcy - self._pivot_y[i], az

    def _closure(self, s: float, c: float, i: int) -> tuple[float, ...]:
        """At (RUD, FE = 0): R_z c_i, e = C_i - A_i, beta and k / rho of rho cos(phi - beta)
        = k, with k = (|e|^2 + r^2 - L^2) / (2 r)."""
        rcx, rcy, ex, ey, ez = self._loop_vectors(s, c, i)
        r, big_l = self._r, self._L[i]
        k = (ex * ex + ey * ey + ez * ez + r * r - big_l * big_l) / (2.0 * r)
        return rcx, rcy, ex, ey, ez, math.atan2(ex, ez), k / math.hypot(ex, ez)

    def _branch_sign(self, i: int) -> float:
        beta = self._closure(0.0, 1.0, i)[5]
        return 1.0 if self._theta0 - beta >= 0.0 else -1.0

    def _psi(self, s: float, c: float, i: int) -> tuple[float, float, float]:
        """psi_i = theta_i at FE = 0 and its first two derivatives in q_RUD (Eq. (2) needs
        psi'): the crank angle phi from the loop closure, then :meth:`_psi_rates`."""
        rcx, rcy, ex, ey, ez, beta, cos_ = self._closure(s, c, i)
        if abs(cos_) > 1.0:
            raise ValueError(f"WristModel: loop {i + 1} cannot close at q_RUD = "
                             f"{math.atan2(s, c):.4g} rad (|cos| = {abs(cos_):.4g} > 1)")
        phi = beta + self._branch[i] * math.acos(cos_)
        dpsi, ddpsi = self._psi_rates(rcx, rcy, ex, ey, ez, phi)
        return phi - self._theta0, dpsi, ddpsi

    def _psi_rates(self, rcx: float, rcy: float, ex: float, ey: float, ez: float,
                   phi: float) -> tuple[float, float]:
        """psi_i' and psi_i'' at the crank angle phi (from the neutral direction), by implicit
        differentiation of g = |e - u|^2 - L^2 = 0 with u = R_y(phi) b, e = C_i - A_i."""
        ux, uz = self._r * math.sin(phi), self._r * math.cos(phi)
        dux, duz = uz, -ux                      # u' = e_y x u
        dex, dey = -rcy, rcx                    # e' = e_z x R_z c_i
        fx, fy, fz = ex - ux, ey, ez - uz
        g_q = 2.0 * (fx * dex + fy * dey)
        g_t = -2.0 * (fx * dux + fz * duz)
        dpsi = -g_q / g_t
        g_qq = 2.0 * (dex * dex + dey * dey - fx * rcx - fy * rcy)   # e'' = -(R_z c_i)_xy
        g_qt = -2.0 * dex * dux
        g_tt = 2.0 * (dux * dux + duz * duz + fx * ux + fz * uz)    # u'' = -u
        ddpsi = -(g_qq + 2.0 * g_qt * dpsi + g_tt * dpsi * dpsi) / g_t
        return dpsi, ddpsi

    def psi_rates_at(self, s: float, c: float, i: int, phi: float) -> tuple[float, float]:
        """psi_i' and psi_i'' at sin, cos of q_RUD = (s, c) with the crank angle phi given
        (theta_i - q_FE + crank_neutral_angle_rad) instead of solved from the loop closure:
        the stepper's AccelerationJump reads phi from the Exudyn state."""
        rcx, rcy, ex, ey, ez = self._loop_vectors(s, c, i)
        return self._psi_rates(rcx, rcy, ex, ey, ez, phi)

    def mass_terms(self, s: float, c: float, d0: float, d1: float) -> tuple[float, float, float]:
        """(M11, M12, M22) of M(q) in q = (RUD, FE) at sin, cos of q_RUD = (s, c) and
        psi_i' = (d0, d1): the one closed form of M (module docstring; Eq. (1))."""
        m, mcx, mcy, ixx, ixy, ixz, iyy, iyz, izz, i1, i2, d = self._m_consts
        return (izz + i1 * d0 * d0 + i2 * d1 * d1,
                ixz * s + iyz * c + i1 * d0 + i2 * d1,
                ixx * s * s + 2.0 * ixy * s * c + iyy * c * c + m * d * d
                + 2.0 * d * (c * mcx - s * mcy) + i1 + i2)

    def _loop_error(self, loop: int, rud: float) -> ValueError:
        """The reference's message for a loop that cannot close (kernel status ``loop``)."""
        s, c = math.sin(rud), math.cos(rud)
        cos_ = self._closure(s, c, loop - 1)[6]
        return ValueError(f"WristModel: loop {loop} cannot close at q_RUD = "
                          f"{math.atan2(s, c):.4g} rad (|cos| = {abs(cos_):.4g} > 1)")

    def _kinematics(self, q: Sequence[float]) -> _Kinematics:
        rud, fe = float(q[0]), float(q[1])
        kin = self._kin
        if kin is not None and kin.key == (rud, fe):
            return kin
        kin = _Kinematics()
        kin.key = (rud, fe)
        if self._nb is not None:
            bad = self._nb.kinematics(self._consts, rud, fe, self._kbuf)
            if bad:
                raise self._loop_error(bad, rud)
            v = self._kbuf.tolist()
            kin.s, kin.c, kin.sf, kin.cf = v[0:4]
            kin.psi, kin.dpsi, kin.ddpsi = (v[4], v[5]), (v[6], v[7]), (v[8], v[9])
            kin.mass, kin.dmass = (v[10], v[11], v[12]), (v[13], v[14], v[15])
            self._kin = kin
            return kin
        s, c = math.sin(rud), math.cos(rud)
        kin.s, kin.c, kin.sf, kin.cf = s, c, math.sin(fe), math.cos(fe)
        (p0, d0, dd0), (p1, d1, dd1) = self._psi(s, c, 0), self._psi(s, c, 1)
        kin.psi, kin.dpsi, kin.ddpsi = (p0, p1), (d0, d1), (dd0, dd1)
        kin.mass = self.mass_terms(s, c, d0, d1)
        _, mcx, mcy, _, ixx, ixy, ixz, iyy, iyz, _, i1, _, _, i2, _, _ = self._pl[:16]
        d = self._d
        kin.dmass = (2.0 * (i1 * d0 * dd0 + i2 * d1 * dd1),
                     ixz * c - iyz * s + i1 * dd0 + i2 * dd1,
                     2.0 * (ixx - iyy) * s * c + 2.0 * ixy * (c * c - s * s)
                     - 2.0 * d * (s * mcx + c * mcy))
        self._kin = kin
        return kin

    def crank_angles(self, q: Sequence[float]) -> np.ndarray:
        """Actuator angles theta (2,) at q: theta_i = psi_i(q_RUD) + q_FE."""
        kin = self._kinematics(q)
        return np.array(kin.psi) + kin.key[1]

    def J_ue(self, q: np.ndarray) -> np.ndarray:
        """Actuator Jacobian of Eq. (2), (2, 2): theta_dot = J_ue qd, u2 = J_ue^T u_e."""
        d0, d1 = self._kinematics(q).dpsi
        return np.array([[d0, 1.0], [d1, 1.0]])

    # -- dynamics ----------------------------------------------------------------------------
    def M(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix (2, 2): hand link and cranks, sum of J^T M_b J (closed form)."""
        m11, m12, m22 = self._kinematics(q).mass
        return np.array([[m11, m12], [m12, m22]])

    def dM(self, q: np.ndarray) -> np.ndarray:
        """dM/dq (2, 2, 2) with the derivative index last; dM/dq_FE = 0."""
        d11, d12, d22 = self._kinematics(q).dmass
        out = np.zeros((2, 2, 2))
        out[:, :, 0] = [[d11, d12], [d12, d22]]
        return out

    def C(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis/centripetal matrix from the Christoffel symbols of M (Mdot - 2C skew)."""
        d11, d12, d22 = self._kinematics(q).dmass
        qd0, qd1 = float(qd[0]), float(qd[1])
        mq1 = d12 * qd0 + d22 * qd1
        return np.array([[0.5 * d11 * qd0, 0.5 * (d12 * qd0 - mq1)],
                         [0.5 * (d12 * qd0 + mq1), 0.5 * d22 * qd0]])

    def _gravity_terms(self, kin: _Kinematics) -> tuple[float, ...]:
        """dV/dq per unit parameter: hand m, mcx, mcy, mcz (RUD, FE pairs), then per crank
        the factors of mcx and mcz that multiply (psi_i', 1)."""
        gx, gy, gz = self._g
        s, c, sf, cf = kin.s, kin.c, kin.sf, kin.cf
        g1, g2 = gx * cf - gz * sf, gx * sf + gz * cf
        out = [0.0, g2 * self._d, g1 * s - gy * c, g2 * c, g1 * c + gy * s, -g2 * s, 0.0, -g1]
        for i in range(2):
            st, ct = math.sin(kin.psi[i] + kin.key[1]), math.cos(kin.psi[i] + kin.key[1])
            out += [gx * st + gz * ct, -gx * ct + gz * st]
        return tuple(out)

    def _stops(self, q0: float, q1: float, qd0: float, qd1: float) -> tuple[float, ...]:
        """Penetration beyond the ROM and the velocity while penetrating (Exudyn's law)."""
        pen, vel = [0.0, 0.0], [0.0, 0.0]
        for j, (x, v) in enumerate(((q0, qd0), (q1, qd1))):
            if x > self._hi[j]:
                pen[j], vel[j] = x - self._hi[j], v
            elif x < self._lo[j]:
                pen[j], vel[j] = x - self._lo[j], v
        return pen[0], pen[1], vel[0], vel[1]

    def _h(self, q0: float, q1: float, qd0: float, qd1: float) -> tuple[float, float]:
        if self._nb is not None:
            bad = self._nb.h_terms(self._consts, q0, q1, qd0, qd1, self._hbuf)
            if bad:
                raise self._loop_error(bad, q0)
            h0, h1 = self._hbuf.tolist()
            return h0, h1
        kin = self._kinematics((q0, q1))
        pl = self._pl
        g = self._gravity_terms(kin)
        m, mcx, mcy, mcz = pl[0:4]
        h0 = mcx * g[2] + mcy * g[4]
        h1 = m * g[1] + mcx * g[3] + mcy * g[5] + mcz * g[7]
        for i, (cx, cz) in enumerate(((pl[11], pl[12]), (pl[14], pl[15]))):
            dv = cx * g[8 + 2 * i] + cz * g[9 + 2 * i]
            h0 += dv * kin.dpsi[i]
            h1 += dv
        k, dmp = self._k, self._dmp
        p0, p1, v0, v1 = self._stops(q0, q1, qd0, qd1)
        ks, ds = pl[22], pl[23]
        h0 += k[0] * q0 + k[1] * q1 + dmp[0] * qd0 + dmp[1] * qd1 + ks * p0 + ds * v0
        h1 += k[1] * q0 + k[2] * q1 + dmp[1] * qd0 + dmp[2] * qd1 + ks * p1 + ds * v1
        return h0, h1

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Generalized gravity torque dV/dq (the part of h from gravity)."""
        kin = self._kinematics(q)
        g, pl = self._gravity_terms(kin), self._pl
        m, mcx, mcy, mcz = pl[0:4]
        out = [mcx * g[2] + mcy * g[4], m * g[1] + mcx * g[3] + mcy * g[5] + mcz * g[7]]
        for i, (cx, cz) in enumerate(((pl[11], pl[12]), (pl[14], pl[15]))):
            dv = cx * g[8 + 2 * i] + cz * g[9 + 2 * i]
            out[0] += dv * kin.dpsi[i]
            out[1] += dv
        return np.array(out)

    def h(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Gravity, stiffness, damping and soft stops, (2,)."""
        return np.array(self._h(float(q[0]), float(q[1]), float(qd[0]), float(qd[1])))

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau_q: np.ndarray,
                         tau_exo: np.ndarray) -> np.ndarray:
        """qdd of Eq. (1) for summed generalized torques tau_q and actuator torques tau_exo."""
        q0, q1, qd0, qd1 = float(q[0]), float(q[1]), float(qd[0]), float(qd[1])
        kin = self._kinematics((q0, q1))
        m11, m12, m22 = kin.mass
        c0, c1 = _christoffel_times(kin.dmass, qd0, qd1, qd0, qd1)
        h0, h1 = self._h(q0, q1, qd0, qd1)
        e0, e1 = float(tau_exo[0]), float(tau_exo[1])
        (j0, j1) = kin.dpsi
        r0 = float(tau_q[0]) + j0 * e0 + j1 * e1 - c0 - h0
        r1 = float(tau_q[1]) + e0 + e1 - c1 - h1
        det = m11 * m22 - m12 * m12
        return np.array([(m22 * r0 - m12 * r1) / det, (m11 * r1 - m12 * r0) / det])

    def equilibrium(self, tau_q: Sequence[float] = (0.0, 0.0),
                    tau_exo: Sequence[float] = (0.0, 0.0),
                    q_guess: Sequence[float] = (0.0, 0.0), tol: float = 1e-12) -> np.ndarray:
        """Static equilibrium q: h(q, 0) = tau_q + J_ue(q)^T tau_exo (Newton, central
        differences), e.g. a start q0 at rest under gravity. Raises ValueError if Newton does
        not converge in 50 iterations."""
        tq, te = np.asarray(tau_q, dtype=float), np.asarray(tau_exo, dtype=float)
        q = np.array(q_guess, dtype=float)
        zero = np.zeros(2)

        def residual(x: np.ndarray) -> np.ndarray:
            return self.h(x, zero) - tq - self.J_ue(x).T @ te

        for _ in range(50):
            r = residual(q)
            if np.max(np.abs(r)) < tol:
                return q
            jac = np.column_stack([(residual(q + d) - residual(q - d)) / 2e-7
                                   for d in (np.array([1e-7, 0.0]), np.array([0.0, 1e-7]))])
            q = q - np.linalg.solve(jac, r)
        raise ValueError(f"WristModel.equilibrium: no convergence from q_guess = {q_guess} "
                         f"(last q = {q}, residual {residual(q)} N.m)")

    # -- energy ------------------------------------------------------------------------------
    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        qd = np.asarray(qd, dtype=float)
        return 0.5 * float(qd @ self.M(q) @ qd)

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravity (zero at the height of the FE axis), springs and stops, J."""
        q0, q1 = float(q[0]), float(q[1])
        kin = self._kinematics((q0, q1))
        gx, gy, gz = self._g
        pl = self._pl
        s, c, sf, cf = kin.s, kin.c, kin.sf, kin.cf
        u = c * pl[1] - s * pl[2] + pl[0] * self._d       # R_z (m c) + m d e_x, x component
        v = s * pl[1] + c * pl[2]
        w = pl[3]
        grav = -(gx * (cf * u + sf * w) + gy * v + gz * (-sf * u + cf * w))
        for i, (cx, cz) in enumerate(((pl[11], pl[12]), (pl[14], pl[15]))):
            st, ct = math.sin(kin.psi[i] + q1), math.cos(kin.psi[i] + q1)
            grav -= gx * (ct * cx + st * cz) + gz * (-st * cx + ct * cz)
        k = self._k
        p0, p1, _, _ = self._stops(q0, q1, 0.0, 0.0)
        return (grav + 0.5 * (k[0] * q0 * q0 + 2.0 * k[1] * q0 * q1 + k[2] * q1 * q1)
                + 0.5 * pl[22] * (p0 * p0 + p1 * p1))

    def energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        return self.kinetic_energy(q, qd) + self.potential_energy(q)

    # -- regressor, Eq. (13) -----------------------------------------------------------------
    def parameters(self) -> np.ndarray:
        """The true parameter vector p (24,), in :meth:`parameter_names` order."""
        return self._p.copy()

    @staticmethod
    def parameter_names() -> tuple[str, ...]:
        """Names of p: hand link about the hand-frame origin (on the RUD axis, hand axes):
        mass, first moments m*c, inertia tensor; per crank: inertia about its axis and first
        moments in crank axes; K and D in (RUD, FE); stop stiffness and damping."""
        return PARAMETER_NAMES

    def regressor(self, q: np.ndarray, qd: np.ndarray, zeta: np.ndarray,
                  zeta_d: np.ndarray) -> np.ndarray:
        """J_p (24, 2) with J_p^T p = M zeta_d + C(q, qd) zeta + h(q, qd), Eq. (13), u_f = 0.

        Column l is the model with parameter l set to 1 and all others to 0: M, dM/dq_RUD
        and the gravity terms are linear in p (see the closed forms in the module docstring).
        """
        q0, q1, qd0, qd1 = float(q[0]), float(q[1]), float(qd[0]), float(qd[1])
        z0, z1, a0, a1 = float(zeta[0]), float(zeta[1]), float(zeta_d[0]), float(zeta_d[1])
        if self._nb is not None:
            out = np.empty((self.n_p, 2))
            bad = self._nb.regressor(self._consts, q0, q1, qd0, qd1, z0, z1, a0, a1, out)
            if bad:
                raise self._loop_error(bad, q0)
            return out
        kin = self._kinematics((q0, q1))
        s, c, d = kin.s, kin.c, self._d
        (p0, p1), (dd0, dd1) = kin.dpsi, kin.ddpsi
        # (M11, M12, M22) and (dM11, dM12, dM22) per inertial parameter
        basis = {
            0: ((0.0, 0.0, d * d), (0.0, 0.0, 0.0)),
            1: ((0.0, 0.0, 2.0 * d * c), (0.0, 0.0, -2.0 * d * s)),
            2: ((0.0, 0.0, -2.0 * d * s), (0.0, 0.0, -2.0 * d * c)),
            4: ((0.0, 0.0, s * s), (0.0, 0.0, 2.0 * s * c)),
            5: ((0.0, 0.0, 2.0 * s * c), (0.0, 0.0, 2.0 * (c * c - s * s))),
            6: ((0.0, s, 0.0), (0.0, c, 0.0)),
            7: ((0.0, 0.0, c * c), (0.0, 0.0, -2.0 * s * c)),
            8: ((0.0, c, 0.0), (0.0, -s, 0.0)),
            9: ((1.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
            10: ((p0 * p0, p0, 1.0), (2.0 * p0 * dd0, dd0, 0.0)),
            13: ((p1 * p1, p1, 1.0), (2.0 * p1 * dd1, dd1, 0.0)),
        }
        out = np.zeros((self.n_p, 2))
        for col, ((m11, m12, m22), dm) in basis.items():
            c0, c1 = _christoffel_times(dm, qd0, qd1, z0, z1)
            out[col] = (m11 * a0 + m12 * a1 + c0, m12 * a0 + m22 * a1 + c1)
        g = self._gravity_terms(kin)
        for col in range(4):                               # hand m, mcx, mcy, mcz
            out[col, 0] += g[2 * col]
            out[col, 1] += g[2 * col + 1]
        out[11] = (g[8] * p0, g[8])
        out[12] = (g[9] * p0, g[9])
        out[14] = (g[10] * p1, g[10])
        out[15] = (g[11] * p1, g[11])
        out[16] = (q0, 0.0)
        out[17] = (q1, q0)
        out[18] = (0.0, q1)
        out[19] = (qd0, 0.0)
        out[20] = (qd1, qd0)
        out[21] = (0.0, qd1)
        pen0, pen1, v0, v1 = self._stops(q0, q1, qd0, qd1)
        out[22] = (pen0, pen1)
        out[23] = (v0, v1)
        return out

    # -- everything the adaptive controller needs, in one call -------------------------------
    def control_terms(self, q: np.ndarray, qd: np.ndarray, rows: Sequence[int],
                      out: np.ndarray | None = None) -> np.ndarray:
        """M, C(q, qd), h(q, qd), J_ue and the linear parts of the regressor rows ``rows`` at
        (q, qd), as one float64 array of size 14 + 10 len(rows) (written into ``out`` if
        given).

        Layout (2x2 blocks row-major): ``[0:4]`` M, ``[4:8]`` C, ``[8:10]`` h, ``[10:14]``
        J_ue, then per row j at ``14 + 10 j``: A (4), B (4), c (2) with regressor row
        ``rows[j]`` = A zeta_d + B zeta + c (Eq. (13) is linear in zeta and zeta_d).
        """
        fill = self.bind_control_terms(rows)
        need = 14 + 10 * len(rows)
        if out is None:
            out = np.empty(need)
        elif out.shape != (need,) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError(f"WristModel.control_terms: out must be a contiguous float64 array "
                             f"of shape ({need},) for {len(rows)} rows, found {out.dtype} "
                             f"{out.shape}")
        fill(np.asarray(q, dtype=float), np.asarray(qd, dtype=float), out)
        return out

    def bind_control_terms(self, rows: Sequence[int]
                           ) -> Callable[[np.ndarray, np.ndarray, np.ndarray], None]:
        """The unchecked fast form of :meth:`control_terms` for fixed ``rows`` (validated
        here, once): ``fill(q, qd, out)`` with float arrays q, qd (2,) and a contiguous
        float64 ``out`` of the right size. With the numba backend it is one compiled call
        (about 2 us); the Python backend assembles it from the reference methods.
        Controllers call it in their step (controllers.adaptive's numba step does)."""
        idx = np.array([int(r) for r in rows], dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_p):
            raise ValueError(f"WristModel.control_terms: rows must be in [0, {self.n_p}), "
                             f"found {idx.tolist()}")
        if self._nb is None:
            return lambda q, qd, out: self._control_terms_python(q, qd, idx, out)
        kernel, consts, loop_error = self._nb.control_terms, self._consts, self._loop_error

        def fill(q: np.ndarray, qd: np.ndarray, out: np.ndarray) -> None:
            bad = kernel(consts, q[0], q[1], qd[0], qd[1], idx, out)
            if bad:
                raise loop_error(bad, float(q[0]))
        return fill

    def _control_terms_python(self, q: np.ndarray, qd: np.ndarray, rows: np.ndarray,
                              out: np.ndarray) -> None:
        out[0:4] = self.M(q).ravel()
        out[4:8] = self.C(q, qd).ravel()
        out[8:10] = self.h(q, qd)
        out[10:14] = self.J_ue(q).ravel()
        zero, e = np.zeros(2), np.eye(2)
        c = self.regressor(q, qd, zero, zero)[rows]
        for j in range(2):
            a_j = self.regressor(q, qd, zero, e[j])[rows] - c     # column j of A
            b_j = self.regressor(q, qd, e[j], zero)[rows] - c     # column j of B
            for l in range(rows.size):
                o = 14 + 10 * l
                out[o + j], out[o + 2 + j] = a_j[l]
                out[o + 4 + j], out[o + 6 + j] = b_j[l]
        for l in range(rows.size):
            out[14 + 10 * l + 8: 14 + 10 * l + 10] = c[l]
