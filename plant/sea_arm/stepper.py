"""The Exudyn SEA arm advanced one communication step at a time (what the FMU calls).

Integrator: Exudyn's implicit generalized-alpha (index-free here: the arm is an open chain),
one ``SolveSteps`` per communication step, Newton with the Jacobian updated once per step.
Implicit, because the regularized friction is stiff (plant/sea_arm/exudyn_model.py); second
order, with internal steps of at most ``max_step_s``.

Accuracy (tests/plant/sea_arm/test_stepper.py, benchmarks/bench_sea_arm.py): the error is the
generalized-alpha phase error of the fast SEA mode, sqrt(K (1/B + 1/M_eff)) = 65-160 rad/s,
which grows as (omega h)^2. With inputs that excite that mode hard (a white-noise wearer torque)
and no damping, the joint angles after 2 s are about 3e-3 rad off the exact zero-order-hold
solution at 1 ms internal steps, 3e-4 at 0.25 ms, and below 1e-6 at 10 us; a controlled arm,
whose motor damping K_v removes the mode, is far closer (the tests give the numbers).

Input jumps: the inputs are held over each communication step and jump at its start. The
arm's accelerations are affine in the inputs, so the jump of the accelerations is exact and
cheap, delta qdd = M(q)^-1 delta tau on the links and delta u / B on the rotors; the stepper
shifts the accelerations that generalized-alpha carries by it (as the wrist plant does, see
plant/wrist/stepper.py), which makes every step the initial value problem the FMU contract
describes (second order across jumps) for the cost of Exudyn's mass matrix.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exudyn_model import build_exudyn, import_exudyn
from .model import SeaArmModel
from .params import SeaArmParameterError, SeaArmParams, SeaArmSolverError


@dataclass(frozen=True)
class StepperSettings:
    """Solver settings of the SEA arm (generalized-alpha). Units in the names."""

    #: largest internal step; a communication step h is split into ceil(h / max_step_s)
    max_step_s: float = 1e-3
    #: generalized-alpha spectral radius at infinity (1: trapezoidal, no numerical damping)
    spectral_radius: float = 0.9
    #: Newton tolerances; one or two iterations per step at the defaults
    newton_rel_tol: float = 1e-8
    newton_abs_tol: float = 1e-10
    newton_max_iterations: int = 25
    #: shift the carried accelerations at input jumps (see the module docstring); False
    #: integrates through the jumps as one uninterrupted SolveDynamic would (first order)
    shift_on_input_change: bool = True

    def __post_init__(self) -> None:
        checks = (("max_step_s", self.max_step_s > 0, "> 0 s"),
                  ("spectral_radius", 0.0 <= self.spectral_radius <= 1.0, "in [0, 1]"),
                  ("newton_rel_tol", self.newton_rel_tol > 0, "> 0"),
                  ("newton_abs_tol", self.newton_abs_tol > 0, "> 0"),
                  ("newton_max_iterations", self.newton_max_iterations >= 1, ">= 1"))
        for name, ok, what in checks:
            if not ok:
                raise SeaArmParameterError(f"StepperSettings.{name}: must be {what}, found "
                                           f"{getattr(self, name)}")

    @staticmethod
    def unit_of(name: str) -> str | None:
        return "s" if name.endswith("_s") else None


class SeaArmStepper:
    """The arm, stepped from outside. Inputs (N.m, each of size n, port order): the motor
    torques u (clipped to +-torque_limit_nm), the wearer's muscle torques tau_e and a
    disturbance tau_dist on the links. Outputs: q, qd, theta, thetad, tau_o = K (theta - q).

    ``q0``, ``qd0`` are the active joints' initial angles and velocities (J0, when unlocked,
    starts at rest at 0); the rotors start with the springs holding the arm's weight,
    theta0 = q0 + K^-1 g(q0), and thetad0 = qd0. Call :meth:`close` (or use ``with``).
    """

    def __init__(self, params: SeaArmParams | None = None, q0: Sequence[float] | None = None,
                 qd0: Sequence[float] | None = None, settings: StepperSettings | None = None,
                 *, friction: bool = True, stops: bool = True):
        self.params = p = params if params is not None else SeaArmParams()
        self.settings = settings if settings is not None else StepperSettings()
        self.model = model = SeaArmModel(p)
        n, n_q = p.n, model.n_q
        self.n, self.n_q = n, n_q
        ia = model.active_index
        q_full, qd_full = np.zeros(n_q), np.zeros(n_q)
        q_full[ia] = _vector(q0, n, "q0")
        qd_full[ia] = _vector(qd0, n, "qd0")
        theta0 = q_full[ia] + model.g(q_full)[ia] / model.K
        self._exu = exu = import_exudyn()
        self.system = build_exudyn(model, q_full, qd_full, theta0, qd_full[ia],
                                   friction=friction, stops=stops)
        self._K = [float(x) for x in model.K]
        self._ia = [int(i) for i in ia]
        self._u = [0.0] * (3 * n)             # held inputs (u, tau_e, tau_dist)
        # the SEA object's force vector in Exudyn: zero when the solver computes the initial
        # accelerations, so the first inputs are a jump like every other
        self._applied = [0.0] * (n_q + n)
        self._limit = [float(x) for x in p.per_active("torque_limit_nm")]
        self._B = [float(x) for x in model.B]
        self._t0, self._k, self._h = 0.0, 0, 0.0
        self._span = self._h_int = 0.0
        self._started = self._closed = False
        self._ss = _simulation_settings(exu, self.settings)
        self._solver = exu.MainSolverImplicitSecondOrder()
        mbs = self.system.mbs
        self._mbs = mbs
        if not self._solver.InitializeSolver(mbs, self._ss):
            raise SeaArmSolverError("SEA arm plant: Exudyn InitializeSolver failed: "
                                    f"{self._solver.GetErrorString()}")
        self._ti, self._it = self._ss.timeIntegration, self._solver.it
        state = mbs.systemData.GetSystemStateDict(exu.ConfigurationType.Current, True)
        # numpy views of Exudyn's state (no copies); dropped in close()
        self._vc, self._vcd = state["ODE2Coords"], state["ODE2Coords_t"]
        self._va = state["ODE2Coords_tt"]
        s = self._solver
        self._k_a = 1.0 - s.alphaM / s.alphaF if s.alphaF > 0.0 else 0.0
        self._k_v, self._k_q = 1.0 - s.newmarkGamma, s.newmarkGamma - s.newmarkBeta - 0.5
        self._shift = self.settings.shift_on_input_change and s.alphaF > 0.0
        self._set_force = mbs.SetObjectParameter
        self._outputs = self._read_outputs()

    # -- the FMU interface (fmus/python_plant.py) --------------------------------------------
    @classmethod
    def from_fmu(cls, params: SeaArmParams, settings: StepperSettings | None,
                 start: Mapping[str, list[float]]) -> SeaArmStepper:
        return cls(params, start.get("q0"), start.get("qd0"), settings)

    @staticmethod
    def preview_outputs(params: SeaArmParams, start: Mapping[str, list[float]]) -> list[float]:
        """The outputs before initialization: the initial state (see the class docstring)."""
        model = SeaArmModel(params)
        n = params.n
        q = np.zeros(model.n_q)
        q[model.active_index] = _vector(start.get("q0"), n, "q0")
        qd = _vector(start.get("qd0"), n, "qd0")
        tau_o = model.g(q)[model.active_index]
        qa = q[model.active_index]
        return [*qa, *qd, *(qa + tau_o / model.K), *qd, *tau_o]

    def set_inputs(self, u: Sequence[float]) -> None:
        """Inputs held over the next step, flat: u[n], tau_e[n], tau_dist[n] (N.m)."""
        if len(u) != 3 * self.n:
            raise SeaArmParameterError(f"SEA arm plant: expected {3 * self.n} inputs "
                                       f"(u, tau_e, tau_dist), found {len(u)}")
        self._u = [float(x) for x in u]

    @property
    def time(self) -> float:
        """Time of the current state, s (t0 + k h, not accumulated)."""
        return self._t0 + self._k * self._h

    def outputs(self) -> list[float]:
        """q[n], qd[n], theta[n], thetad[n], tau_o[n] at :attr:`time`."""
        return self._outputs

    @property
    def applied_u(self) -> np.ndarray:
        """Motor torques after the torque limit."""
        return np.clip(self._u[:self.n], -np.array(self._limit), self._limit)

    # -- lifecycle ---------------------------------------------------------------------------
    def close(self) -> None:
        if not self._closed:
            self._solver.FinalizeSolver(self._mbs, self._ss)
            self._closed = True
            self._vc = self._vcd = self._va = None

    def __enter__(self) -> SeaArmStepper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- stepping ----------------------------------------------------------------------------
    def step(self, h: float) -> None:
        """Advance by one communication step h with the inputs held."""
        if not h > 0:
            raise SeaArmSolverError(f"SEA arm plant: step size must be > 0 s, found {h}")
        if h != self._h:
            self._t0, self._k, self._h = self.time, 0, float(h)
        self._advance(self._t0 + (self._k + 1) * self._h)
        self._k += 1

    def advance_to(self, t_end: float) -> None:
        """Advance to the absolute time t_end (> time) with the inputs held."""
        self._advance(float(t_end))
        self._t0, self._k, self._h = float(t_end), 0, 0.0

    def _advance(self, t_end: float) -> None:
        if self._closed:
            raise SeaArmSolverError("SEA arm plant: the stepper is closed")
        t_now = self.time
        if not t_end > t_now + 1e-12:
            raise SeaArmSolverError(f"SEA arm plant: cannot advance from t = {t_now:.9g} s to "
                                    f"t = {t_end:.9g} s; the end must be later")
        if t_end - t_now != self._span:
            self._set_internal_step(t_end - t_now)
        jump = self._push_inputs()
        if jump is not None and self._shift:
            self._shift_accelerations(jump)
        self._ti.endTime = t_end      # Exudyn 1.13 needs both end times (DESIGN.md pitfalls)
        self._it.endTime = t_end
        ok = self._solver.SolveSteps(self._mbs, self._ss)
        self._started = True
        self._outputs = out = self._read_outputs()
        if not ok or not math.isfinite(sum(out)):
            raise SeaArmSolverError(
                f"SEA arm plant: Exudyn failed to advance from t = {t_now:.9g} s to "
                f"t = {t_end:.9g} s (Newton did not converge or the state is not finite; "
                f"q = {self._vc[:self.n_q].tolist()}, inputs = {self._u}). Smaller "
                "steps (max_step_s) or smaller torques may help")

    def _push_inputs(self) -> list[float] | None:
        """Give Exudyn the held inputs; the jump of the force vector, or None if unchanged."""
        n, u, lim = self.n, self._u, self._limit
        new = [0.0] * (self.n_q + n)
        for r, i in enumerate(self._ia):
            new[i] = u[n + r] + u[2 * n + r]
            new[self.n_q + r] = min(max(u[r], -lim[r]), lim[r])
        old = self._applied
        if new == old:
            return None
        self._set_force(self.system.sea, "forceVector", new)
        self._applied = new
        return [a - b for a, b in zip(new, old)]

    def _shift_accelerations(self, df: list[float]) -> None:
        """Shift the carried accelerations by the exact jump delta a = M_c^-1 delta f (the
        system's mass matrix M_c: links, then rotors), as the wrist stepper's docstring derives:
        a_n += (1 - alpha_m / alpha_f) delta a, v_n += h (1 - gamma) delta a and
        q_n += h^2 (gamma - beta - 1/2) delta a (only this step's predictor sees them)."""
        nq = self.n_q
        da = [d / b for d, b in zip(df[nq:], self._B)]             # rotors: delta u / B
        if any(df[:nq]):
            self._solver.ComputeMassMatrix(self._mbs)
            m = self._solver.GetSystemMassMatrix()
            da = solve_small([row[:nq] for row in m[:nq].tolist()], df[:nq]) + da
        else:
            da = [0.0] * nq + da
        h = self._h_int
        ka, kv, kq = self._k_a, self._k_v * h, self._k_q * h * h
        va, vcd, vc = self._va.tolist(), self._vcd.tolist(), self._vc.tolist()
        self._va[:] = [a + ka * d for a, d in zip(va, da)]
        self._vcd[:] = [v + kv * d for v, d in zip(vcd, da)]
        self._vc[:] = [c + kq * d for c, d in zip(vc, da)]

    def _set_internal_step(self, span: float) -> None:
        self._span = span
        max_step = self.settings.max_step_s
        n_int = max(1, math.ceil(span / max_step - 1e-9))
        exact = abs(n_int * max_step - span) <= 1e-12 * span
        self._h_int = max_step if exact else span / n_int
        self._it.maxStepSize = self._h_int

    def _read_outputs(self) -> list[float]:
        c, cd, nq = self._vc.tolist(), self._vcd.tolist(), self.n_q
        q, qd = [c[i] for i in self._ia], [cd[i] for i in self._ia]
        th, thd = c[nq:], cd[nq:]
        return [*q, *qd, *th, *thd, *(k * (a - b) for k, a, b in zip(self._K, th, q))]

    # -- Exudyn's own terms (for checks against plant.sea_arm.model) ------------------------
    def mass_matrix(self) -> np.ndarray:
        """Exudyn's mass matrix over (free link coordinates, rotors)."""
        self._solver.ComputeMassMatrix(self._mbs)
        return np.array(self._solver.GetSystemMassMatrix())

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """All Exudyn coordinates (free links, then rotors) and their rates (copies)."""
        return np.array(self._vc), np.array(self._vcd)


def solve_small(a: list[list[float]], b: list[float]) -> list[float]:
    """x with a x = b for a small symmetric positive definite a: Gaussian elimination without
    pivoting in plain Python (a few us for n <= 6, where numpy.linalg.solve costs about 10 us
    of call overhead)."""
    n = len(b)
    a = [row[:] for row in a]
    x = list(b)
    for k in range(n):
        rk, pivot = a[k], a[k][k]
        for i in range(k + 1, n):
            ri = a[i]
            f = ri[k] / pivot
            if f:
                for j in range(k + 1, n):
                    ri[j] -= f * rk[j]
                x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        rk, acc = a[k], x[k]
        for j in range(k + 1, n):
            acc -= rk[j] * x[j]
        x[k] = acc / rk[k]
    return x


def _simulation_settings(exu: Any, s: StepperSettings) -> Any:
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.numberOfSteps = 1
    ti.startTime = 0.0
    ti.endTime = s.max_step_s
    ti.verboseMode = 0
    # adaptive stepping advances t += h and lands exactly on each endTime (see plant/wrist)
    ti.adaptiveStep = True
    ti.generalizedAlpha.spectralRadius = s.spectral_radius
    ti.newton.relativeTolerance = s.newton_rel_tol
    ti.newton.absoluteTolerance = s.newton_abs_tol
    ti.newton.useModifiedNewton = True
    ti.newton.modifiedNewtonJacUpdatePerStep = True
    ti.newton.maxIterations = s.newton_max_iterations
    ss.solution.file.write = False
    ss.solution.file.writeInitialValues = False
    return ss


def _vector(v: Sequence[float] | None, n: int, name: str) -> np.ndarray:
    if v is None:
        return np.zeros(n)
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise SeaArmParameterError(f"SEA arm plant: {name} must be {n} finite numbers (one per "
                                   f"active joint), found {v!r}")
    return a
