"""Paper B's MPC in the safe region, Eq. (9)-(13) with the readings of PAPER_B.md §1 and §4.4,
and the 250 Hz planner block around it.

Problem (solved every ``dt_mpc_s``, default 20 ms, horizon N_p = 25)
-----------------------------------------------------------------------
State ``x = [s, q_d, v_d]`` (2n + 1), input ``u_a`` = acceleration of q_d (n), Eq. (10):

* ``s_(i+1) = s_i + dt g^T v_i + d_s`` -- Eq. (9) with q' replaced by q_d' (Eq. (11));
  ``g = ds/dq`` from the grader, ``d_s = (ds/dtau_o)^T tau_o' dt`` the optional term of
  PAPER_B.md §1 (11) (0 unless ``use_tau_rate``);
* ``q_(i+1) = q_i + dt v_i``, ``v_(i+1) = v_i + dt u_i`` (Eq. (11)-(12), B read as
  ``[0; 0; I dt]``);
* cost Eq. (13), reading (a): ``sum_(i=1..N) Q_s s_i^2 + |y_i - y_ref,i|^2_(Q_y)
  + sum_(i=0..N-1) |u_i|^2_R + rho sum eps_i`` with ``x_ri = [0, y_ref,i]``, y_ref = the ProMP
  mean [q; qd] at the step's time (reading (b), (c)); written ``Q_s s^2 + y^T Q_y y - 2 WY^T y``
  with ``WY = Q_y Y_ref`` premultiplied in numpy (PAPER_B.md §4.4), the constant dropped;
* constraints, reading (d): ``q_min <= q_i <= q_max``, ``|v_i| <= v_max`` (i = 1..N),
  ``|u_i| <= a_max``, ``s_i <= s_safe + eps_i``, ``eps_i >= 0``; ``x_0`` = [measured s, the
  planner's own q_d, v_d], so the plan never jumps.

Three solvers of the same QP (``solver``):

* ``"cvxpy"``: Parameters x0, g, d_s, WY, s_safe built once (DPP), Clarabel; the oracle.
* ``"clarabel"``: :mod:`planners._mpc_qp` hands Clarabel the sparse data directly and overwrites
  only what changes per solve (no canonicalization).
* ``"fast"`` (default): the same data solved by a structured interior-point method with a
  Riccati recursion, finished by an active-set polish that is kept only when it meets the QP's
  KKT conditions, compiled by numba (:mod:`planners._mpc_ipm`); "clarabel" when numba does
  not import (logged once). The kernel compiles when the first "fast" SafeMPC of a process is
  built (about 30 s with an empty numba cache, then loaded from ``planners/__pycache__`` in
  under a second), never inside a solve.

Accuracy: R = 1e-2 against Q = 1e3 makes the cost flat along U, so a solver stopped on a gap
of ``tol`` (relative to a cost of order 1e5) may leave U off by up to 0.1 rad/s^2 on an
episode's solves (measured: the interior point alone at 1e-8; Clarabel at 1e-13 is 2e-4 off).
The polished "fast" solution is the QP's exact solution to about 1e-11. Tests hold all three
together to 1e-6 in U at tight tolerances on random problems, and "fast" at its default
tolerance to an exact active-set KKT solve of QPs recorded in the closed-loop episode;
``benchmarks/bench_paper_b.py`` prints the solve times and the closed-loop iteration counts.
A solve that fails (infeasible, iteration limit, non-finite input) returns ``ok = False`` with
the status; it never raises.

Defaults (A, PAPER_B.md §4.4): dt 20 ms, N_p 25, Q = diag(10, 1e3 I, 10 I), R = 1e-2 I,
rho = 1e3, a_max = 5 rad/s^2. Changed with a reason: ``v_max`` = 1.5 rad/s instead of 1 (the
§4.2 task's elbow peaks at 1.09 rad/s, so 1 rad/s would clip the healthy plan); ``s_safe`` = 3.0
(between the healthy 99th percentile 2.5 and the w(s) transition at 3.49, Eq. (17)); range of
motion J1 [-30, 120] deg, J2 [-45, 150] deg, J4 [-10, 145] deg (the paper gives none).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Literal

import cvxpy as cp
import numpy as np
from pydantic import Field, ValidationInfo, field_validator, model_validator

from cosim import kernels
from cosim.block import Block, BlockParams, Input, Output, file_path, tunable
from cosim.errors import ExocosimError
from planners._mpc_qp import OK_STATUSES, ClarabelQP, QPData, RiccatiQP
from planners.promp import ProMP

__all__ = ["MPCError", "MPCResult", "MPCSettings", "SafeMPC", "SafeMPCPlanner"]

log = logging.getLogger(__name__)
_DEG = math.pi / 180.0
_IPM_KERNELS = "planners._mpc_ipm"
Scalars = float | list[float]


class MPCError(ExocosimError, ValueError):
    """Bad MPC settings or call arguments (sizes); the message names the field."""


class MPCSettings(BlockParams):
    """Sizes, weights and bounds of the MPC (units in the names; SI)."""

    n: int = Field(3, ge=1, description="number of joints")
    dt_mpc_s: float = Field(0.02, gt=0, description="MPC step dt of Eq. (9)-(12)")
    horizon: int = Field(25, ge=1, description="prediction horizon N_p of Eq. (13)")
    q_s_weight: float = Field(10.0, ge=0, description="Q entry of s (Eq. (13))")
    q_pos_weight: Scalars = Field(1e3, description="Q entries of q_d (scalar or per joint)")
    q_vel_weight: Scalars = Field(10.0, description="Q entries of q_d' (scalar or per joint)")
    r_weight: Scalars = Field(1e-2, description="R entries (scalar or per joint), > 0")
    slack_weight: float = Field(1e3, gt=0, description="rho: cost per unit of s above s_safe")
    q_min_rad: list[float] = Field([-30 * _DEG, -45 * _DEG, -10 * _DEG],
                                   description="range of motion, lower (per joint)")
    q_max_rad: list[float] = Field([120 * _DEG, 150 * _DEG, 145 * _DEG],
                                   description="range of motion, upper (per joint)")
    v_max_rad_s: Scalars = Field(1.5, description="|q_d'| bound (scalar or per joint)")
    a_max_rad_s2: Scalars = Field(5.0, description="|u_a| = |q_d''| bound")
    s_safe: float = Field(3.0, description="score bound of the safe region (soft)")
    solver: Literal["fast", "clarabel", "cvxpy"] = Field(
        "fast", description="fast: the Riccati interior-point kernel (numba; Clarabel when "
        "numba is missing); clarabel: Clarabel on the same data; cvxpy: the oracle")
    tol: float = Field(1e-8, gt=0, description="Clarabel's gap and feasibility tolerances")

    @model_validator(mode="after")
    def _per_joint(self) -> MPCSettings:
        positive = ("r_weight", "v_max_rad_s", "a_max_rad_s2")
        for name in ("q_pos_weight", "q_vel_weight", "r_weight", "v_max_rad_s",
                     "a_max_rad_s2", "q_min_rad", "q_max_rad"):
            v = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            sizes = (self.n,) if name in ("q_min_rad", "q_max_rad") else (1, self.n)
            if v.size not in sizes or not np.isfinite(v).all():
                what = f"{self.n} finite values" if len(sizes) == 1 else \
                    f"a number or {self.n} finite values"
                raise ValueError(f"{name}: expected {what} (one per joint), found "
                                 f"{getattr(self, name)!r}")
            if name in positive and (v <= 0).any():
                raise ValueError(f"{name} must be > 0, found {v}")
            if name.endswith("weight") and (v < 0).any():
                raise ValueError(f"{name} must be >= 0, found {v}")
        if (np.asarray(self.q_min_rad) >= np.asarray(self.q_max_rad)).any():
            raise ValueError(f"q_min_rad must lie below q_max_rad joint by joint, found "
                             f"{self.q_min_rad} and {self.q_max_rad}")
        return self

    def per_joint(self, name: str) -> np.ndarray:
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (self.n,)).copy()

    def clarabel_settings(self) -> dict:
        return {"tol_gap_abs": self.tol, "tol_gap_rel": self.tol, "tol_feas": self.tol}


@dataclass
class MPCResult:
    """One solve: ``ok``, the solver status, the first input ``u0`` (n, rad/s^2), the planned
    inputs U (n, N), states X (2n+1, N+1, with x_0) and slacks (N), the solve time, and the
    cost of Eq. (13) at the solution (the constant y_ref^T Q_y y_ref included)."""

    ok: bool
    status: str
    u0: np.ndarray
    U: np.ndarray | None = None
    X: np.ndarray | None = None
    eps: np.ndarray | None = None
    solve_time_s: float = 0.0
    cost: float = float("nan")
    #: solver iterations; "fast" also counts the factorizations of its polish
    iterations: int = 0
    polishes: int = 0


class SafeMPC:
    """The MPC of Eq. (10)-(13) for the settings' ``solver`` ("fast", "clarabel" or "cvxpy").

    ``solve(x0, g, y_ref, d_s=0, s_safe=None)``: x0 = [s, q_d, v_d] (2n+1), g = ds/dq (n),
    y_ref = [q_ref; v_ref] at steps 1..N (2n, N). The cvxpy problem (:attr:`problem`) is built
    in the constructor when the solver is "cvxpy", on first use otherwise.

    ``trace``: None, or a list to which every solve appends its inputs and what it took
    (``x0, g, y_ref, d_s, s_safe, status, iterations, polishes, solve_time_s``), so that a
    closed-loop run's solves can be counted and replayed (benchmarks/bench_paper_b.py).
    """

    def __init__(self, settings: MPCSettings | None = None, **overrides):
        base = {} if settings is None else {k: v for k, v in settings.model_dump().items()
                                            if k in MPCSettings.model_fields}
        self.settings = st = MPCSettings(**{**base, **overrides})
        self.n, self.N, self.dt = st.n, st.horizon, st.dt_mpc_s
        self.w_state = np.concatenate([[st.q_s_weight], st.per_joint("q_pos_weight"),
                                       st.per_joint("q_vel_weight")])
        self.w_input = st.per_joint("r_weight")
        self.q_min, self.q_max = st.per_joint("q_min_rad"), st.per_joint("q_max_rad")
        self.v_max, self.a_max = st.per_joint("v_max_rad_s"), st.per_joint("a_max_rad_s2")
        self._wy = self.w_state[1:, None]                     # Q_y (diagonal) for WY = Q_y Y
        self._problem: cp.Problem | None = None
        self._qp: dict[str, ClarabelQP | RiccatiQP] = {}
        self.trace: list[dict] | None = None
        if st.solver == "cvxpy":
            self._build_cvxpy()
        else:
            self._qp_solver(st.solver)

    def _qp_solver(self, name: str) -> ClarabelQP | RiccatiQP:
        """The solver of the QPData for "fast" or "clarabel", built on first use."""
        if name not in self._qp:
            st = self.settings
            data = QPData(self.n, self.N, self.dt, self.w_state, self.w_input,
                          st.slack_weight, self.q_min, self.q_max, self.v_max, self.a_max)
            kernel = None
            if name == "fast":
                kernel = kernels.resolve_backend("auto", _IPM_KERNELS, "SafeMPC",
                                                 reference="clarabel", prepare=_warm_up)
            if kernel is None:
                self._qp[name] = ClarabelQP(data, st.clarabel_settings())
            else:
                self._qp[name] = RiccatiQP(data, kernel, st.tol)
        return self._qp[name]

    def __reduce__(self):
        """Copies and pickles rebuild the problem from the settings (solver objects and cvxpy
        problems are not copied; they hold no state between solves)."""
        return (_rebuild_mpc, (self.settings.model_dump(),))

    # -- the cvxpy problem (DPP, built once) ---------------------------------------------------
    @property
    def problem(self) -> cp.Problem:
        if self._problem is None:
            self._build_cvxpy()
        return self._problem

    def _build_cvxpy(self) -> None:
        n, N, dt = self.n, self.N, self.dt
        nx = 2 * n + 1
        X = cp.Variable((nx, N + 1), name="X")
        U = cp.Variable((n, N), name="U")
        eps = cp.Variable(N, nonneg=True, name="eps")
        self.p_x0 = cp.Parameter(nx, name="x0")
        self.p_g = cp.Parameter(n, name="g")
        self.p_ds = cp.Parameter(name="d_s")
        self.p_WY = cp.Parameter((2 * n, N), name="WY")
        self.p_s_safe = cp.Parameter(name="s_safe")
        s, q, v = X[0, :], X[1:1 + n, :], X[1 + n:, :]
        cons = [X[:, 0] == self.p_x0,
                s[1:] == s[:-1] + dt * (self.p_g @ v[:, :-1]) + self.p_ds,   # Eq. (9), (11)
                q[:, 1:] == q[:, :-1] + dt * v[:, :-1],                      # Eq. (11)
                v[:, 1:] == v[:, :-1] + dt * U,                              # Eq. (12) read
                q[:, 1:] >= self.q_min[:, None], q[:, 1:] <= self.q_max[:, None],
                cp.abs(v[:, 1:]) <= self.v_max[:, None],
                cp.abs(U) <= self.a_max[:, None],
                s[1:] <= self.p_s_safe + eps]                                # (13)(d), soft
        w = np.sqrt(self.w_state)[:, None]
        cost = (cp.sum_squares(cp.multiply(w, X[:, 1:]))                     # Eq. (13)
                - 2 * cp.sum(cp.multiply(self.p_WY, X[1:, 1:]))
                + cp.sum_squares(cp.multiply(np.sqrt(self.w_input)[:, None], U))
                + self.settings.slack_weight * cp.sum(eps))
        self._problem = cp.Problem(cp.Minimize(cost), cons)
        self._vars = (X, U, eps)

    # -- solving -------------------------------------------------------------------------------
    def solve(self, x0: np.ndarray, g: np.ndarray, y_ref: np.ndarray, d_s: float = 0.0,
              s_safe: float | None = None, solver: str | None = None) -> MPCResult:
        """Solve with the settings' solver (or ``solver``); never raises for a failed solve."""
        n, N = self.n, self.N
        x0, g, y_ref = (np.asarray(a, dtype=float) for a in (x0, g, y_ref))
        if x0.shape != (2 * n + 1,) or g.shape != (n,) or y_ref.shape != (2 * n, N):
            raise MPCError(f"SafeMPC.solve: expected x0 ({2 * n + 1},), g ({n},), y_ref "
                           f"({2 * n}, {N}); found {x0.shape}, {g.shape}, {y_ref.shape}")
        s_safe = self.settings.s_safe if s_safe is None else float(s_safe)
        d_s = float(d_s)
        zero = np.zeros(n)
        if not (np.isfinite(x0).all() and np.isfinite(g).all() and np.isfinite(y_ref).all()
                and math.isfinite(d_s) and math.isfinite(s_safe)):
            bad = [name for name, a in (("x0", x0), ("g", g), ("y_ref", y_ref), ("d_s", d_s),
                                        ("s_safe", s_safe)) if not np.isfinite(a).all()]
            return MPCResult(False, f"non-finite input: {', '.join(bad)}", zero)
        WY = self._wy * y_ref
        t0 = time.perf_counter()
        name = solver or self.settings.solver
        if name == "cvxpy":
            res = self._solve_cvxpy(x0, g, d_s, WY, s_safe)
        else:
            qp = self._qp_solver(name)
            status, z = qp.solve(x0, g, d_s, WY, s_safe)
            if z is None:
                res = MPCResult(False, status, zero)
            else:
                X, U, eps = qp.data.unpack(z, x0)
                res = MPCResult(True, status, U[:, 0].copy(), U, X, eps)
            res.iterations, res.polishes = qp.iterations, qp.polishes
        res.solve_time_s = time.perf_counter() - t0
        if res.ok:
            res.cost = self.cost(res.X, res.U, res.eps, y_ref)
        if self.trace is not None:
            self.trace.append(dict(x0=x0.copy(), g=g.copy(), y_ref=y_ref.copy(), d_s=d_s,
                                   s_safe=s_safe, status=res.status, iterations=res.iterations,
                                   polishes=res.polishes, solve_time_s=res.solve_time_s))
        return res

    def cost(self, X: np.ndarray, U: np.ndarray, eps: np.ndarray, y_ref: np.ndarray) -> float:
        """Eq. (13) with the readings of the module docstring, for a plan X, U, eps."""
        e = X[:, 1:].copy()
        e[1:] -= y_ref
        return float(np.sum(self.w_state[:, None] * e * e)
                     + np.sum(self.w_input[:, None] * U * U)
                     + self.settings.slack_weight * np.sum(eps))

    def _solve_cvxpy(self, x0, g, d_s, WY, s_safe) -> MPCResult:  # noqa: ANN001
        prob = self.problem
        self.p_x0.value, self.p_g.value, self.p_ds.value = x0, g, d_s
        self.p_WY.value, self.p_s_safe.value = WY, s_safe
        zero = np.zeros(self.n)
        try:
            prob.solve(solver=cp.CLARABEL, **self.settings.clarabel_settings())
        except cp.error.SolverError as exc:
            return MPCResult(False, f"solver error: {exc}", zero)
        if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return MPCResult(False, prob.status, zero)
        X, U, eps = (v.value.copy() for v in self._vars)
        return MPCResult(True, OK_STATUSES[prob.status == cp.OPTIMAL_INACCURATE], U[:, 0].copy(),
                         U, X, eps, iterations=int(prob.solver_stats.num_iters or 0))


def _warm_up(module) -> None:  # noqa: ANN001 - the kernel module
    """Compile the Riccati kernel (or load it from numba's cache) with the argument types of
    the real calls, on a one-joint, two-step problem: once per process, at construction."""
    data = QPData(1, 2, 0.02, np.ones(3), np.ones(1), 1.0, -np.ones(1), np.ones(1),
                  np.ones(1), np.ones(1))
    RiccatiQP(data, module, 1e-8).solve(np.zeros(3), np.zeros(1), 0.0, np.zeros((2, 2)), 1.0)


def _rebuild_mpc(settings: dict) -> SafeMPC:
    return SafeMPC(MPCSettings(**settings))


class SafeMPCPlannerParams(MPCSettings):
    promp_file: str = Field(description="trained ProMP .npz (ProMP.save)")
    duration_s: float = Field(6.0, gt=0, description="playback duration T of the ProMP")
    start_s: float = Field(0.0, ge=0, description="start of the motion; start pose before")
    repeat: bool = tunable(False, description="repeat the motion every T (else hold the end)")
    mpc: bool = tunable(True, description="False: output the plain ProMP mean (Eq. (7))")
    s_safe: float = tunable(3.0, description="score bound of the safe region (soft)")
    use_tau_rate: bool = tunable(False, description="add d_s = (ds/dtau)^T tau_o' dt "
                                 "(Eq. (11))")
    band_sigma: float | None = tunable(None, description="the safe region: q_d kept within "
                                       "the ProMP mean +- band_sigma std (None: no band)")
    wearer_stiffness_nm_per_rad: Scalars | None = Field(
        None, description="None: Eq. (11) as printed (the tau_o' term of Eq. (9) dropped); a "
        "number (or one per joint): tau_o' kept, closed through a wearer of that stiffness, "
        "tau_o' ~ K_h q' (see the class docstring)")
    fallback_omega_rad_s: float = tunable(10.0, gt=0, description="after a failed solve: "
                                          "critically damped return to the ProMP mean")

    @field_validator("promp_file")
    @classmethod
    def _exists(cls, v: str, info: ValidationInfo) -> str:
        return file_path(v, info, "ProMP")


class SafeMPCPlanner(Block):
    """ProMP mean adjusted by :class:`SafeMPC` (paper B Eq. (7), (9)-(13)), 250 Hz.

    Inputs: ``s`` (1), ``ds_dq[n]`` (1/rad), ``ds_dtau[n]`` (1/(N.m)), ``tau_o[n]`` (N.m; only
    with ``use_tau_rate``). Outputs: ``q_d[n]`` (rad), ``qd_d[n]`` (rad/s), ``qdd_d[n]``
    (rad/s2), ``phase`` (z in [0, 1]), ``mpc_ok`` (1 when the last solve succeeded),
    ``mpc_fail_count``.

    The score's rate (Eq. (9)) has a tau_o term that Eq. (11) drops. Dropped, the MPC lowers s
    only by moving q to where the measured torque would be healthy; with a wearer pushing
    against the robot that is further into the push (the robot carries tau_o = g + M qdd -
    tau_e), so the interaction grows from repetition to repetition (measured: the
    individualization loop diverges). ``wearer_stiffness_nm_per_rad`` keeps the term, closed
    through an assumed wearer stiffness K_h: moving the plan by dq changes tau_e by -K_h dq and
    so tau_o by +K_h dq, and the MPC's gradient becomes g = ds/dq + K_h ds/dtau_o. The MPC is
    otherwise Eq. (10)-(13) unchanged.

    Timing: every ``dt_mpc_s`` (a multiple of the block period) the MPC is solved from
    x0 = [s, q_d, qd_d] with the ProMP mean at t + i dt as reference; the first input is
    held until the next solve and integrated exactly at the block rate
    (``q += qd h + u h^2 / 2``, ``qd += u h``), so q_d and qd_d never jump and qdd_d = u. A
    failed solve is logged and counted; until the next solve
    ``u = qdd_ref + w^2 (q_ref - q_d) + 2 w (qd_ref - qd_d)`` (clipped to a_max) brings the
    plan back to the ProMP mean without a jump. Before ``start_s`` the start pose is held
    (qd = qdd = 0); after the end (``repeat`` off) the reference is the end pose at rest.
    With ``mpc`` off the outputs are exactly the ProMP mean (Eq. (7)); with ``repeat`` that
    mean restarts at every period, so q_d steps by mean(z=1) - mean(z=0) there (with the MPC
    on, the plan absorbs the step smoothly).
    """

    Params = SafeMPCPlannerParams
    period_s = 0.004

    @classmethod
    def ports(cls, p: SafeMPCPlannerParams) -> list:
        n = p.n
        return [Input("s", 1, "1", description="anomaly score (Eq. (8))"),
                Input("ds_dq", n, "1/rad", description="ds/dq (Eq. (9))"),
                Input("ds_dtau", n, "1/(N.m)", description="ds/dtau_o (Eq. (9))"),
                Input("tau_o", n, "N.m", description="SEA output torque"),
                Output("q_d", n, "rad", description="planned position"),
                Output("qd_d", n, "rad/s", description="planned velocity"),
                Output("qdd_d", n, "rad/s2", description="u_a (Eq. (10))"),
                Output("phase", 1, "1", description="z = t / T"),
                Output("mpc_ok", 1, "1", start=1.0,
                       description="1 when the last solve succeeded"),
                Output("mpc_fail_count", 1, "1", description="failed solves so far")]

    @classmethod
    def check(cls, p: SafeMPCPlannerParams, period_s: float) -> None:
        ratio = p.dt_mpc_s / period_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise MPCError(f"SafeMPCPlanner: dt_mpc_s = {p.dt_mpc_s} s must be a whole "
                           f"multiple of the block period {period_s} s")

    def setup(self) -> None:
        p, n = self.p, self.p.n
        i, o = self.inputs, self.outputs
        self.s, self.ds_dq, self.ds_dtau, self.tau_o = (i["s"], i["ds_dq"], i["ds_dtau"],
                                                        i["tau_o"])
        self.q_d, self.qd_d, self.qdd_d = o["q_d"], o["qd_d"], o["qdd_d"]
        self.phase, self.mpc_ok, self.mpc_fail_count = (o["phase"], o["mpc_ok"],
                                                        o["mpc_fail_count"])
        self.promp = ProMP.load(p.promp_file)
        if self.promp.n != n:
            raise MPCError(f"SafeMPCPlanner: ProMP file '{p.promp_file}' has "
                           f"{self.promp.n} joints, the block has n = {n}")
        self.every = int(round(p.dt_mpc_s / self.period_s))
        self.mpc = SafeMPC(p)
        self._offsets = p.dt_mpc_s * np.arange(1, p.horizon + 1)
        self._y_ref = np.zeros((2 * n, p.horizon))
        # the ProMP's mean and position std on a fine phase grid, for the band (interpolated
        # per step: evaluating the basis every step costs about 0.5 ms), with np.interp's
        # slopes, so that _band_row gives np.interp's values bit for bit at a ninth of the cost
        self._band_z = np.linspace(0.0, 1.0, 2001)
        tr = self.promp.trajectory(self._band_z, p.duration_s)
        self._band = np.concatenate([tr["q"], tr["qd"], tr["q_std"]], axis=1).T.copy()
        self._band_slope = ((self._band[:, 1:] - self._band[:, :-1])
                            / (self._band_z[1:] - self._band_z[:-1]))
        # before the start the reference is the start pose at rest, the same every step
        self._at_rest = self._reference(np.array([p.start_s - 1.0]))
        self._k_h = (None if p.wearer_stiffness_nm_per_rad is None else
                     np.broadcast_to(np.asarray(p.wearer_stiffness_nm_per_rad, dtype=float),
                                     (n,)).copy())

    def reset(self) -> None:
        super().reset()
        q0, _, _ = self.promp.mean(np.array([0.0]), self.p.duration_s)
        self.x_q = q0[0].copy()
        self.x_v = np.zeros(self.p.n)
        self.u = np.zeros(self.p.n)
        self.k = 0
        self.fails = 0
        self.failed = False
        self.last_result: MPCResult | None = None
        self._tau_prev: np.ndarray | None = None

    # -- the reference -------------------------------------------------------------------------
    def _phase(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Phase and a mask 'moving' (False before the start and after the end)."""
        T = self.p.duration_s
        e = np.asarray(t, dtype=float) - self.p.start_s
        if self.p.repeat:
            z = np.where(e < 0, 0.0, np.mod(e, T) / T)
            return z, e >= 0
        return np.clip(e / T, 0.0, 1.0), (e >= 0) & (e <= T)

    def _phase_at(self, t: float) -> tuple[float, bool]:
        """:meth:`_phase` at one time, in Python floats (the same values bit for bit: np.mod
        and np.clip round as ``%``, ``>`` and ``<`` here)."""
        T = self.p.duration_s
        e = t - self.p.start_s
        if self.p.repeat:
            return (0.0 if e < 0 else (e % T) / T), e >= 0
        z = e / T
        z = z if z > 0.0 else 0.0
        return (z if z < 1.0 else 1.0), 0 <= e <= T

    def _band_row(self, z: float) -> np.ndarray:
        """np.interp(z, _band_z, row) for every row of the band (numpy's own formula)."""
        zs = self._band_z
        last = zs.size - 1
        j = min(int(z * last), last)
        while j < last and zs[j + 1] <= z:
            j += 1
        while j > 0 and zs[j] > z:
            j -= 1
        if j == last or zs[j] == z:
            return self._band[:, j].copy()
        return self._band_slope[:, j] * (z - zs[j]) + self._band[:, j]

    def _reference(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z, moving = self._phase(t)
        q, qd, qdd = self.promp.mean(z, self.p.duration_s)
        qd[~moving] = 0.0
        qdd[~moving] = 0.0
        return q, qd, qdd

    # -- step ----------------------------------------------------------------------------------
    def step(self, t: float) -> None:
        p = self.p
        started = t >= p.start_s - 1e-12
        self.phase.v[0] = self._phase_at(t)[0]
        if not p.mpc or not started:
            q, qd, qdd = self._reference(np.array([t])) if started else self._at_rest
            self.x_q[:], self.x_v[:] = q[0], qd[0]
            self.q_d.v[:], self.qd_d.v[:], self.qdd_d.v[:] = q[0], qd[0], qdd[0]
            self.k = 0
            return
        if self.k % self.every == 0:
            self._solve(t)
        if self.failed:
            self.u = self._fallback(t)
        self.q_d.v[:], self.qd_d.v[:], self.qdd_d.v[:] = self.x_q, self.x_v, self.u
        h = self.period_s
        self.x_q += self.x_v * h + 0.5 * h * h * self.u
        self.x_v += self.u * h
        if p.band_sigma is not None:
            self._keep_in_band(t + h)
        self.k += 1

    def _keep_in_band(self, t: float) -> None:
        """The safe region (PAPER_B.md Sec. 4.4, "dynamic safety region"): the plan stays
        within the ProMP mean +- band_sigma std at its phase. The linear score model of
        Eq. (9) extrapolates without bound, and the MPC's slack makes any reduction of s worth
        a large move, so without the band the plan runs to the range limits on a wearer whose
        score stays high. Where the band clips q_d, q_d' follows the reference there."""
        n = self.p.n
        z, moving = self._phase_at(t)
        row = self._band_row(z)
        q, qd, half = row[:n], row[n:2 * n] * moving, self.p.band_sigma * row[2 * n:]
        lo, hi = q - half, q + half
        out = (self.x_q < lo) | (self.x_q > hi)
        if out.any():
            self.x_q[:] = np.clip(self.x_q, lo, hi)
            self.x_v[out] = qd[out]

    def _solve(self, t: float) -> None:
        p, n = self.p, self.p.n
        q, qd, _ = self._reference(t + self._offsets)
        self._y_ref[:n], self._y_ref[n:] = q.T, qd.T
        d_s = 0.0
        if p.use_tau_rate:
            tau = self.tau_o.v.copy()
            if self._tau_prev is not None:
                d_s = float(self.ds_dtau.v @ (tau - self._tau_prev))  # (ds/dtau)^T tau' dt
            self._tau_prev = tau
        x0 = np.concatenate([self.s.v, self.x_q, self.x_v])
        g = self.ds_dq.v if self._k_h is None else self.ds_dq.v + self._k_h * self.ds_dtau.v
        res = self.mpc.solve(x0, g, self._y_ref, d_s, s_safe=p.s_safe)
        self.last_result = res
        self.failed = not res.ok
        if res.ok:
            self.u = res.u0
        else:
            self.fails += 1
            if self.fails == 1 or self.fails % 100 == 0:
                log.warning("SafeMPCPlanner at t = %.6g s: MPC solve failed (%s), failure %d; "
                            "returning to the ProMP reference", t, res.status, self.fails)
        self.mpc_ok.v[0] = 1.0 if res.ok else 0.0
        self.mpc_fail_count.v[0] = self.fails

    def _fallback(self, t: float) -> np.ndarray:
        q, qd, qdd = self._reference(np.array([t]))
        w = self.p.fallback_omega_rad_s
        u = qdd[0] + w * w * (q[0] - self.x_q) + 2 * w * (qd[0] - self.x_v)
        return np.clip(u, -self.mpc.a_max, self.mpc.a_max)
