"""The Exudyn wrist stepped from outside, one communication step at a time, as an FMU needs it:
:class:`WristStepper`, its solver settings, and the closed-form jump of the accelerations at
an input jump (:class:`AccelerationJump`).

One ``SolveSteps`` per communication step (Exudyn computes one Newton Jacobian per call; one
Newton iteration per step at the default tolerance). The inputs jump at every communication
point; instead of re-initialising the integrator there (about 44 µs), the accelerations it
carries are shifted by the jump of the constrained accelerations, which AccelerationJump gives
in closed form from the reduced model's terms (see StepperSettings.full_restart for the
measured accuracy). The state is read and shifted through numpy views of Exudyn's state
vectors, so a step costs one pybind call per changed input tree, two for the end times,
SolveSteps, and one for the loop-closure residual when it is asked for. Exudyn's own module
without range checks (``EXUDYN_MODULE=fast`` in the environment before exudyn is first
imported) is about 13 µs per step faster; it is not selected here because the choice holds
for the whole process.

The stepper is the ``STEPPER`` of this package's fmu_table.py: :meth:`WristStepper.from_fmu`,
:meth:`~WristStepper.set_inputs` (flat, in the table's INPUTS order),
:meth:`~WristStepper.advance_to`, :attr:`~WristStepper.time`,
:meth:`~WristStepper.outputs` and :meth:`~WristStepper.preview_outputs` are what the
generic FMU slave (fmus/plant_slave.py) calls.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import WristParameterError, WristSolverError
from .exudyn_model import build_exudyn, import_exudyn
from .geometry import crank_angles, crank_rates
from .params import WristParams
from .reduced import WristModel


class AccelerationJump:
    """delta cdd = P(c) delta f: how the constrained accelerations of the Exudyn coordinates
    c = (q_FE, q_RUD, theta_1, theta_2) jump when the applied torques f (same order) jump by
    delta f at a fixed state (q, qd). The accelerations are affine in f, so this is exact.

    With G = dg/dc of the loop constraints, M_c cdd + G^T lambda = f and G delta cdd = 0 give
    delta cdd = T delta qdd, T^T M_c T delta qdd = T^T delta f (Eq. (1)-(2) in q), where
    T = dc/dq has the rows (0, 1), (1, 0), (psi_1', 1), (psi_2', 1) in q = (RUD, FE), since
    theta_i = psi_i(q_RUD) + q_FE, and T^T M_c T = M(q) of the reduced model
    (:meth:`WristModel.mass_terms`). psi_i' is the reduced model's implicit differentiation of
    the loop closure (:meth:`WristModel.psi_rates_at`) at the crank angle of the state,
    phi_i = theta_i - q_FE + theta0. Pure Python scalars: a few µs.
    """

    def __init__(self, p: WristParams, model: WristModel | None = None):
        self._model = model if model is not None else WristModel(p, backend="python")
        self._theta0 = p.crank_neutral_angle_rad
        self._rates = self._model.psi_rates_at
        self._mass = self._model.mass_terms

    def psi_prime(self, c: Sequence[float]) -> tuple[float, float]:
        """d theta_i / d q_RUD at the coordinates c (the first column of J_ue, Eq. (2))."""
        return self._psi_prime(c, math.sin(c[1]), math.cos(c[1]))

    def _psi_prime(self, c: Sequence[float], s: float, co: float) -> tuple[float, float]:
        rates, fe, theta0 = self._rates, c[0], self._theta0
        return (rates(s, co, 0, c[2] - fe + theta0)[0], rates(s, co, 1, c[3] - fe + theta0)[0])

    def __call__(self, c: Sequence[float], df: Sequence[float]
                 ) -> tuple[float, float, float, float]:
        """delta cdd (4) for the torque jump df = (FE, RUD, crank 1, crank 2) at coordinates c."""
        s, co = math.sin(c[1]), math.cos(c[1])
        p1, p2 = self._psi_prime(c, s, co)
        m_rud, m_x, m_fe = self._mass(s, co, p1, p2)          # M(q), q = (RUD, FE)
        b_rud = df[1] + p1 * df[2] + p2 * df[3]                 # T^T delta f
        b_fe = df[0] + df[2] + df[3]
        det = m_rud * m_fe - m_x * m_x
        a_rud = (m_fe * b_rud - m_x * b_fe) / det
        a_fe = (m_rud * b_fe - m_x * b_rud) / det
        return a_fe, a_rud, p1 * a_rud + a_fe, p2 * a_rud + a_fe


@dataclass(frozen=True)
class StepperSettings:
    """Solver settings of the wrist plant (generalized-alpha, index 3 constraints).

    Defaults were chosen with benchmarks/bench_wrist_plant.py and the accuracy tests (numbers in
    the field comments). Exudyn computes one Newton Jacobian per step: reusing it across steps
    was tried and needs 5-6 iterations per step instead of 1-1.5, which costs more.
    """

    #: largest internal step; a communication step h is split into ceil(h / max_step_s) steps
    max_step_s: float = 1e-3
    #: generalized-alpha spectral radius at infinity; < 1 is required for index-3 constraints
    spectral_radius: float = 0.9
    #: Newton tolerances. 1e-5 relative takes 1.0 iterations per step (1e-6: 1.45, about 8 µs
    #: more per step); after 2 s at 1 ms the result is 4.5e-6 rad from a tight-tolerance run
    #: (1e-12) and 1.4e-5 rad from the exact zero-order-hold solution (tight: 1.75e-5), so the
    #: Newton error stays below the integration error; the loop closure stays below 1e-11 m
    newton_rel_tol: float = 1e-5
    newton_abs_tol: float = 1e-10
    #: Newton iteration limit per step before the step counts as failed
    newton_max_iterations: int = 25
    #: The inputs are held constant over each communication step (zero-order hold), so they
    #: jump at the communication points, and every step is an initial value problem from the
    #: state reached. Generalized-alpha carries its accelerations across a jump, which makes
    #: the result only first order in the internal step (1.5e-3 rad after 2 s at 1 ms steps for
    #: a typical torque history, against 2e-5 rad when each step starts afresh).
    #: True: start afresh at every input change (second order); False: integrate through, as
    #: one uninterrupted SolveDynamic with the same inputs would.
    restart_on_input_change: bool = True
    #: How a start afresh is done. False (default): the accelerations that the integrator
    #: carries (a_n and the algorithmic accelerations of generalized-alpha) are shifted by the
    #: jump delta a = P(q) delta f of the constrained accelerations (AccelerationJump, closed
    #: form), through the start-of-step state; as accurate as a full restart (after 2 s at
    #: 1 ms steps 1.4e-5 against 2.0e-5 rad from the exact zero-order-hold solution; 1.8e-7
    #: against 1.9e-7 rad at 0.1 ms internal steps) for about 14 µs instead of about 44 µs per
    #: step more than integrating through (benchmarks/bench_wrist_plant.py, direct). True:
    #: Exudyn re-initialises the integrator from the current state with consistent
    #: accelerations (InitializeSolverInitialConditions), so each step equals a fresh
    #: SolveDynamic from the state reached. spectral_radius = 0 always restarts fully (a_n does
    #: not enter the generalized-alpha predictor then, so there is nothing to shift it with).
    full_restart: bool = False

    @staticmethod
    def unit_of(name: str) -> str | None:
        """Unit of a field (the FMU builder reads it): max_step_s in s, the rest dimensionless."""
        return "s" if name == "max_step_s" else None

    def __post_init__(self) -> None:
        if not self.max_step_s > 0:
            raise WristParameterError(f"StepperSettings.max_step_s: must be > 0 s, found "
                                      f"{self.max_step_s}")
        if not 0.0 <= self.spectral_radius < 1.0:
            raise WristParameterError(
                f"StepperSettings.spectral_radius: must be in [0, 1) for the index-3 loop "
                f"constraints, found {self.spectral_radius}")
        for name in ("newton_rel_tol", "newton_abs_tol"):
            if not getattr(self, name) > 0:
                raise WristParameterError(f"StepperSettings.{name}: must be > 0, found "
                                          f"{getattr(self, name)}")
        for name in ("restart_on_input_change", "full_restart"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise WristParameterError(f"StepperSettings.{name}: must be True or False, "
                                          f"found {getattr(self, name)!r}")


def simulation_settings(s: StepperSettings, end_time: float, n_steps: int) -> Any:
    """Exudyn SimulationSettings for the wrist: no files, no console output."""
    exu = import_exudyn()
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.numberOfSteps = int(n_steps)
    ti.startTime = 0.0
    ti.endTime = float(end_time)
    ti.verboseMode = 0
    # with adaptiveStep=False Exudyn computes t from the step index, which SolveSteps restarts
    # at every call; adaptive stepping advances t += h and lands exactly on each endTime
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


class WristStepper:
    """The Exudyn wrist advanced one communication step at a time.

    The solver is initialised once; each :meth:`advance_to` sets both
    ``simulationSettings.timeIntegration.endTime`` and ``solver.it.endTime`` and calls
    ``SolveSteps`` (Exudyn 1.13 needs both, otherwise the step has zero length). Inputs set with
    :meth:`set_inputs` are held constant over the next step (zero-order hold). When they change,
    the next step starts afresh from the current state (``StepperSettings.restart_on_input_change``
    and ``full_restart``), so every communication step is the initial value problem the FMU
    contract describes. Without restarts the results equal one uninterrupted ``SolveDynamic``
    with the same inputs; with full restarts they equal a sequence of SolveDynamic runs, one per
    change of the inputs (tests/plant/test_wrist_stepper.py).

    Call :meth:`close` (or use ``with``) when done.
    """

    def __init__(self, params: WristParams | None = None, q0: Sequence[float] = (0.0, 0.0),
                 qd0: Sequence[float] = (0.0, 0.0), settings: StepperSettings | None = None):
        self.params = params if params is not None else WristParams()
        self.settings = settings if settings is not None else StepperSettings()
        self.q0 = _vec2(q0, "q0")
        self.qd0 = _vec2(qd0, "qd0")
        self._exu = import_exudyn()
        self.system = build_exudyn(self.params, self.q0, self.qd0)
        self._ss = simulation_settings(self.settings, self.settings.max_step_s, 1)
        self._solver = self._exu.MainSolverImplicitSecondOrder()
        self._jump = AccelerationJump(self.params)
        restart = self.settings.restart_on_input_change
        # with spectral_radius 0 (alpha_f = 0) a_n does not enter the predictor: no shift
        full = self.settings.full_restart or self.settings.spectral_radius == 0.0
        self._shift = restart and not full
        self._full_restart = restart and full
        self._limit = self.params.torque_limit_nm
        self._u = [0.0, 0.0, 0.0, 0.0]            # held inputs (RUD, FE, crank 1, crank 2)
        self._applied: list[float] | None = None  # the inputs Exudyn has
        self._t0 = 0.0                # time of the last rebase of the step counter
        self._h = 0.0                 # communication step of the counter
        self._k = 0                   # steps of size _h since _t0
        self._started = False
        self._closed = False
        self._span = 0.0              # span of the last step, for the internal step size
        self._h_int = 0.0             # internal step size of the last step
        mbs, s = self.system.mbs, self.system
        self._mbs = mbs
        self._set_param = mbs.SetObjectParameter
        self._trees = (s.hand_tree, s.crank_trees[0], s.crank_trees[1])
        self._current = self._exu.ConfigurationType.Current
        self._initialize()

    @classmethod
    def from_fmu(cls, params: WristParams, settings: StepperSettings,
                 start: Mapping[str, Sequence[float]]) -> WristStepper:
        """The stepper the FMU builds at exitInitializationMode (fmu_table.STEPPER); ``start``
        holds the STATE_PARAMETERS q0 and qd0."""
        return cls(params, start["q0"], start["qd0"], settings)

    @staticmethod
    def preview_outputs(params: WristParams, start: Mapping[str, Sequence[float]]
                        ) -> list[float]:
        """The outputs before the solver exists (fmu_table.OUTPUTS order): the initial state,
        the actuator angles from the closed-form loop closure, a zero loop-closure residual.
        Raises WristParameterError (a ValueError) when the loops cannot close at q0."""
        q0 = [float(x) for x in start["q0"]]
        qd0 = [float(x) for x in start["qd0"]]
        theta = crank_angles(params, q0)
        thetad = crank_rates(params, np.array(q0), np.array(qd0))
        return [*q0, *qd0, *theta.tolist(), *thetad.tolist(), 0.0]

    # -- lifecycle ---------------------------------------------------------------------------
    def _initialize(self) -> None:
        self._push_inputs()
        if not self._solver.InitializeSolver(self.system.mbs, self._ss):
            raise WristSolverError("wrist plant: Exudyn InitializeSolver failed: "
                                   f"{self._solver.GetErrorString()}")
        self._span = 0.0
        # cached pybind references: each attribute access through the parents costs µs
        self._ti = self._ss.timeIntegration
        self._it = self._solver.it
        self._sd = self.system.mbs.systemData
        self._solve = self._solver.SolveSteps
        # numpy views of Exudyn's current state (no copies): reading and writing them costs no
        # pybind call. The vectors keep their memory while the system exists (Exudyn
        # reallocates a state vector only when its size changes, which a fixed system never
        # does); the views are dropped in close()
        state = self._sd.GetSystemStateDict(self._current, True)
        self._vc, self._vcd = state["ODE2Coords"], state["ODE2Coords_t"]
        self._va = state["ODE2Coords_tt"]
        self._cl, self._cdl = self._vc.tolist(), self._vcd.tolist()
        self._has_data = len(self._sd.GetDataCoordinates()) > 0
        # generalized-alpha constants of the shift (see _shift_accelerations)
        am, af = self._solver.alphaM, self._solver.alphaF
        beta, gamma = self._solver.newmarkBeta, self._solver.newmarkGamma
        self._k_a = 1.0 - am / af if af > 0.0 else math.nan
        self._k_v, self._k_q = 1.0 - gamma, gamma - beta - 0.5

    def _restart(self, t_now: float) -> None:
        """Start a new initial value problem at the current state: Exudyn computes accelerations
        consistent with the new inputs and resets its algorithmic accelerations."""
        sd, initial = self._sd, self._exu.ConfigurationType.Initial
        sd.SetODE2Coordinates(self._cl, initial)
        sd.SetODE2Coordinates_t(self._cdl, initial)
        if self._has_data:            # the limit-stop states
            sd.SetDataCoordinates(sd.GetDataCoordinates(), initial)
        self._ti.startTime = t_now
        self._solver.InitializeSolverInitialConditions(self.system.mbs, self._ss)
        self._span = 0.0              # InitializeSolverInitialConditions reset maxStepSize

    def _shift_accelerations(self, df: Sequence[float]) -> None:
        """Start the next step afresh without a restart: shift the accelerations the integrator
        carries by the jump delta a = P(q) delta f (AccelerationJump).

        Generalized-alpha (Arnold and Bruls 2007, Exudyn's CSolverImplicitSecondOrder) predicts
        q* = q_n + h v_n + h^2 (1/2 - beta) a~_n + h^2 beta a~', v* = v_n + h (1 - gamma) a~_n
        + h gamma a~', a~' = (alpha_f a_n - alpha_m a~_n) / (1 - alpha_m), from the state
        (q_n, v_n, a_n) and the algorithmic acceleration a~_n. Shifting a_n and a~_n both by
        delta a is the same as a_n += (1 - alpha_m / alpha_f) delta a, v_n += h (1 - gamma)
        delta a and q_n += h^2 (gamma - beta - 1/2) delta a with a~_n unchanged (Exudyn does not
        expose a~_n for writing). The changed (q_n, v_n) only enter this step's predictor; the
        outputs after the step are the state at its end."""
        d0, d1, d2, d3 = self._jump(self._cl, df)
        h = self._h_int
        ka, kv, kq = self._k_a, self._k_v * h, self._k_q * h * h
        a0, a1, a2, a3 = self._va.tolist()
        c, cd = self._cl, self._cdl
        self._va[:] = [a0 + ka * d0, a1 + ka * d1, a2 + ka * d2, a3 + ka * d3]
        self._vcd[:] = [cd[0] + kv * d0, cd[1] + kv * d1, cd[2] + kv * d2, cd[3] + kv * d3]
        self._vc[:] = [c[0] + kq * d0, c[1] + kq * d1, c[2] + kq * d2, c[3] + kq * d3]

    def close(self) -> None:
        if not self._closed:
            self._error_at_close = self.constraint_error()
            self._solver.FinalizeSolver(self.system.mbs, self._ss)
            self._closed = True
            self._vc = self._vcd = self._va = None    # no views into Exudyn after close

    def __enter__(self) -> WristStepper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- inputs ------------------------------------------------------------------------------
    def set_inputs(self, u: Sequence[float]) -> None:
        """The 8 inputs held over the next step, flat in the order of fmu_table.INPUTS:
        tau_exo[1..2] (N.m, actuator torques, clipped to +-torque_limit_nm), then
        tau_human[1..2], tau_tremor[1..2] and tau_dist[1..2] (N.m, generalized torques on
        (RUD, FE) that add to Eq. (1)'s right side: human u1, tremor and disturbance w,
        J_w = I)."""
        if len(u) != 8 or not math.isfinite(sum(u)):
            raise WristParameterError(
                "wrist plant: set_inputs needs 8 finite numbers (tau_exo[1..2], "
                f"tau_human[1..2], tau_tremor[1..2], tau_dist[1..2]), found {list(u)!r}")
        self.set_torques((u[2] + u[4] + u[6], u[3] + u[5] + u[7]), (u[0], u[1]))

    def set_torques(self, tau_q: Sequence[float], tau_exo: Sequence[float]) -> None:
        """Fast path of :meth:`set_inputs` (no checks): summed generalized torque (RUD, FE), N.m,
        and actuator torques (crank 1, crank 2), N.m."""
        lim, u = self._limit, self._u
        u[0], u[1] = float(tau_q[0]), float(tau_q[1])
        u[2] = min(max(float(tau_exo[0]), -lim), lim)
        u[3] = min(max(float(tau_exo[1]), -lim), lim)

    @property
    def applied_tau_exo(self) -> np.ndarray:
        """Actuator torques after the torque limit."""
        return np.array(self._u[2:])

    def _push_inputs(self) -> list[float] | None:
        """Give Exudyn the held inputs; the jump (FE, RUD, crank 1, crank 2), or None if they
        did not change. Only the trees whose torques changed are updated."""
        u, old = self._u, self._applied
        if old is None:
            old = [math.nan] * 4
        elif u == old:
            return None
        setp, trees = self._set_param, self._trees
        if u[0] != old[0] or u[1] != old[1]:
            setp(trees[0], "jointForceVector", [u[1], u[0]])
        if u[2] != old[2]:
            setp(trees[1], "jointForceVector", [u[2]])
        if u[3] != old[3]:
            setp(trees[2], "jointForceVector", [u[3]])
        self._applied = u.copy()
        return [u[1] - old[1], u[0] - old[0], u[2] - old[2], u[3] - old[3]]

    # -- time stepping -----------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Time of the current state, s (t0 + k h, not accumulated)."""
        return self._t0 + self._k * self._h

    def step(self, h: float) -> None:
        """Advance by one communication step h with the inputs held."""
        if not h > 0:
            raise WristSolverError(f"wrist plant: step size must be > 0 s, found {h}")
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
            raise WristSolverError("wrist plant: the stepper is closed")
        t_now = self._t0 + self._k * self._h
        if not t_end > t_now + 1e-12:
            raise WristSolverError(f"wrist plant: cannot advance from t = {t_now:.9g} s to "
                                   f"t = {t_end:.9g} s; the end must be later")
        jump = None if self._u == self._applied else self._push_inputs()
        if jump is not None and (self._full_restart or not self._started):
            self._restart(t_now)      # the first inputs always get consistent accelerations
            jump = None
        if t_end - t_now != self._span:
            self._set_internal_step(t_end - t_now)
        if jump is not None and self._shift:
            self._shift_accelerations(jump)
        self._ti.endTime = t_end      # both end times: see the class docstring
        self._it.endTime = t_end
        ok = self._solve(self._mbs, self._ss)
        self._started = True
        self._cl, self._cdl = cl, cdl = self._vc.tolist(), self._vcd.tolist()
        if not ok or not math.isfinite(sum(cl) + sum(cdl)):
            raise WristSolverError(
                f"wrist plant: Exudyn failed to advance from t = {t_now:.9g} s to "
                f"t = {t_end:.9g} s (Newton did not converge or the state is not finite; "
                f"state c = {cl}, inputs tau_q = {self._u[:2]}, tau_exo = {self._u[2:]}). "
                "Smaller steps (StepperSettings.max_step_s) or smaller torques may help")

    def _set_internal_step(self, span: float) -> None:
        self._span = span
        max_step = self.settings.max_step_s
        n_int = max(1, math.ceil(span / max_step - 1e-9))
        # the exact max_step when it divides the span: bit-identical to SolveDynamic
        exact = abs(n_int * max_step - span) <= 1e-12 * span
        self._h_int = max_step if exact else span / n_int
        self._it.maxStepSize = self._h_int

    # -- outputs -----------------------------------------------------------------------------
    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Exudyn coordinates c = (q_FE, q_RUD, theta_1, theta_2) and their rates (copies)."""
        return np.array(self._cl), np.array(self._cdl)

    def coordinate_lists(self) -> tuple[list[float], list[float]]:
        """:meth:`coordinates` as lists (the FMU's fast path; do not modify them)."""
        return self._cl, self._cdl

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q (RUD, FE) rad, qd rad/s, theta rad, theta_dot rad/s."""
        c, cd = self._cl, self._cdl
        return (np.array((c[1], c[0])), np.array((cd[1], cd[0])), np.array(c[2:]),
                np.array(cd[2:]))

    def outputs(self) -> list[float]:
        """q, qd, theta, thetad and the loop-closure residual, flat in fmu_table.OUTPUTS order
        (the FMU's outputs)."""
        c, cd = self._cl, self._cdl
        return [c[1], c[0], cd[1], cd[0], c[2], c[3], cd[2], cd[3], self.constraint_error()]

    def constraint_error(self) -> float:
        """max_i | |C_i - B_i| - L_i | in m: the loop-closure residual.

        After a step it is the algebraic part of Exudyn's last Newton residual (the distance
        constraints g_i = |C_i - B_i| - L_i at the final state, unscaled); before the first
        step it is computed from the connectors' outputs."""
        if self._closed:
            return self._error_at_close
        if self._started:
            r = self._solver.GetSystemResidual().tolist()
            return max(abs(r[4]), abs(r[5]))
        return self.constraint_error_from_outputs()

    def constraint_error_from_outputs(self) -> float:
        """:meth:`constraint_error` from Exudyn's connector outputs (slower; for checks)."""
        mbs, s = self.system.mbs, self.system
        dist = self._exu.OutputVariableType.Distance
        return max(abs(float(mbs.GetObjectOutput(c, dist)) - length)
                   for c, length in zip(s.couplers, s.coupler_lengths))

    @property
    def solver(self) -> Any:
        """The running Exudyn solver (for checks against the reduced model: its mass matrix and
        constraint Jacobian; tests/plant/wrist_probes.py)."""
        return self._solver


def _vec2(v: Sequence[float] | float, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise WristParameterError(f"wrist plant: {name} must be 2 finite numbers (RUD, FE or "
                                  f"crank 1, crank 2), found {v!r}")
    return a
