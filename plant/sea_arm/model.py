"""The reduced model of the SEA arm: the "known" model that paper B's controllers use.

Paper B, Eq. (1)-(2), in the free coordinates q of the chain (plant/sea_arm/chain.py):

    M(q) qdd + C(q, qd) qd + g(q) = K (theta - q) + tau_e + tau_f        (1)
    B thetadd + K (theta - q) = u                                          (2)

with the friction of Eq. (14) as a linear regression, tau_f = Y(qd) psi, read as in
PAPER_B.md Sec. 1 (14): Y = -[tanh(qd/v_s), qd, qd |qd|] per joint (the regularized sign of
the plant), so that psi holds Table II's numbers and tau_f opposes motion.

M is the composite of the links' translational and rotational inertia; C is the Christoffel
form from the exact derivatives dM/dq_k of a revolute chain (dz_i/dq_k = z_k x z_i and
dJv_i/dq_k = z_k x Jv_i for k <= i, so no finite differences), hence Mdot - 2C is skew;
g = dV/dq. The model covers the arm's physics; the plant adds what a controller does not know
exactly: the series-spring damping, the stops and the actuator saturation.

Model error: ``SeaArmModel(params, inertia_scale=..., gravity_scale=..., ...)`` scales the
terms so controllers can be tested against a wrong model (``exact()`` is the plant's own).

Speed: :meth:`SeaArmModel.terms` gives M, C and g at once from a numba kernel
(plant/sea_arm/kernels.py, about 6 us for n = 3) with ``backend="auto"`` or ``"numba"``; the
methods M, C, dM and g are the numpy reference (about 0.1-0.7 ms each), which ``terms`` also
uses with ``backend="numpy"``. The Exudyn stepper uses none of this in its step.
"""

from __future__ import annotations

import numpy as np

from .chain import Chain, build_chain, kinematics
from .params import SeaArmParams

try:  # the project's backend choice; inside the FMU, without exocosim, only the reference
    from cosim.kernels import CompiledBackend
except ImportError:  # pragma: no cover - exercised only inside the FMU
    class CompiledBackend:  # type: ignore[no-redef]
        def use_backend(self, requested: str, where: str) -> None:
            if requested not in ("auto", "numpy"):
                raise ValueError(f"{where}: backend {requested!r} needs exocosim and numba")
            self.backend, self._nb = "numpy", None


class SeaArmModel(CompiledBackend):
    """M, C, g, the friction regressor Y and the SEA terms of Eq. (1)-(2) and (14).

    Coordinates are the chain's free coordinates (the active joints, plus J0 first when it is
    unlocked). With J0 locked, as in paper B, they are exactly the actuated joints in port
    order, and ``n == n_q``.
    """

    KERNELS = "plant.sea_arm.kernels"
    REFERENCE = "numpy"

    def __init__(self, params: SeaArmParams | None = None, *, inertia_scale: float = 1.0,
                 gravity_scale: float = 1.0, stiffness_scale: float = 1.0,
                 rotor_scale: float = 1.0, backend: str = "numpy"):
        self.params = p = params if params is not None else SeaArmParams()
        self.chain: Chain = build_chain(p)
        self.n_q = self.chain.n_coordinates
        self.n = p.n
        self.active_index = np.array(self.chain.active_index)
        links = [jt.link for jt in self.chain.joints]
        self._m = inertia_scale * np.array([lk.mass for lk in links])
        self._c = np.array([lk.com for lk in links])
        self._i = inertia_scale * np.array([lk.inertia_com for lk in links])
        self._g = gravity_scale * self.chain.gravity
        self.K = stiffness_scale * np.array(p.per_active("sea_stiffness_nm_per_rad"))
        self.B = rotor_scale * np.array(p.per_active("rotor_inertia_kgm2"))
        self.v_s = p.friction_sign_velocity_rad_s
        #: friction parameters psi of Eq. (14), joint-major (a, b, c per joint): Table II
        self.psi = np.array([[p.joint(j, "friction_coulomb_nm"),
                              p.joint(j, "friction_viscous_nms_per_rad"),
                              p.joint(j, "friction_quadratic_nms2_per_rad2")]
                             for j in p.active_joints]).ravel()
        self.u_max = np.array(p.per_active("torque_limit_nm"))
        self._j0 = self.chain.j0_index
        if self._j0 is not None:
            self._j0_k = p.j0_stiffness_nm_per_rad
            self._j0_d = p.j0_damping_nms_per_rad
            # preload: the spring holds the girdle against gravity at the rest pose
            #: J0 spring preload: it holds the girdle against gravity at the rest pose
            self.j0_preload_nm = float(self._gravity_and_jacobians(np.zeros(self.n_q))[0][
                self._j0])
        self.use_backend(backend, "SeaArmModel")
        if self._nb is not None:
            axis, transform, offset, base, *_ = self._nb.pack(self.chain)
            self._consts = (axis, transform, offset, np.asarray(base, dtype=float), self._m,
                            self._c, self._i, self._g)
            self._work = np.empty(self._nb.work_size(self.n_q))
            self._zeros = np.zeros(self.n_q)
            self._no_c = np.empty((self.n_q, self.n_q))

    @classmethod
    def exact(cls, params: SeaArmParams | None = None, backend: str = "numpy") -> SeaArmModel:
        return cls(params, backend=backend)

    def terms(self, q: np.ndarray, qd: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """(M, C, g) at (q, qd) at once: the numba kernel, or the numpy reference. With
        ``qd=None`` C is not computed (None): M and g cost a third of the whole."""
        if self._nb is None:
            return self.M(q), None if qd is None else self.C(q, qd), self.g(q)
        n = self.n_q
        M, g = np.empty((n, n)), np.empty(n)
        C = np.empty((n, n)) if qd is not None else self._no_c
        q = np.ascontiguousarray(q, dtype=float)
        qd_arr = self._zeros if qd is None else np.ascontiguousarray(qd, dtype=float)
        self._nb.terms(*self._consts, q, qd_arr, M, C, g, self._work, qd is not None)
        if self._j0 is not None:
            g[self._j0] += self._j0_k * q[self._j0] - self.j0_preload_nm
        return M, (C if qd is not None else None), g

    # -- rigid-body terms --------------------------------------------------------------------
    def _bodies(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per link b: linear Jacobian of the CoM Jv (n, 3, n), the world inertia Iw
        (n, 3, 3), and the joint axes z (n, 3); Jw of link b is z^T on its ancestors."""
        R, o, z = kinematics(self.chain, q)
        n = self.n_q
        p = o + np.einsum("bij,bj->bi", R, self._c)
        Jv = np.zeros((n, 3, n))
        for b in range(n):
            Jv[b, :, : b + 1] = np.cross(z[: b + 1], p[b] - o[: b + 1]).T
        Iw = np.einsum("bij,bjk,blk->bil", R, self._i, R)
        return Jv, Iw, z, p

    def M(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix (n_q, n_q), symmetric positive definite."""
        Jv, Iw, z, _ = self._bodies(np.asarray(q, dtype=float))
        return self._mass(Jv, Iw, z)

    def _mass(self, Jv: np.ndarray, Iw: np.ndarray, z: np.ndarray) -> np.ndarray:
        n = self.n_q
        M = np.einsum("b,bai,baj->ij", self._m, Jv, Jv)
        for b in range(n):
            zb = z[: b + 1]
            M[: b + 1, : b + 1] += zb @ Iw[b] @ zb.T
        return M

    def dM(self, q: np.ndarray) -> np.ndarray:
        """dM/dq_k for every k, shape (n_q, n_q, n_q) with [k] = dM/dq_k (exact)."""
        Jv, Iw, z, _ = self._bodies(np.asarray(q, dtype=float))
        n = self.n_q
        out = np.zeros((n, n, n))
        for b in range(n):
            nb = b + 1
            jv, zb, iw = Jv[b, :, :nb], z[:nb], Iw[b]
            for k in range(nb):
                # dJv[:, i]/dq_k = z_k x Jv[:, i] (i >= k), z_i x Jv[:, k] (i < k)
                djv = np.empty((3, nb))
                djv[:, k:] = np.cross(z[k], jv[:, k:].T).T
                djv[:, :k] = np.cross(zb[:k], jv[:, k]).T
                d = self._m[b] * (djv.T @ jv)
                dz = np.zeros((nb, 3))             # d z_i / d q_k = z_k x z_i (i > k)
                dz[k + 1:] = np.cross(z[k], zb[k + 1:])
                skew = _skew(z[k])
                diw = skew @ iw - iw @ skew         # d Iw / d q_k
                rot_part = dz @ iw @ zb.T
                blk = d + d.T + rot_part + rot_part.T + zb @ diw @ zb.T
                out[k, :nb, :nb] += blk
        return out

    def C(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis matrix in Christoffel form (n_q, n_q): Mdot - 2C is skew-symmetric."""
        D = self.dM(q)
        qd = np.asarray(qd, dtype=float)
        # C_ij = 1/2 sum_k (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k
        return 0.5 * (np.einsum("kij,k->ij", D, qd) + np.einsum("jik,k->ij", D, qd)
                      - np.einsum("ijk,k->ij", D, qd))

    def _gravity_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Jv, _, _, _ = self._bodies(q)
        return -np.einsum("b,a,bai->i", self._m, self._g, Jv), Jv

    def g(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque dV/dq (n_q,), plus J0's preloaded spring-damper's static part."""
        q = np.asarray(q, dtype=float)
        out = self._gravity_and_jacobians(q)[0]
        if self._j0 is not None:
            out[self._j0] += self._j0_k * q[self._j0] - self.j0_preload_nm
        return out

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravity potential (without J0's spring), J; g is its gradient."""
        R, o, _ = kinematics(self.chain, np.asarray(q, dtype=float))
        p = o + np.einsum("bij,bj->bi", R, self._c)
        return float(-np.einsum("b,a,ba->", self._m, self._g, p))

    # -- friction, Eq. (14) -------------------------------------------------------------------
    def Y(self, qd: np.ndarray) -> np.ndarray:
        """Friction regressor (n, 3n) on the active joints' velocities: tau_f = Y psi."""
        v = np.asarray(qd, dtype=float)
        Y = np.zeros((self.n, 3 * self.n))
        for i in range(self.n):
            Y[i, 3 * i: 3 * i + 3] = -np.array([np.tanh(v[i] / self.v_s), v[i],
                                                v[i] * abs(v[i])])
        return Y

    def friction(self, qd: np.ndarray, psi: np.ndarray | None = None) -> np.ndarray:
        """tau_f = Y(qd) psi on the active joints (the plant's truth with psi = self.psi)."""
        v = np.asarray(qd, dtype=float)
        a, b, c = (self.psi if psi is None else np.asarray(psi)).reshape(self.n, 3).T
        return -(a * np.tanh(v / self.v_s) + b * v + c * v * np.abs(v))

    # -- the whole arm (for oracles and tests) ------------------------------------------------
    def active(self, x: np.ndarray) -> np.ndarray:
        """The active joints' entries of a coordinate vector."""
        return np.asarray(x)[self.active_index]

    def rhs(self, t: float, x: np.ndarray, u: np.ndarray, tau_e: np.ndarray,
            friction: bool = True, spring_damping: float | np.ndarray = 0.0) -> np.ndarray:
        """d/dt of x = (q, qd, theta, thetad) under Eq. (1)-(2), inputs held (no stops, no
        saturation); ``spring_damping`` adds d_s (thetad - qd) to the SEA torque."""
        nq, n = self.n_q, self.n
        q, qd = x[:nq], x[nq: 2 * nq]
        th, thd = x[2 * nq: 2 * nq + n], x[2 * nq + n:]
        ia = self.active_index
        tau_o = self.K * (th - q[ia]) + spring_damping * (thd - qd[ia])
        M, C, g = self.terms(q, qd)
        rhs = -C @ qd - g
        if self._j0 is not None:
            rhs[self._j0] -= self._j0_d * qd[self._j0]
        rhs[ia] += tau_o + tau_e + (self.friction(qd[ia]) if friction else 0.0)
        qdd = np.linalg.solve(M, rhs)
        thdd = (u - tau_o) / self.B
        return np.concatenate([qd, qdd, thd, thdd])


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
