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
from controllers.trajectories import ExcitationTrajectory, ReachTrajectory
from plant.sea_arm.params import SeaArmParams
from plant.sea_arm.stepper import SeaArmStepper, StepperSettings

Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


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


def block_reference(block) -> Reference:
    """A trajectory block (controllers/trajectories.py) as a function of t."""
    block.reset()
    outs = list(block.outputs.values())

    def ref(t):
        block.step(t)
        return tuple(port.v.copy() for port in outs)

    return ref


@pytest.fixture
def reach():
    """The reach to the mouth and back (ReachTrajectory), repeated every 6 s from t = 0."""
    return block_reference(ReachTrajectory({"rest_rad": list(np.radians([5, 5, 10])),
                                            "peak_rad": list(np.radians([30, 55, 110]))}))


@pytest.fixture
def excitation():
    """q_f of controllers.trajectories.ExcitationTrajectory with its defaults."""
    return block_reference(ExcitationTrajectory({}))
