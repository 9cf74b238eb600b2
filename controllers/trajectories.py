"""Reference trajectories for paper B's control experiments (blocks with outputs q, qd, qdd).

:class:`ExcitationTrajectory`
-----------------------------
The persistently exciting q_f of the friction identification (Step 2, Eq. (15): "q_f is a
time-varying trajectory which is set to be persistently excited [18]"; "q_f is not related to
the rehabilitation but is used to approximate the disturbance"). Per joint i, a sum of sines
around an offset, faded in by a smoothstep envelope e(t) over ``ramp_s`` so the arm starts at
rest at the offset::

    q_f,i(t) = offset_i + e(t) sum_k A_ik sin(2 pi f_ik t + phi_ik)

with qd_f and qdd_f its exact derivatives (product rule through e). The outputs are exact at
every block step (t = k h, not integrated).

Why sines, and these defaults (see tests/controllers/sea_arm/ and PAPER_B.md Sec. 4.5): the
information matrix E[Y^T Y] of the friction regressor (sgn qd, qd, qd |qd|) is ill-conditioned
on any velocity distribution (its smallest eigenvalue is about 1/400 of the largest), and it
grows with the largest speed visited; the defaults reach 1.2-1.7 rad/s on every joint inside
the range of motion (J1 0..110 deg, J2 3..112 deg, J4 20..117 deg) with one reversal every
2.3 s, and a second, faster component so the speeds in between are visited too.

:class:`ReachTrajectory`
------------------------
The rehabilitation task as a plan q_d: the minimum-jerk reach to the mouth and back of
PAPER_B.md Sec. 4.2 (planners.demos.min_jerk_reach), with the timing parameters of the human
FMU's reach intention (``reach_rest``, ``reach_peak``, ``reach_duration_s``, ``reach_pause_s``,
``reach_repeats``, ``reach_start_s``), so that the robot's plan and a healthy wearer's intention
coincide (the ProMP mean of healthy reaches, without fitting one).
"""

from __future__ import annotations

import numpy as np
from pydantic import ValidationInfo, field_validator, model_validator

from cosim.block import Block, Output
from planners.demos import min_jerk_reach

from ._sea_arm import JointsParams

_DEG = np.pi / 180.0


class ExcitationTrajectory(Block):
    """q_f, qd_f, qdd_f: sums of sines per joint, faded in over ``ramp_s``."""

    period_s = 0.004
    feedthrough = False

    class Params(JointsParams):
        #: centre of each joint's motion, rad
        offset_rad: list[float] = [0.95, 1.0, 1.2]
        #: amplitudes A_ik (rad) and frequencies f_ik (Hz), one row per joint
        amplitude_rad: list[list[float]] = [[0.85, 0.1], [0.85, 0.1], [0.75, 0.1]]
        frequency_hz: list[list[float]] = [[0.2, 0.53], [0.21, 0.57], [0.22, 0.61]]
        #: phases phi_ik (rad); None: zeros
        phase_rad: list[list[float]] | None = None
        #: fade-in time of the envelope, s (0: none)
        ramp_s: float = 2.0

        @field_validator("ramp_s")
        @classmethod
        def _ramp(cls, v: float, info: ValidationInfo) -> float:
            if not v >= 0.0:
                raise ValueError(f"{info.field_name}: must be >= 0 s, found {v}")
            return v

        @model_validator(mode="after")
        def _shapes(self) -> ExcitationTrajectory.Params:
            n = self.n_joints
            if len(self.offset_rad) != n:
                raise ValueError(f"offset_rad: expected {n} values (n_joints), found "
                                 f"{len(self.offset_rad)}")
            rows = {"amplitude_rad": self.amplitude_rad, "frequency_hz": self.frequency_hz}
            if self.phase_rad is not None:
                rows["phase_rad"] = self.phase_rad
            shape = np.shape(self.amplitude_rad)
            for name, v in rows.items():
                if len(v) != n or len({len(r) for r in v}) != 1 or np.shape(v) != shape:
                    raise ValueError(f"{name}: expected {n} rows of equal length like "
                                     f"amplitude_rad {list(shape)}, found {v}")
            if not np.all(np.asarray(self.frequency_hz) > 0.0):
                raise ValueError(f"frequency_hz: every value must be > 0 Hz, found "
                                 f"{self.frequency_hz}")
            return self

    @classmethod
    def ports(cls, p: Params) -> list:
        n = p.n_joints
        return [Output("q_f", n, "rad", start=p.offset_rad, description="q_f of Eq. (15)"),
                Output("qd_f", n, "rad/s", description="rate of q_f"),
                Output("qdd_f", n, "rad/s2", description="acceleration of q_f")]

    def setup(self) -> None:
        p = self.p
        self.offset = np.asarray(p.offset_rad, dtype=float)
        self.A = np.asarray(p.amplitude_rad, dtype=float)
        self.w = 2.0 * np.pi * np.asarray(p.frequency_hz, dtype=float)
        self.phi = np.zeros_like(self.A) if p.phase_rad is None else np.asarray(p.phase_rad)
        self.q_f, self.qd_f, self.qdd_f = (self.outputs[k] for k in ("q_f", "qd_f", "qdd_f"))

    def envelope(self, t: float) -> tuple[float, float, float]:
        """Smoothstep e = 3 x^2 - 2 x^3, x = t / ramp_s (1 after the ramp), and e', e''."""
        T = self.p.ramp_s
        if T == 0.0 or t >= T:
            return 1.0, 0.0, 0.0
        x = max(t, 0.0) / T
        return 3 * x * x - 2 * x ** 3, (6 * x - 6 * x * x) / T, (6 - 12 * x) / (T * T)

    def step(self, t: float) -> None:
        arg = self.w * t + self.phi
        s, c = np.sin(arg), np.cos(arg)
        y = (self.A * s).sum(1)
        yd = (self.A * self.w * c).sum(1)
        ydd = -(self.A * self.w ** 2 * s).sum(1)
        e, ed, edd = self.envelope(t)
        self.q_f.v[:] = self.offset + e * y
        self.qd_f.v[:] = ed * y + e * yd
        self.qdd_f.v[:] = edd * y + 2.0 * ed * yd + e * ydd


class ReachTrajectory(Block):
    """q_d, qd_d, qdd_d: repeated minimum-jerk reaches from ``rest_rad`` to ``peak_rad`` and
    back (out in T/2, back in T/2), ``pause_s`` at rest in between, from ``start_s``."""

    period_s = 0.004
    feedthrough = False

    class Params(JointsParams):
        rest_rad: list[float] = [0.0, 0.0, 0.0]
        #: paper B's reach to the mouth (PAPER_B.md Sec. 4.2): J1 25, J2 50, J4 100 deg
        peak_rad: list[float] = [25 * _DEG, 50 * _DEG, 100 * _DEG]
        duration_s: float = 6.0
        pause_s: float = 0.0
        #: number of reaches (0: forever); at rest after the last
        repeats: int = 0
        start_s: float = 0.0

        @model_validator(mode="after")
        def _check(self) -> ReachTrajectory.Params:
            n = self.n_joints
            for name in ("rest_rad", "peak_rad"):
                if len(getattr(self, name)) != n:
                    raise ValueError(f"{name}: expected {n} values (n_joints), found "
                                     f"{len(getattr(self, name))}")
            if not self.duration_s > 0.0 or self.pause_s < 0.0 or self.repeats < 0:
                raise ValueError(f"duration_s must be > 0 s, pause_s >= 0 s and repeats >= 0; "
                                 f"found {self.duration_s}, {self.pause_s}, {self.repeats}")
            return self

    @classmethod
    def ports(cls, p: Params) -> list:
        n = p.n_joints
        return [Output("q_d", n, "rad", start=p.rest_rad, description="planned angles"),
                Output("qd_d", n, "rad/s", description="planned velocities"),
                Output("qdd_d", n, "rad/s2", description="planned accelerations")]

    def setup(self) -> None:
        p = self.p
        self.rest = np.asarray(p.rest_rad, dtype=float)
        self.span = np.asarray(p.peak_rad, dtype=float) - self.rest
        self.q_d, self.qd_d, self.qdd_d = (self.outputs[k] for k in ("q_d", "qd_d", "qdd_d"))

    def step(self, t: float) -> None:
        p = self.p
        e = t - p.start_s
        k = np.floor(e / (p.duration_s + p.pause_s)) if e >= 0 else -1
        tau = e - k * (p.duration_s + p.pause_s)
        if e < 0 or (p.repeats and k >= p.repeats) or tau > p.duration_s:
            tau = -1.0                                    # at rest (before, between, after)
        q, qd, qdd = min_jerk_reach(np.array([tau]), p.duration_s, self.span)
        self.q_d.v[:] = self.rest + q[0]
        self.qd_d.v[:] = qd[0]
        self.qdd_d.v[:] = qdd[0]
