"""A closed loop of paper B's interaction-control blocks around the Exudyn SEA arm
(plant.sea_arm.stepper.SeaArmStepper), stepped in Python exactly as the master steps them:
the plant every ``plant_step_s`` (1 ms), the blocks every 4 ms in data-flow order (friction ->
observer -> controller, each reading this tick's outputs), their outputs held (zero-order hold)
in between."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

from controllers.friction import FrictionAdaptation
from controllers.impedance import VariableImpedanceController
from controllers.observer import InteractionObserver
from plant.sea_arm.params import SeaArmParams
from plant.sea_arm.stepper import SeaArmStepper, StepperSettings

Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def sines(amplitude, freq_hz, offset, phase=None) -> Reference:
    """q_d(t) = offset + sum_k A_k sin(2 pi f_k t + phi_k) per joint (rows: joints)."""
    A = np.atleast_2d(np.asarray(amplitude, dtype=float))
    w = 2 * np.pi * np.atleast_2d(np.asarray(freq_hz, dtype=float))
    off = np.asarray(offset, dtype=float)
    ph = np.zeros_like(A) if phase is None else np.atleast_2d(np.asarray(phase, dtype=float))

    def ref(t):
        arg = w * t + ph
        return (off + (A * np.sin(arg)).sum(1), (A * w * np.cos(arg)).sum(1),
                -(A * w * w * np.sin(arg)).sum(1))

    return ref


@dataclass
class Loop:
    """The plant and the blocks; :meth:`run` records named signals at the block rate."""

    params: SeaArmParams | dict = field(default_factory=SeaArmParams)
    controller: dict = field(default_factory=dict)
    friction: dict | None = None          # FrictionAdaptation parameters, None: no block
    observer: dict | None = None          # InteractionObserver parameters, None: no block
    plant_friction: bool = True
    plant_step_s: float = 1e-3
    q0: np.ndarray | None = None
    settings: StepperSettings | None = None

    def __post_init__(self):
        if isinstance(self.params, dict):
            self.params = SeaArmParams(**self.params)
        n = self.params.n
        self.ctrl = VariableImpedanceController({"n_joints": n, **self.controller})
        self.fric = None if self.friction is None else FrictionAdaptation(
            {"n_joints": n, **self.friction})
        self.obs = None if self.observer is None else InteractionObserver(
            {"n_joints": n, **self.observer})
        self.plant = None

    def run(self, duration_s: float, reference: Reference, *,
            tau_e: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
            s: Callable[[float], float] | None = None, record=("q", "qd", "z", "u", "w"),
            start_s: float = 0.0) -> dict[str, np.ndarray]:
        """Run from ``start_s`` (the plant is built on the first call, from q_d(start))."""
        n, T = self.params.n, self.ctrl.period_s
        sub = round(T / self.plant_step_s)
        if self.plant is None:
            q0 = reference(start_s)[0] if self.q0 is None else self.q0
            self.plant = SeaArmStepper(self.params, q0=q0, qd0=reference(start_s)[1],
                                       settings=self.settings, friction=self.plant_friction)
            for b in (self.ctrl, self.fric, self.obs):
                if b is not None:
                    b.reset()
            self.k0 = round(start_s / T)
        out = {k: [] for k in record}
        zeros = np.zeros(n)
        k_end = self.k0 + round(duration_s / T)
        for k in range(self.k0, k_end):
            t = k * T
            y = np.asarray(self.plant.outputs())
            q, qd, th, thd, tau_o = y.reshape(5, n)
            q_d, qd_d, qdd_d = reference(t)
            c = self.ctrl
            if self.fric is not None:
                f = self.fric
                f.q.v[:], f.qd.v[:], f.q_f.v[:], f.qd_f.v[:] = q, qd, q_d, qd_d
                f.step(t)
                c.tau_f_hat.v[:] = f.tau_f_hat.v
            if self.obs is not None:
                o = self.obs
                o.q.v[:], o.qd.v[:], o.tau_o.v[:] = q, qd, tau_o
                o.tau_f_hat.v[:] = c.tau_f_hat.v
                o.step(t)
                c.tau_e_hat.v[:] = o.tau_e_hat.v
            c.q.v[:], c.qd.v[:], c.theta.v[:], c.thetad.v[:] = q, qd, th, thd
            c.q_d.v[:], c.qd_d.v[:], c.qdd_d.v[:] = q_d, qd_d, qdd_d
            c.s.v[0] = 0.0 if s is None else s(t)
            c.step(t)
            sig = {"t": t, "q": q, "qd": qd, "theta": th, "thetad": thd, "tau_o": tau_o,
                   "q_d": q_d, "qd_d": qd_d, "u": c.u.v, "w": c.w_out.v[0], "z": c.z_out.v,
                   "impedance_error": c.imp_out.v,
                   "psi_hat": None if self.fric is None else self.fric.psi_hat_out.v,
                   "tau_f_hat": c.tau_f_hat.v, "tau_e_hat": c.tau_e_hat.v}
            te = zeros
            if tau_e is None:              # inputs held over the block period: one call
                self.plant.set_inputs([*c.u.v, *zeros, *zeros])
                self.plant.step(T)
            for i in range(sub if tau_e is not None else 0):
                if i > 0:                  # the wearer acts at the plant's rate
                    q, qd = np.asarray(self.plant.outputs()).reshape(5, n)[:2]
                te = tau_e(t + i * self.plant_step_s, q, qd)
                self.plant.set_inputs([*c.u.v, *te, *zeros])
                self.plant.step(self.plant_step_s)
            sig["tau_e"] = te
            for key in record:
                v = sig[key]
                out[key].append(np.copy(v) if isinstance(v, np.ndarray) else v)
        self.k0 = k_end
        return {k: np.asarray(v) for k, v in out.items()}

    def close(self):
        if self.plant is not None:
            self.plant.close()


@pytest.fixture
def sea_loop():
    """Build loops with ``sea_loop(**Loop fields)``; their plants are closed afterwards."""
    made = []

    def make(**kw) -> Loop:
        loop = Loop(**kw)
        made.append(loop)
        return loop

    yield make
    for loop in made:
        loop.close()


@pytest.fixture
def reference_sines():
    return sines


def reach(peaks_rad, period_s: float = 6.0, offset=None) -> Reference:
    """A repeated reach and return (PAPER_B.md Sec. 4.2: to the mouth and back): per joint
    offset + peak * s(phase), s the minimum-jerk profile up over the first half of each period
    and down over the second."""
    A = np.asarray(peaks_rad, dtype=float)
    off = np.zeros_like(A) if offset is None else np.asarray(offset, dtype=float)
    half = period_s / 2.0

    def ref(t):
        tau = (t % period_s) / half
        sign = 1.0
        if tau >= 1.0:
            tau, sign = tau - 1.0, -1.0
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / half
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / half**2
        if sign < 0:
            s = 1.0 - s
        return off + A * s, sign * A * ds, sign * A * dds

    return ref
