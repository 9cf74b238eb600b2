"""Paper B's interaction-torque estimate tau_e_hat without a force sensor: a generalized-momentum
observer (PAPER_B.md Sec. 4.6; one of the nonlinear disturbance observers of paper B's
ref. [23], Mohammadi, Marquez & Tavakoli 2017).

With the momentum p = M(q) qd, Eq. (1) and Mdot = C + C^T give
``pdot = tau_o + tau_e + tau_f + C^T qd - g``. The observer

    r = K_O [ p - p(0) - integral(tau_o + tau_f_hat + C^T qd - g + r) dt ],   tau_e_hat = r

therefore obeys ``rdot = K_O (tau_e + tau_f - tau_f_hat - r)``: each joint's estimate is the
interaction torque (plus what the friction estimate misses) through a first-order lag of
bandwidth K_O (default 30 rad/s, PAPER_B.md Sec. 4.6; 63 % of a step after 1/K_O = 33 ms). It
uses the measured SEA torque tau_o = K (theta - q), the joint state and the known model
(controllers/_sea_arm.py), nothing else.

Discretization at the block period T (250 Hz by default). Per step k the known part of pdot
is integrated by the trapezoidal rule and the lag is discretized exactly for an input held
over the step::

    d_k = (p_k - p_{k-1}) / T - (f_k + f_{k-1}) / 2,   f = tau_o + tau_f_hat + C^T qd - g
    r_k = a r_{k-1} + (1 - a) d_k,                     a = exp(-K_O T)

d_k is the mean over the step of tau_e + tau_f - tau_f_hat (up to the trapezoid's error), so
the estimate is the continuous observer's value at t_k for that input. Forward Euler on the
printed integral form (r_k = (1 - K_O T) r_{k-1} + K_O T d_k) would, at K_O T = 0.12, put the
63 % point of a step 6 % early (7.8 samples instead of 8.3); the exact form keeps it within
2 % on the arm (tests/controllers/sea_arm/test_observer.py). r_0 = 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import ValidationInfo, field_validator

from cosim.block import Block, Input, Output, tunable

from ._sea_arm import (
    SeaArmBlockParams,
    check_diagonal,
    check_finite,
    load_sea_model,
    per_joint,
)


class InteractionObserver(Block):
    """tau_e_hat from tau_o, q, qd and the known model (generalized-momentum observer)."""

    period_s = 0.004
    feedthrough = True          # tau_e_hat of step k uses this step's q, qd, tau_o

    class Params(SeaArmBlockParams):
        #: observer bandwidth K_O, rad/s: a scalar or one per joint (PAPER_B.md Sec. 4.6: 30)
        K_O: float | list[float] = tunable(30.0)

        @field_validator("K_O")
        @classmethod
        def _gain(cls, v: Any, info: ValidationInfo) -> Any:
            return check_diagonal(v, info, "K_O")

    @classmethod
    def ports(cls, p: Params) -> list:
        n = p.n_joints
        return [Input("q", n, "rad", description="joint angles"),
                Input("qd", n, "rad/s", description="joint velocities"),
                Input("tau_o", n, "N.m", description="measured SEA torque K (theta - q)"),
                Input("tau_f_hat", n, "N.m", description="friction estimate Y psi_hat"),
                Output("tau_e_hat", n, "N.m", description="interaction torque estimate r")]

    def setup(self) -> None:
        p = self.p
        self.n = n = p.n_joints
        self.model = load_sea_model(p.model, p.model_params, p.arm, n, type(self).__name__)
        self.q, self.qd = self.inputs["q"], self.inputs["qd"]
        self.tau_o, self.tau_f_hat = self.inputs["tau_o"], self.inputs["tau_f_hat"]
        self.tau_e_hat = self.outputs["tau_e_hat"]
        self.retune()
        self.reset()

    def retune(self) -> None:
        self.K_O = per_joint(self.p.K_O, self.n, "K_O")
        self.a = np.exp(-self.K_O * self.period_s)

    def reset(self) -> None:
        super().reset()
        self._started = False
        self._p_prev = np.zeros(self.n)
        self._f_prev = np.zeros(self.n)
        self.r = np.zeros(self.n)
        self.tau_e_hat.v[:] = 0.0

    def step(self, t: float) -> None:
        q, qd = self.q.v, self.qd.v
        M, C, g = self.model.terms(q, qd)
        p = M @ qd                                              # generalized momentum
        f = self.tau_o.v + self.tau_f_hat.v + C.T @ qd - g      # known part of pdot
        if self._started:
            d = (p - self._p_prev) / self.period_s - 0.5 * (f + self._f_prev)
            self.r = self.a * self.r + (1.0 - self.a) * d       # exact lag, see docstring
            check_finite(self, t, self.r, "tau_e_hat")
        self._started = True
        self._p_prev, self._f_prev = p, f
        self.tau_e_hat.v[:] = self.r
