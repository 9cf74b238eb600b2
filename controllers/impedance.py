"""Paper B's variable-impedance controller of the SEA arm, Eq. (16)-(19).

Target behaviour, Eq. (16): ``C_d (qd - qd_d) + K_d (q - q_d) = tau_e / w(s)``, an impedance
that stiffens (w up to 15) when the safety grader's anomaly score s rises, with

    w(s) = lambda1 tanh(-s / m + h) + lambda2                                   Eq. (17)

(:func:`weight`; lambda1 < 0 makes w rise with s, PAPER_B.md Sec. 1 (17)). The impedance is
enforced through the error ``z = qd - qd_r`` with the reference velocity

    qd_r  = qd_d - C_d^-1 K_d (q - q_d) + C_d^-1 tau_e_hat / w                   Eq. (18)
    qdd_r = qdd_d - C_d^-1 K_d (qd - qd_d) + C_d^-1 d/dt(tau_e_hat / w)          (18), dot

(z = 0 is exactly Eq. (16) with tau_e_hat). The derivative d/dt(tau_e_hat / w), which paper B
does not discuss, comes from a backward difference low-passed at ``derivative_cutoff_hz``
(``qdd_r_term: filtered``), or is left out (``dropped``). The control law is

    u = -K_v (thetad - qd) - tau_f_hat - tau_e_hat - K_z z
        + (M(q) + B) qdd_r + C(q, qd) qd_r + g(q)                                Eq. (19)

with the first term's sign corrected (PAPER_B.md Sec. 1 (19): the printed -K_v (qd - thetad) is
positive feedback of the rotor velocity; ``K_v_form: printed`` keeps it, for the record). Adding
Eq. (1) and (2) with thetadd ~ qdd gives (M + B) zdot + (C + K_z) z = (tau_e - tau_e_hat) +
(tau_f - tau_f_hat): z -> 0 (F6). u is saturated to the actuator limits (the known model's
u_max, or ``u_max_nm``). M, C, g, B come from the known model (controllers/_sea_arm.py).

Friction identification (paper B, Step 2) uses this controller with q_d = q_f, no wearer and
C_d^-1 K_d = alpha I, so that z is the bracket of Eq. (15) (controllers/friction.py).

Default gains (``K_v``, ``K_z``, ``derivative_cutoff_hz``) and how they were chosen
--------------------------------------------------------------------------------------
Paper B gives C_d = 30 I, K_d = 50 I and the w parameters (Step 3), not K_v or K_z.

* ``K_v = 22 N.m.s/rad``: damping ratio 0.7 of the rotor on its spring, 2 * 0.7 * sqrt(K B)
  with K = 1000 N.m/rad and B = 0.25 kg.m2 (PAPER_B.md Sec. 3).
* ``K_z = 15 N.m.s/rad`` on every joint: z decays within a second ((M + B) zdot = -K_z z:
  K_z / (M + B) = 17 to 44 /s over the arm's poses) and, with C_d^-1 K_d = 10 /s, the
  uncompensated friction error F / (alpha K_z) stays at a few 0.01 rad. No gain can cancel a
  negative friction slope behind the spring (Table II's J4 below 0.57 rad/s): the linearized
  loop has poles at Re > +20 /s for every K_v, K_z tried, with compensation or without.
* ``derivative_cutoff_hz = 10``: the filtered d/dt(tau_e_hat / w) must stay below the SEA mode
  (63-160 rad/s) and above the observer's 30 rad/s.

The check (tests/controllers/sea_arm/test_impedance_stability.py, with python-control on the
linearized one-joint loop of controllers/impedance_linear.py: spring K, rotor B, link inertia
from each joint's smallest to largest M_jj over its range, the observer, w at both ends of
[6, 15] and a wearer holding with 0 or 200 N.m/rad): every pole of the continuous loop is in
the open left half plane; the slowest is the impedance's own (-K_d / C_d = -1.67 /s without a
wearer, -1.2 to -2.1 /s against one), all others have Re < -15 /s (< -4 /s with the 1 Hz
washout), and the loop sampled at 250 Hz (ZOH, as the master runs it) has spectral radius
below 0.996. The printed K_v sign puts poles in the right half plane.

The K_v washout (``K_v_washout_hz``, default off: Eq. (19) as printed)
---------------------------------------------------------------------
The singular-perturbation argument neglects the spring: exactly, (M + B) zdot + (C + K_z) z =
... - K_v (thetad - qd) - B (thetadd - qdd), and thetad - qd = tau_o' / K follows the motion.
Along the reach to the mouth that leaves |z| up to 0.011 rad/s (F6 holds when the reference is
still: |z| < 2e-4 rad/s after 2 s), and the friction adaptation of Eq. (15) fits this torque
into psi_hat. A first-order high-pass on thetad - qd in the K_v term keeps the damping of the
SEA mode (63-160 rad/s) and drops the slow part: 1 Hz halves |z| along the reach and lowers
the bias of psi_hat (tests/controllers/sea_arm/test_impedance_closed_loop.py,
scenarios/paper_b/fig6_friction_id.yaml).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import ValidationInfo, field_validator, model_validator

from cosim.block import Block, Input, Output, tunable

from ._sea_arm import (
    SeaArmBlockParams,
    check_diagonal,
    check_finite,
    load_sea_model,
    per_joint,
)

Diagonal = float | list[float]

#: the impedance weighting of paper B's experiments (Step 3) and of its Fig. 5
W_EXPERIMENT = {"lambda1": -4.5, "lambda2": 10.5, "m": 0.1, "h": 36.0}
W_FIG5 = {"lambda1": -4.5, "lambda2": 5.5, "m": 0.4, "h": 10.0}


def weight(s: float | np.ndarray, lambda1: float, lambda2: float, m: float,
           h: float) -> float | np.ndarray:
    """w(s) of Eq. (17): lambda1 tanh(-s / m + h) + lambda2 (dimensionless).

    Its range is (lambda2 - |lambda1|, lambda2 + |lambda1|), the midpoint lambda2 at s = m h.
    """
    return lambda1 * np.tanh(-s / m + h) + lambda2


def weight_range(lambda1: float, lambda2: float) -> tuple[float, float]:
    """The infimum and supremum of w(s) over all s (Eq. (17))."""
    return lambda2 - abs(lambda1), lambda2 + abs(lambda1)


class VariableImpedanceController(Block):
    """Eq. (16)-(19): u of the SEA motors from the joint and rotor state, the reference, the
    anomaly score s and the friction and interaction estimates."""

    period_s = 0.004
    feedthrough = True

    class Params(SeaArmBlockParams):
        #: impedance of Eq. (16), N.m.s/rad and N.m/rad (paper B, Step 3: 30 I, 50 I)
        C_d: Diagonal = tunable(30.0)
        K_d: Diagonal = tunable(50.0)
        #: rotor damping of Eq. (19), N.m.s/rad (see the module docstring for the choice)
        K_v: Diagonal = tunable(22.0)
        #: gain on z of Eq. (19), N.m.s/rad (see the module docstring)
        K_z: Diagonal = tunable(15.0)
        #: w(s) of Eq. (17) (paper B, Step 3): w in [6, 15], 10.5 at s = 3.6
        lambda1: float = tunable(W_EXPERIMENT["lambda1"])
        lambda2: float = tunable(W_EXPERIMENT["lambda2"])
        m: float = tunable(W_EXPERIMENT["m"])
        h: float = tunable(W_EXPERIMENT["h"])
        #: the C_d^-1 d/dt(tau_e_hat / w) part of qdd_r: filtered backward difference or none
        qdd_r_term: Literal["filtered", "dropped"] = "filtered"
        derivative_cutoff_hz: float = 10.0
        #: sign of the K_v term: "corrected" -K_v (thetad - qd), or paper B's printed one
        K_v_form: Literal["corrected", "printed"] = "corrected"
        #: corner of a first-order washout (high-pass) on thetad - qd in the K_v term, Hz;
        #: None: the plain term of Eq. (19) (see the module docstring)
        K_v_washout_hz: float | None = None
        #: saturate u to +-u_max (the known model's actuator limits unless u_max_nm is given)
        saturate: bool = tunable(True)
        u_max_nm: Diagonal | None = tunable(None)

        @field_validator("C_d", "K_d", "K_v", "K_z", "u_max_nm")
        @classmethod
        def _gains(cls, v: Any, info: ValidationInfo) -> Any:
            return v if v is None else check_diagonal(v, info, info.field_name)

        @field_validator("m", "derivative_cutoff_hz", "K_v_washout_hz")
        @classmethod
        def _positive(cls, v: float | None, info: ValidationInfo) -> float | None:
            if v is not None and not v > 0.0:
                raise ValueError(f"{info.field_name}: must be > 0, found {v}")
            return v

        @model_validator(mode="after")
        def _w_positive(self) -> VariableImpedanceController.Params:
            lo, _ = weight_range(self.lambda1, self.lambda2)
            if not lo > 0.0:
                raise ValueError(
                    f"lambda1 = {self.lambda1}, lambda2 = {self.lambda2}: w(s) of Eq. (17) "
                    f"reaches lambda2 - |lambda1| = {lo:g} <= 0, so the impedance C_d/w would "
                    "be infinite or negative for some s; need lambda2 > |lambda1|")
            return self

    # -- declaration and setup ---------------------------------------------------------------
    @classmethod
    def ports(cls, p: Params) -> list:
        n = p.n_joints
        w0 = weight(0.0, p.lambda1, p.lambda2, p.m, p.h)
        return [
            Input("q", n, "rad", description="joint angles"),
            Input("qd", n, "rad/s", description="joint velocities"),
            Input("theta", n, "rad", description="motor angles (joint side)"),
            Input("thetad", n, "rad/s", description="motor velocities"),
            Input("q_d", n, "rad", description="reference q_d"),
            Input("qd_d", n, "rad/s", description="reference velocity"),
            Input("qdd_d", n, "rad/s2", description="reference acceleration"),
            Input("s", 1, None, description="anomaly score of the safety grader"),
            Input("tau_f_hat", n, "N.m", description="friction estimate"),
            Input("tau_e_hat", n, "N.m", description="interaction estimate"),
            Output("u", n, "N.m", description="motor torques, Eq. (19), saturated"),
            Output("w", 1, None, start=w0, description="impedance weight w(s), Eq. (17)"),
            Output("z", n, "rad/s", description="qd - qd_r, Eq. (18)"),
            Output("qd_r", n, "rad/s", description="reference velocity, Eq. (18)"),
            Output("impedance_error", n, "N.m",
                   description="C_d (qd - qd_d) + K_d (q - q_d) - tau_e_hat/w (= C_d z; "
                   "zero when Eq. (16) holds)"),
            Output("saturated", 1, None, description="number of joints whose u hit the limit"),
            Output("abs_error", 1, "rad", description="mean over the joints of |q - q_d| "
                   "(its time mean is paper B's mean tracking error, Fig. 7)"),
        ]

    def setup(self) -> None:
        p = self.p
        self.n = n = p.n_joints
        self.model = load_sea_model(p.model, p.model_params, p.arm, n, type(self).__name__)
        self.B = np.diag(np.asarray(self.model.B, dtype=float))
        i, o = self.inputs, self.outputs
        self.q, self.qd, self.theta, self.thetad = i["q"], i["qd"], i["theta"], i["thetad"]
        self.q_d, self.qd_d, self.qdd_d, self.s = i["q_d"], i["qd_d"], i["qdd_d"], i["s"]
        self.tau_f_hat, self.tau_e_hat = i["tau_f_hat"], i["tau_e_hat"]
        self.u, self.w_out, self.z_out = o["u"], o["w"], o["z"]
        self.qd_r_out, self.imp_out = o["qd_r"], o["impedance_error"]
        self.sat_out, self.abs_err_out = o["saturated"], o["abs_error"]
        self.retune()
        self.reset()

    def retune(self) -> None:
        p, n = self.p, self.n
        self.C_d = per_joint(p.C_d, n, "C_d")
        self.K_d = per_joint(p.K_d, n, "K_d")
        self.K_v = per_joint(p.K_v, n, "K_v")
        self.K_z = per_joint(p.K_z, n, "K_z")
        self.lam = self.K_d / self.C_d                     # C_d^-1 K_d of Eq. (18)
        self.inv_C_d = 1.0 / self.C_d
        lim = self.model.u_max if p.u_max_nm is None else p.u_max_nm
        self.u_max = per_joint(lim, n, "u_max_nm")
        self.k_v_sign = 1.0 if p.K_v_form == "corrected" else -1.0
        # first-order low-pass of the backward difference: y_k = b y_{k-1} + (1 - b) x_k
        self.b = float(np.exp(-2.0 * np.pi * p.derivative_cutoff_hz * self.period_s))
        self.use_derivative = p.qdd_r_term == "filtered"
        hz = p.K_v_washout_hz
        self.c_wash = None if hz is None else float(np.exp(-2.0 * np.pi * hz * self.period_s))

    def reset(self) -> None:
        super().reset()
        self._x_prev: np.ndarray | None = None     # tau_e_hat / w of the previous step
        self.dx = np.zeros(self.n)                 # filtered d/dt(tau_e_hat / w)
        self._slow_dd: np.ndarray | None = None    # low-passed thetad - qd (washout)
        self.u.v[:] = 0.0

    # -- step --------------------------------------------------------------------------------
    def step(self, t: float) -> None:
        p = self.p
        q, qd = self.q.v, self.qd.v
        w = weight(self.s.v[0], p.lambda1, p.lambda2, p.m, p.h)          # Eq. (17)
        x = self.tau_e_hat.v / w
        e, ed = q - self.q_d.v, qd - self.qd_d.v
        qd_r = self.qd_d.v - self.lam * e + self.inv_C_d * x              # Eq. (18)
        z = qd - qd_r
        qdd_r = self.qdd_d.v - self.lam * ed                              # Eq. (18), dot
        if self.use_derivative:
            if self._x_prev is not None:
                diff = (x - self._x_prev) / self.period_s
                self.dx = self.b * self.dx + (1.0 - self.b) * diff
            self._x_prev = x
            qdd_r = qdd_r + self.inv_C_d * self.dx
        M, C, g = self.model.terms(q, qd)
        dd = self.thetad.v - qd
        if self.c_wash is not None:                # washout: the K_v term damps the SEA mode
            if self._slow_dd is None:              # and leaves the slow deflection rate alone
                self._slow_dd = dd.copy()
            self._slow_dd = self.c_wash * self._slow_dd + (1.0 - self.c_wash) * dd
            dd = dd - self._slow_dd
        u = (-self.k_v_sign * self.K_v * dd - self.tau_f_hat.v
             - self.tau_e_hat.v - self.K_z * z + (M + self.B) @ qdd_r + C @ qd_r + g)  # (19)
        check_finite(self, t, u, "u")
        if p.saturate:
            sat = np.abs(u) > self.u_max
            np.clip(u, -self.u_max, self.u_max, out=u)
            self.sat_out.v[0] = float(np.count_nonzero(sat))
        self.u.v[:] = u
        self.w_out.v[0] = w
        self.z_out.v[:] = z
        self.qd_r_out.v[:] = qd_r
        self.imp_out.v[:] = self.C_d * z
        self.abs_err_out.v[0] = np.abs(e).mean()
