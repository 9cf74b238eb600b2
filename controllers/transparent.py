"""Paper B's transparent mode (Step 1, "transparent mode" of the healthy subjects' recordings):
the exoskeleton carries what it adds to the arm and lets the wearer move freely.

Through each series-elastic actuator the robot applies a compensation torque on the link,

    tau_c = g_c(q) - Y(qd) psi_hat           (gravity of Eq. (1), friction of Eq. (14))

where g_c is the gravity the robot takes on (``gravity``: "arm" = the worn arm and the
exoskeleton, "exo" = the exoskeleton's links only, "none") and Y psi_hat the cable friction
(tau_f = Y psi opposes motion; subtracting it pushes along the motion). The SEA's output torque
tau_o = K (theta - q) follows tau_c by a torque loop on the motor (Eq. (2)):

    u = tau_c + k_tau (tau_c - tau_o) - K_v (thetad - qd)

which, for a still link, gives B thetadd + K_v thetad + (1 + k_tau) K theta = ..., a torque
source of bandwidth sqrt((1 + k_tau) K / B) (about 110 rad/s at the defaults) with damping
ratio K_v / (2 sqrt((1 + k_tau) K B)) (0.4). u is saturated to the actuator limits.

Default ``gravity: arm``: the wearer model (the ``human`` FMU) has no gravity compensation of
its own, so with "exo" it would sag by g/stiffness; a lab whose wearer carries their own arm
sets "exo", which is what PAPER_B.md Sec. 4.2 reads for the paper's recordings.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import field_validator

from cosim.block import Block, BlockParams, Input, Output, tunable
from plant.sea_arm.model import SeaArmModel
from plant.sea_arm.params import SeaArmParams

_HUMAN_MASSES = ("upper_arm_mass_kg", "upper_arm_inertia_sag_kgm2",
                 "upper_arm_inertia_trans_kgm2", "upper_arm_inertia_long_kgm2",
                 "forearm_mass_kg", "forearm_inertia_sag_kgm2", "forearm_inertia_trans_kgm2",
                 "forearm_inertia_long_kgm2")


class TransparentController(Block):
    """Compensation of gravity and cable friction through the SEAs (see the module)."""

    class Params(BlockParams):
        #: the arm the controller knows: SeaArmParams fields (active_joints sizes the ports)
        model_params: dict[str, Any] = {}
        gravity: Literal["arm", "exo", "none"] = "arm"
        #: friction parameters psi_hat (3 per joint: a, b, c of Eq. (14)); None: the model's
        #: own (Table II); [] or friction: false: no friction compensation
        psi: list[float] | None = None
        friction: bool = tunable(True)
        #: torque-loop gain (dimensionless) and motor damping K_v (N.m.s/rad)
        k_tau: float = tunable(2.0)
        K_v: float = tunable(22.0)
        backend: str = "auto"

        @field_validator("k_tau", "K_v")
        @classmethod
        def _non_negative(cls, v: float) -> float:
            if v < 0:
                raise ValueError(f"must be >= 0, found {v}")
            return v

        @field_validator("model_params")
        @classmethod
        def _arm(cls, v: dict[str, Any]) -> dict[str, Any]:
            SeaArmParams.from_mapping(v, where="model_params")
            return v

    @classmethod
    def ports(cls, p: Params) -> list:
        n = SeaArmParams.from_mapping(p.model_params).n
        return [Input("q", n, "rad"), Input("qd", n, "rad/s"), Input("theta", n, "rad"),
                Input("thetad", n, "rad/s"),
                Output("u", n, "N.m", description="motor torques (saturated)"),
                Output("tau_c", n, "N.m", description="compensation torque tau_o follows")]

    @classmethod
    def check(cls, p: Params, period_s: float) -> None:
        n = SeaArmParams.from_mapping(p.model_params).n
        if p.psi is not None and len(p.psi) not in (0, 3 * n):
            raise ValueError(f"psi: expected 3 values per active joint ({3 * n}), found "
                             f"{len(p.psi)}")

    def setup(self) -> None:
        arm = SeaArmParams.from_mapping(self.p.model_params)
        self.model = SeaArmModel(arm, backend=self.p.backend)
        if self.p.gravity == "exo":
            self._gravity = SeaArmModel(arm.replace(**{k: 0.0 for k in _HUMAN_MASSES}),
                                        backend=self.p.backend)
        else:
            self._gravity = self.model if self.p.gravity == "arm" else None
        psi = self.model.psi if self.p.psi is None else np.asarray(self.p.psi, dtype=float)
        self._psi = psi if psi.size else None
        self._ia = self.model.active_index
        self._q_full = np.zeros(self.model.n_q)
        self.q, self.qd = self.inputs["q"], self.inputs["qd"]
        self.theta, self.thetad = self.inputs["theta"], self.inputs["thetad"]
        self.u, self.tau_c = self.outputs["u"], self.outputs["tau_c"]

    def step(self, t: float) -> None:
        p, m = self.p, self.model
        q, qd = self.q.v, self.qd.v
        tau_c = np.zeros(m.n)
        if self._gravity is not None:
            self._q_full[self._ia] = q
            tau_c += self._gravity.terms(self._q_full)[2][self._ia]
        if p.friction and self._psi is not None:
            tau_c -= m.Y(qd) @ self._psi
        tau_o = m.K * (self.theta.v - q)
        u = tau_c + p.k_tau * (tau_c - tau_o) - p.K_v * (self.thetad.v - qd)
        self.tau_c.v[:] = tau_c
        self.u.v[:] = np.clip(u, -m.u_max, m.u_max)
