"""The mass-spring-damper stepped exactly over each communication step with the force held
(zero-order hold): x(t + h) from the matrix exponential of [[0, 1], [-k/m, -c/m]]."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .params import MassSpringParams


@dataclass(frozen=True)
class Settings:
    #: the applied force is f = gain * u (a setting only to show settings reach the stepper)
    input_gain: float = 1.0
    clip_force: bool = True


class MassSpringStepper:
    def __init__(self, params: MassSpringParams, x0: Sequence[float], v0: Sequence[float],
                 settings: Settings):
        self.p, self.s = params, settings
        self.n = params.n_masses
        self.x = np.array(x0, dtype=float)
        self.v = np.array(v0, dtype=float)
        self.f = np.zeros(self.n)
        self._t0, self._t = 0.0, 0.0
        self._h = None
        self._phi = self._gam = None

    @classmethod
    def from_fmu(cls, params: MassSpringParams, settings: Settings,
                 start: Mapping[str, Sequence[float]]) -> MassSpringStepper:
        return cls(params, start["x0"], start["v0"], settings)

    @staticmethod
    def preview_outputs(params: MassSpringParams, start: Mapping[str, Sequence[float]]
                        ) -> list[float]:
        x, v = list(start["x0"]), list(start["v0"])
        return [*x, *v, *(-params.stiffness_n_per_m * np.array(x)).tolist()]

    @property
    def time(self) -> float:
        return self._t

    def set_inputs(self, u: Sequence[float]) -> None:
        f = self.s.input_gain * np.array(u, dtype=float)
        if self.s.clip_force:
            f = np.clip(f, -self.p.force_limit_n, self.p.force_limit_n)
        self.f = f

    def _matrices(self, h: float) -> None:
        p = self.p
        a = np.array([[0.0, 1.0], [-p.stiffness_n_per_m / p.mass_kg,
                                   -p.damping_ns_per_m / p.mass_kg]])
        big = np.zeros((3, 3))
        big[:2, :2], big[1, 2] = a * h, h / p.mass_kg
        e = expm(big)                       # [[Phi, Gamma], [0, 1]] for a held force
        self._h, self._phi, self._gam = h, e[:2, :2], e[:2, 2]

    def advance_to(self, t_end: float) -> None:
        h = t_end - self._t
        if not h > 0 or not math.isfinite(h):
            raise ValueError(f"mass-spring: cannot advance from {self._t} s to {t_end} s")
        if h != self._h:
            self._matrices(h)
        state = self._phi @ np.vstack([self.x, self.v]) + np.outer(self._gam, self.f)
        self.x, self.v = state[0], state[1]
        self._t = t_end

    def outputs(self) -> list[float]:
        return [*self.x.tolist(), *self.v.tolist(),
                *(-self.p.stiffness_n_per_m * self.x).tolist()]

    def close(self) -> None:
        self._phi = None
