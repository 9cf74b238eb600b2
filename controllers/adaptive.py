"""The exoskeleton's adaptive controller of paper A, Eq. (11)-(13), with the interaction
estimate of Eq. (24)-(26) and, optionally, BMFLC tremor compensation through Eq. (11b).

Control law (generalized coordinates q, reference r = r2 from the planner)::

    eps  = q - r,  zeta = rd - K1 eps,  xi = eps_d + K1 eps            Eq. (3), (12b)
    u_f  = M0 zeta_d + C0 zeta + h0,    zeta_d = rdd - K1 eps_d       Eq. (12a)
    u_b  = -R xi                                                      Eq. (12a)
    u2   = J_p^T p_tilde_hat + u_f + u_b  (+ u_bmflc)                 Eq. (11a)
    d/dt p_tilde_hat = -Gamma^-1 J_p xi                               Eq. (11b)
    J_ue^T u_e = u2  (least squares, minimum-norm when n_u > n_q)     Eq. (2)

Known model versus uncertain parameters
---------------------------------------
The *known model* is the object named by ``model`` (a :class:`plant.model.RigidBodyModel`,
built with ``model_params``). Its M, C and h are M0, C0 and h0 of Eq. (12a); its parameter vector
``p_known = model.parameters()`` is what the controller believes. The true plant may differ:
its parameters are ``p_true = p_known + p_tilde`` in the *same* regressor J_p (the regressor is
structural: it must not depend on the parameter values), so Eq. (13) holds with
``J_p^T p_tilde + u_f = M zeta_d + C zeta + h``. The controller estimates ``p_tilde``, starting
from ``p0`` (``"zero"``: "the known model is right"). The output ``p_hat`` is the full estimate
``p_known + p_tilde_hat``, directly comparable with the true plant's parameters.

* Model-based PD (paper A, Fig. 3a-b; "Eq. (11) without the adaptive term"): give the true
  model as ``model`` and ``Gamma_inv: 0`` (or ``adapt: false``): then
  ``u2 = M zeta_d + C zeta + h - R xi`` exactly.
* Eq. (11b) is integrated by forward Euler at the block period T: the torque of step k uses
  ``p_tilde_hat_k``, then ``p_tilde_hat_{k+1} = p_tilde_hat_k - T Gamma^-1 J_p,k xi_k``.

The feedback gain R
-------------------
``R_inv`` is the paper's parameter (Eq. (49b): R^-1 = 0.0625 I), so by default R = 16 I in
``u_b = -R xi``. ``R`` gives the gain directly instead. Caution: the paper calls
R^-1 = 0.25 I "a larger control gain" than the default 0.0625 I (Fig. 3a-b), which reads as if
the number listed as R^-1 were the gain itself; and on a wrist with inertia of a few 1e-3
kg.m^2, R = 16 at T = 4 ms makes the sampled loop unstable (pole 1 - T R / M far below -1),
while ``R: 0.0625`` tracks. Choose per plant; the default follows Eq. (49) literally.
Likewise Gamma^-1 = I (Eq. (49b)) depends on how p is parameterised: with the 24 parameters of
plant.wrist.reduced.WristModel and ``R: 0.0625`` it diverges within 0.1 s at T = 4 ms, while
``Gamma_inv: 0.1`` is stable.

Interaction estimate, Eq. (24)-(26)
-----------------------------------
``z_delta`` (Eq. (25)) is computed every step from the (filtered) inputs::

    z_delta_k = K1 eps_d_k + M2^-1 C2 xi_k + M2^-1 R xi_k

M2 and C2 are the exoskeleton subsystem of Eq. (16b), a design choice; by default (``M2:
known``) M2 = M0 and C2 = C0 of the known model, with ``M2: estimated`` the adapted model
M0 + dM(p_tilde_hat). The printed Eq. (25) reads ``K1 eps`` where this module uses
``K1 eps_d``: the derivation from Eq. (16b) and (18) (qdd - zeta_d = qdd - rdd + K1 eps_d) gives
``eps_d``, and ``K1 eps`` has units rad/s where the other terms have rad/s^2; the dot was very
likely lost in print. ``z_delta_form: printed`` reproduces the printed form for comparison.

``delta_k = qdd_k - gamma_k + z_delta_k`` (Eq. (24)) with gamma_k = the ``rdd`` input and
``qdd_k = c_s^2 (q_{k+1} - 2 q_k + q_{k-1})`` (Eq. (26), c_s = 1/T) needs q at k+1, so the
``delta`` output of step k+1 is delta_k: it is one controller sample late, and zero for the first
two steps.

BMFLC through Eq. (11b)
-----------------------
With ``bmflc: true``, J_p gets, per joint j and per frequency f_r of the band, the columns
``sin(2 pi f_r t) e_j`` and ``cos(2 pi f_r t) e_j``; their amplitudes are adapted by Eq. (11b)
with the gain ``Gamma_bmflc_inv`` (g, N.m/rad per line) and give the generalized torque
``u_bmflc`` that cancels the tremor torque (the tremor is an uncertain part of h, Asm. 2);
:class:`controllers.bmflc.HarmonicCompensator` holds them, with leakage
(``bmflc_leakage_per_s``) and an optional band-pass on the driving error
(``bmflc_input_band_hz``). By default the error is xi of the inputs q, qd; with
``bmflc_input: raw`` it is xi of two extra inputs ``q_raw``, ``qd_raw`` (e.g. the EKF estimate
before the 2 Hz low-pass, which still contains the tremor). The paper gives no value for g.
Each line acts like a resonator ``g s / (s^2 + omega_r^2)``; above the band the bank acts like
a stiffness of about 1.2 g per line, which the sampled loop bounds: on the paper A loop of
Fig. 9 (31 lines, EKF, IIR-3, wearer, 4 ms hold) g > 0.33 is unstable at 10.7 Hz and 0.15 keeps
a gain margin of 2.2 (controllers/loop_analysis.py; the earlier "g = 0.5 is stable" was
measured without the EKF and the wearer). On the test arm of tests/controllers (M 0.07-0.8
kg.m^2, R = 16) g = 100 is stable, g = 200 is not.

Torque limit, anti-windup, projection
-------------------------------------
``tau_cmd`` is u_e before the limit ``tau_max_nm``, ``tau`` after it. On a step whose command
was clipped neither p_tilde_hat nor the BMFLC weights are updated (``freeze_when_saturated``).
``p_bounds_rel: [lo, hi]`` projects each adapted estimate onto [lo, hi] times its known value
after each Euler step of Eq. (11b) (box clipping: the projection for a diagonal Gamma^-1).

Speed: the numba step
---------------------
``backend: auto`` (default) runs each step as two compiled calls when the configuration
allows it: the known model's ``bind_control_terms(rows)`` (M, C, h, J_ue and the linear parts
of the needed regressor rows at (q, qd); :meth:`plant.wrist.reduced.WristModel.control_terms`
documents the layout) and :func:`controllers._adaptive_numba.adaptive_step` (the law above,
in the numpy step's order of operations). Only the rows of J_p that contribute are evaluated:
the adapted parameters (nonzero rows of Gamma^-1) and those with a nonzero p_tilde_hat. It
covers n_q = n_u = 2 with ``M2: known`` and a model that has ``bind_control_terms``; anything
else runs the numpy step (``backend: numba`` then raises, naming what is not covered). The
two steps agree to rounding (1e-12 relative is tested); the resolved choice is
:attr:`AdaptiveController.backend`. Medians of one step (benchmarks/bench_controllers.py, AMD
EPYC), numpy step on the pure-Python wrist model -> numba: Fig. 8 configuration (7 adapted
parameters, Gamma_scaling nominal) 167 -> 9.6 us, Fig. 9 (plus BMFLC on q_raw, 31
frequencies) 194 -> 10.5 us, all 24 parameters adapted 168 -> 11 us, model-based PD
108 -> 8.9 us.
"""

from __future__ import annotations

import logging
from typing import Any, Literal

import numpy as np
from pydantic import field_validator, model_validator

from cosim.block import Block, BlockParams, Input, Output, tunable
from cosim.errors import BlockError
from cosim.kernels import CompiledBackend
from plant.model import RigidBodyModel

from ._common import (
    ControllerConfigError,
    check_model_path,
    gain_matrix,
    load_model,
    model_sizes,
    solve_small,
    vector,
)
from .bmflc import HarmonicCompensator, band_frequencies

log = logging.getLogger(__name__)

Gain = float | list[float] | list[list[float]]

class AdaptiveController(Block, CompiledBackend):
    """Adaptive controller u2 of paper A, Eq. (11)-(13), mapped to actuator torques by J_ue."""

    period_s = 0.004
    KERNELS = "controllers._adaptive_numba"
    BACKEND_ERRORS = (ControllerConfigError, ControllerConfigError)
    KERNEL_STATE = ("_fill_terms",)      # the model's compiled closure, rebuilt on load

    class Params(BlockParams):
        n_q: int = 2
        #: the known model: a class path (cosim.classpath), a class, or a RigidBodyModel
        model: Any = "plant.wrist.reduced.WristModel"
        model_params: dict[str, Any] = {}
        # tunable: gains, adaptation switches and limits (events may change them); fixed:
        # n_q, model, model_params, M2, the BMFLC band, step and input, backend
        K1: Gain = tunable(4.0)                # Eq. (49b)
        R_inv: Gain = tunable(0.0625)          # Eq. (49b): R^-1 = 0.0625 I, so R = 16 I
        #: the feedback gain R of u_b = -R xi given directly (then R_inv is not used)
        R: Gain | None = tunable(None)
        #: Eq. (49b): Gamma^-1 = I (n_p x n_p); 0 = no adaptation
        Gamma_inv: Gain = tunable(1.0)
        #: "nominal": Gamma^-1 acts on parameters relative to the known ones, i.e. the matrix
        #: given is scaled by diag(p_known^2) (a zero known value counts as 1e-4 for this)
        Gamma_scaling: Literal["none", "nominal"] = tunable("none")
        #: the share of the known dynamics this controller takes on: M0, C0, h0 (and J_p) are
        #: scaled by it. Eq. (16a-b) split the wrist between the wearer and the exoskeleton;
        #: when both u1 and u2 are model-based (Fig. 3) their shares must add up to 1, or
        #: the passive stiffness is cancelled twice and the loop turns unstable.
        share: float = tunable(1.0)
        #: names (model.parameter_names()) of the parameters to adapt; None = all
        adapt_parameters: list[str] | None = tunable(None)
        adapt: bool = tunable(True)
        #: initial estimate: "zero" (p_tilde_hat = 0, i.e. p_hat = p_known) or the full p_hat(0)
        #: (tunable: it takes effect at the next reset)
        p0: Literal["zero"] | list[float] = tunable("zero")
        M2: Literal["known", "estimated"] = "known"
        z_delta_form: Literal["derived", "printed"] = tunable("derived")
        #: the actuators' torque limit (the plant's torque_limit_nm): the command ``tau_cmd``
        #: is clipped to it in ``tau``; None = no limit here
        tau_max_nm: float | list[float] | None = tunable(None)
        #: anti-windup: no update of p_tilde_hat and of the BMFLC weights on a step whose
        #: command was clipped (the error then is not the controller's to remove)
        freeze_when_saturated: bool = tunable(True)
        #: projection of the adapted estimates onto [lo, hi] times their known values (a
        #: known value of 0 is not bounded); None = the plain Eq. (11b)
        p_bounds_rel: tuple[float, float] | None = tunable(None)
        bmflc: bool = tunable(False)
        bmflc_band_hz: tuple[float, float] = (3.0, 6.0)
        bmflc_step_hz: float = 0.1
        #: Eq. (11b)'s gain on each harmonic amplitude (N.m/rad per line); 0.15 keeps a gain
        #: margin of 2.2 on the wrist loop of Fig. 9 (controllers.loop_analysis)
        Gamma_bmflc_inv: float = tunable(0.15)
        #: leakage sigma of the BMFLC weights (1/s): W_dot = -g x xi - sigma W
        bmflc_leakage_per_s: float = tunable(0.0)
        #: band-pass (2nd-order Butterworth, Hz) on the error that drives the weights; None = off
        bmflc_input_band_hz: tuple[float, float] | None = None
        bmflc_input: Literal["filtered", "raw"] = "filtered"
        #: "auto": the numba step where it applies (see the module docstring), else numpy;
        #: "numpy": always the reference step; "numba": the numba step or an error
        backend: Literal["auto", "numpy", "numba"] = "auto"

        @field_validator("model")
        @classmethod
        def _model_path(cls, v: Any) -> Any:
            return check_model_path(v) if isinstance(v, str) else v

        @field_validator("n_q")
        @classmethod
        def _n_q(cls, v: int) -> int:
            if v < 1:
                raise ValueError(f"must be >= 1, found {v}")
            return v

        @field_validator("share")
        @classmethod
        def _share(cls, v: float) -> float:
            if not 0.0 < v <= 1.0:
                raise ValueError(f"must be in (0, 1], found {v}")
            return v

        @field_validator("Gamma_bmflc_inv", "bmflc_step_hz", "bmflc_leakage_per_s")
        @classmethod
        def _nonneg(cls, v: float) -> float:
            if not v >= 0.0:
                raise ValueError(f"must be >= 0, found {v}")
            return v

        @field_validator("p_bounds_rel")
        @classmethod
        def _bounds(cls, v: tuple[float, float] | None) -> tuple[float, float] | None:
            if v is not None and not 0.0 <= v[0] <= 1.0 <= v[1]:
                raise ValueError(f"expected [lo, hi] with 0 <= lo <= 1 <= hi (the known value "
                                 f"inside), found {list(v)}")
            return v

        @model_validator(mode="after")
        def _sizes_and_gains(self) -> AdaptiveController.Params:
            """The model's sizes and every gain's shape and definiteness (no model is built
            when its class declares n_q, n_u, n_p), so that validate finds them."""
            where = "AdaptiveController"
            n_q, n_u, n_p = model_sizes(self.model, self.model_params, where)
            if n_q != self.n_q:
                raise ControllerConfigError(f"{where}: parameter n_q = {self.n_q} but the model "
                                            f"has n_q = {n_q}")
            _gains(self, n_q, n_u, n_p, where)
            lo, hi = self.bmflc_band_hz
            band_frequencies(lo, hi, self.bmflc_step_hz)
            return self

    @classmethod
    def ports(cls, p: Params) -> list:
        n, (_, nu, npar) = p.n_q, model_sizes(p.model, p.model_params, cls.__name__)
        raw = [Input("q_raw", n, "rad", description="q with tremor, for the BMFLC error"),
               Input("qd_raw", n, "rad/s", description="qd with tremor, for the BMFLC error")]
        return [Input("q", n, "rad", description="measured/filtered q_bar"),
                Input("qd", n, "rad/s", description="rate of q_bar"),
                Input("r", n, "rad", description="reference r2"),
                Input("rd", n, "rad/s", description="r2_dot"),
                Input("rdd", n, "rad/s2", description="r2_ddot = gamma"),
                *(raw if p.bmflc_input == "raw" else []),
                Output("tau", nu, "N.m", description="actuator torques u_e, clipped"),
                Output("tau_cmd", nu, "N.m", description="u_e before the torque limit"),
                Output("u2", n, "N.m", description="generalized u2, Eq. (11a)"),
                Output("xi", n, "rad/s", description="Eq. (12b)"),
                Output("eps", n, "rad", description="q - r"),
                Output("z_delta", n, "rad/s2", description="Eq. (25)"),
                Output("delta", n, "rad/s2", description="Eq. (24), one sample late"),
                Output("p_hat", npar, None,
                       description="p_known + p_tilde_hat used in this step"),
                Output("u_bmflc", n, "N.m", description="BMFLC part of u2")]

    @classmethod
    def check(cls, p: Params, period_s: float) -> None:
        for name in ("bmflc_band_hz", "bmflc_input_band_hz"):
            band = getattr(p, name)
            if band is not None and band[1] >= 0.5 / period_s:
                raise ControllerConfigError(
                    f"{cls.__name__}: {name} upper edge {band[1]} Hz is at or above the "
                    f"Nyquist frequency {0.5 / period_s:g} Hz of period {period_s} s")

    # -- setup -------------------------------------------------------------------------------
    def setup(self) -> None:
        p = self.p
        where = type(self).__name__
        self.model: RigidBodyModel = load_model(p.model, p.model_params, where)
        m = self.model
        self.n_q, self.n_u, self.n_p = int(m.n_q), int(m.n_u), int(m.n_p)
        declared = (p.n_q, self.outputs["tau"].size, self.outputs["p_hat"].size)
        if (self.n_q, self.n_u, self.n_p) != declared:
            raise ControllerConfigError(
                f"{where}: model {type(m).__name__} has (n_q, n_u, n_p) = "
                f"{(self.n_q, self.n_u, self.n_p)}, its class declares {declared}")
        self.p_known = np.asarray(m.parameters(), dtype=float).reshape(-1)
        if self.p_known.shape != (self.n_p,):
            raise ControllerConfigError(
                f"{where}: model.parameters() has shape {self.p_known.shape}, expected "
                f"({self.n_p},) from model.n_p")
        self._build_gains()
        self.bm = HarmonicCompensator(band_frequencies(*p.bmflc_band_hz, p.bmflc_step_hz),
                                      self.n_q, p.Gamma_bmflc_inv, self.period_s,
                                      p.bmflc_leakage_per_s, p.bmflc_input_band_hz)
        self.basis, self.W = self.bm.basis, self.bm.W
        ins, outs = self.inputs, self.outputs
        self.q, self.qd, self.r, self.rd, self.rdd = (ins[k] for k in ("q", "qd", "r", "rd",
                                                                       "rdd"))
        if p.bmflc_input == "raw":
            self.q_raw, self.qd_raw = ins["q_raw"], ins["qd_raw"]
        self.tau, self.u2, self.xi_out, self.eps_out = (outs[k] for k in ("tau", "u2", "xi",
                                                                          "eps"))
        self.tau_cmd = outs["tau_cmd"]
        self.zd_out, self.delta_out = outs["z_delta"], outs["delta"]
        self.p_hat_out, self.u_bmflc_out = outs["p_hat"], outs["u_bmflc"]
        self._select_backend()
        self.reset()

    def _build_gains(self) -> None:
        p, where = self.p, type(self).__name__
        self.K1, self.R, self.Gamma_inv, p0, self.tau_max = _gains(p, self.n_q, self.n_u,
                                                                   self.n_p, where)
        if p.Gamma_scaling == "nominal":
            scale = np.where(self.p_known != 0.0, np.abs(self.p_known), 1e-4)
            self.Gamma_inv = scale[:, None] * self.Gamma_inv * scale[None, :]
        if p.adapt_parameters is not None:
            self.Gamma_inv = self.Gamma_inv * self._adapt_mask(p.adapt_parameters, where)
        # p0 as a list is the full initial estimate p_hat(0); stored as p_tilde_hat(0)
        self.p0 = np.zeros(self.n_p) if p0 is None else p0 - self.p_known
        self._gamma_nonzero = bool(np.any(self.Gamma_inv != 0.0))
        self.p_lo, self.p_hi = self._p_bounds()
        if hasattr(self, "bm"):
            self.bm.set_gains(p.Gamma_bmflc_inv, p.bmflc_leakage_per_s)
        self._k1, self._r, self._gamma = _compact(self.K1), _compact(self.R), _compact(
            self.Gamma_inv)
        self.T = float(self.period_s)
        self.c_s = 1.0 / self.T

    def _p_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of p_tilde_hat: [lo, hi] times |p_known| around p_known (``p_bounds_rel``);
        +-inf where none (no bounds, a known value of 0)."""
        lo = np.full(self.n_p, -np.inf)
        hi = np.full(self.n_p, np.inf)
        if self.p.p_bounds_rel is not None:
            a, b = self.p.p_bounds_rel
            pk = self.p_known
            known = pk != 0.0
            lo[known] = (np.minimum(a * pk, b * pk) - pk)[known]
            hi[known] = (np.maximum(a * pk, b * pk) - pk)[known]
        return lo, hi

    def _adapt_mask(self, names: list[str], where: str) -> np.ndarray:
        """Outer product of the 0/1 selection of ``names``: unselected rows and columns of
        Gamma^-1 become zero, so those parameters keep their known values."""
        known = list(getattr(self.model, "parameter_names", lambda: [])())
        if len(known) != self.n_p:
            raise ControllerConfigError(
                f"{where}: adapt_parameters needs model.parameter_names() with {self.n_p} "
                f"names; {type(self.model).__name__} gives {len(known)}")
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ControllerConfigError(
                f"{where}: adapt_parameters: {type(self.model).__name__} has no parameter "
                f"{', '.join(unknown)}; it has {', '.join(known)}")
        sel = np.array([n in names for n in known], dtype=float)
        return np.outer(sel, sel)

    def reset(self) -> None:
        super().reset()
        self.p_tilde = self.p0.copy()
        self._zero = np.zeros(self.n_q)
        # the regressor is evaluated only when it contributes (model-based PD skips it)
        self._p_tilde_nonzero = bool(np.any(self.p_tilde != 0.0))
        self.bm.reset()                                     # BMFLC amplitudes, per joint
        self._q_hist = np.zeros((2, self.n_q))              # q_{k-1}, q_{k-2}
        self._zd_prev = np.zeros(self.n_q)
        self._gamma_prev = np.zeros(self.n_q)
        self._k = 0
        self._warned_M2 = False
        self.p_hat_out.v[:] = self.p_known + self.p_tilde
        self._build_fast()

    def retune(self) -> None:
        """Gains and the compiled step's arrays from the tunable parameters (an event changed
        one; the Params validators have checked the value)."""
        self._build_gains()
        self._build_fast()

    # -- the numba step ----------------------------------------------------------------------
    def kernels_loaded(self) -> None:
        self._build_fast()

    def _fast_unsupported(self) -> str:
        """What of this configuration the numba step does not cover ("" if nothing)."""
        if (self.n_q, self.n_u) != (2, 2):
            return f"n_q = {self.n_q}, n_u = {self.n_u} (it needs n_q = n_u = 2)"
        if self.p.M2 == "estimated":
            return "M2: estimated"
        if not callable(getattr(self.model, "bind_control_terms", None)):
            return f"model {type(self.model).__name__}, which has no bind_control_terms"
        return ""

    def _select_backend(self) -> None:
        self.use_backend(self.p.backend, type(self).__name__, self._fast_unsupported())

    def _build_fast(self) -> None:
        """The numba step's arrays for the current gains, flags and p_tilde_hat: the
        regressor rows it evaluates, the adapted ones among them and Gamma^-1 on those."""
        if self._nb is None:
            return
        p = self.p
        adapting = p.adapt and self._gamma_nonzero
        g = self.Gamma_inv != 0.0
        sel = np.flatnonzero(g.any(axis=0) | g.any(axis=1)) if adapting else np.zeros(0, int)
        rows = np.union1d(sel, np.flatnonzero(self.p_tilde)).astype(np.int64)
        self._rows = rows
        self._upd = np.searchsorted(rows, sel).astype(np.int64)
        self._gamma_sub = np.ascontiguousarray(self.Gamma_inv[np.ix_(sel, sel)])
        self._fill_terms = self.model.bind_control_terms(rows)
        self._terms = np.zeros(14 + 10 * rows.size)
        self._K1c, self._Rc = np.ascontiguousarray(self.K1), np.ascontiguousarray(self.R)
        tmax = (0.0, 0.0) if self.tau_max is None else tuple(self.tau_max)
        sos = (0.0,) * 5 if self.bm.sos is None else tuple(self.bm.sos)
        self._fpar = np.array([self.T, self.c_s ** 2, p.share, self.bm.c, *tmax, self.bm.rho,
                               *sos])
        self._flags = np.array([adapting, p.bmflc, p.bmflc and p.adapt,
                                p.bmflc_input == "raw", p.z_delta_form == "printed",
                                self.tau_max is not None, self.bm.sos is not None,
                                p.freeze_when_saturated], dtype=np.int64)
        self._adapting = adapting

    def _step_numba(self, t: float) -> None:
        q, qd = self.q.v, self.qd.v
        self._fill_terms(q, qd, self._terms)
        if self._flags[3]:
            q_raw, qd_raw = self.q_raw.v, self.qd_raw.v
        else:
            q_raw, qd_raw = q, qd
        status = self._nb.adaptive_step(
            t, self._k, q, qd, self.r.v, self.rd.v, self.rdd.v, q_raw, qd_raw, self._terms,
            self._rows, self._upd, self._gamma_sub, self.p_tilde, self.p_known, self._K1c,
            self._Rc, self.W, self.basis.omega, self._q_hist, self._zd_prev,
            self._gamma_prev, self._fpar, self._flags, self.tau.v, self.u2.v, self.xi_out.v,
            self.eps_out.v, self.zd_out.v, self.delta_out.v, self.p_hat_out.v,
            self.u_bmflc_out.v, self.tau_cmd.v, self.bm.zi, self.p_lo, self.p_hi)
        if status:
            self._numba_failure(status, t, q)
        if self._adapting:
            self._p_tilde_nonzero = True
        self._k += 1

    def _numba_failure(self, status: int, t: float, q: np.ndarray) -> None:
        """The numpy step's exception for a failure the kernel reported."""
        if status == 1:
            self._non_finite(t)
        if status == 2:
            J_ue = self._terms[10:14].reshape(2, 2)
            raise BlockError(f"{type(self).__name__} at t = {t:.6g} s: J_ue is singular at "
                             f"q = {q.tolist()} (J_ue = {J_ue.tolist()}); Eq. (2) needs "
                             "rank(J_ue) = n_q")
        M2 = self.p.share * self._terms[0:4].reshape(2, 2)
        raise np.linalg.LinAlgError(f"singular 2x2 matrix {M2.tolist()}")

    # -- step --------------------------------------------------------------------------------
    def step(self, t: float) -> None:
        if self._nb is not None:
            self._step_numba(t)
        else:
            self._step_numpy(t)

    def _step_numpy(self, t: float) -> None:
        """The reference step: Eq. (11)-(13), (24)-(26) with numpy on the model's methods."""
        q, qd, r, rd, rdd = self.q.v, self.qd.v, self.r.v, self.rd.v, self.rdd.v
        m, k1 = self.model, self._k1
        eps = q - r                                    # Eq. (3)
        eps_d = qd - rd
        zeta = rd - _mul(k1, eps)                      # Eq. (12b)
        zeta_d = rdd - _mul(k1, eps_d)
        xi = eps_d + _mul(k1, eps)                     # Eq. (12b)
        share = self.p.share
        M0, C0, h0 = m.M(q), m.C(q, qd), m.h(q, qd)
        if share != 1.0:                               # this controller's part, Eq. (16b)
            M0, C0, h0 = share * M0, share * C0, share * h0
        u_f = M0 @ zeta_d + C0 @ zeta + h0             # Eq. (12a)
        u2 = u_f - _mul(self._r, xi)                   # Eq. (11a), u_b = -R xi
        adapting = self.p.adapt and self._gamma_nonzero
        if adapting or self._p_tilde_nonzero:
            J_p = m.regressor(q, qd, zeta, zeta_d)     # (n_p, n_q), Eq. (13)
            if share != 1.0:
                J_p = share * J_p
            u2 += J_p.T @ self.p_tilde                 # Eq. (11a)
        u_tr = self.bm.torque(t) if self.p.bmflc else self._zero
        u2 += u_tr
        if not np.all(np.isfinite(u2)):
            self._non_finite(t)
        learn = self._actuator_torques(q, u2, t)
        if self.p.bmflc:
            self._bmflc_update(xi, learn)
        self._outputs(q, rdd, eps, eps_d, xi, u2, u_tr, M0, C0)
        if adapting and learn:
            self.p_tilde -= self.T * _mul(self._gamma, J_p @ xi)   # Eq. (11b), Euler
            np.clip(self.p_tilde, self.p_lo, self.p_hi, out=self.p_tilde)   # projection
            self._p_tilde_nonzero = True
        self._k += 1

    def _bmflc_update(self, xi: np.ndarray, learn: bool) -> None:
        """Eq. (11b) on the harmonic amplitudes, driven by xi (or xi of q_raw, qd_raw) through
        the band-pass; the filter runs every step, the weights learn unless frozen."""
        if self.p.bmflc_input == "raw":
            xi_b = (self.qd_raw.v - self.rd.v) + _mul(self._k1, self.q_raw.v - self.r.v)
        else:
            xi_b = xi
        e = self.bm.filter(xi_b)
        if self.p.adapt and learn:
            self.bm.update(e)

    def _non_finite(self, t: float) -> None:
        ins = {name: port.v.tolist() for name, port in self.inputs.items()}
        bad = [name for name, v in ins.items() if not np.all(np.isfinite(v))]
        cause = (f"non-finite input(s) {', '.join(bad)}" if bad
                 else "the known model returned non-finite M, C or h")
        raise BlockError(f"{type(self).__name__} at t = {t:.6g} s: u2 is not finite ({cause}); "
                         f"inputs {ins}")

    def _actuator_torques(self, q: np.ndarray, u2: np.ndarray, t: float) -> bool:
        """Solve J_ue^T u_e = u2 (Eq. (2)); minimum-norm when n_u > n_q, into ``tau_cmd``;
        then saturate into ``tau``. Returns whether the estimates may learn this step (not
        when the command was clipped and ``freeze_when_saturated``)."""
        J_ue = self.model.J_ue(q)
        if self.n_u == self.n_q:
            try:
                u_e = solve_small(J_ue.T, u2)
            except np.linalg.LinAlgError:
                raise BlockError(f"{type(self).__name__} at t = {t:.6g} s: J_ue is singular at "
                                 f"q = {q.tolist()} (J_ue = {J_ue.tolist()}); Eq. (2) needs "
                                 "rank(J_ue) = n_q") from None
        else:
            u_e = np.linalg.lstsq(J_ue.T, u2, rcond=None)[0]
        self.tau_cmd.v[:] = u_e
        if self.tau_max is None:
            self.tau.v[:] = u_e
            return True
        np.clip(u_e, -self.tau_max, self.tau_max, out=self.tau.v)
        return not (self.p.freeze_when_saturated and bool(np.any(np.abs(u_e) > self.tau_max)))

    def _outputs(self, q: np.ndarray, rdd: np.ndarray, eps: np.ndarray, eps_d: np.ndarray,
                 xi: np.ndarray, u2: np.ndarray, u_tr: np.ndarray, M0: np.ndarray,
                 C0: np.ndarray) -> None:
        M2, C2 = self._subsystem(q, M0, C0)
        lin = eps_d if self.p.z_delta_form == "derived" else eps
        z_delta = _mul(self._k1, lin) + solve_small(M2, C2 @ xi + _mul(self._r, xi))  # (25)
        if self._k >= 2:                                                     # Eq. (26), (24)
            qdd = self.c_s ** 2 * (q - 2.0 * self._q_hist[0] + self._q_hist[1])
            self.delta_out.v[:] = qdd - self._gamma_prev + self._zd_prev
        self._q_hist[1] = self._q_hist[0]
        self._q_hist[0] = q
        self._zd_prev[:] = z_delta
        self._gamma_prev[:] = rdd
        self.u2.v[:] = u2
        self.xi_out.v[:] = xi
        self.eps_out.v[:] = eps
        self.zd_out.v[:] = z_delta
        self.u_bmflc_out.v[:] = u_tr
        self.p_hat_out.v[:] = self.p_known + self.p_tilde

    def _subsystem(self, q: np.ndarray, M0: np.ndarray,
                   C0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M2 and C2 of Eq. (16b): the known model, or the adapted one (``M2: estimated``)."""
        if self.p.M2 == "known":
            return M0, C0
        dM, dC = self.estimated_correction(q, self.qd.v)
        M2 = M0 + dM
        try:
            np.linalg.cholesky(M2)
        except np.linalg.LinAlgError:
            if not self._warned_M2:
                log.warning("%s: estimated M2 is not positive definite at t step %d; "
                            "using the known M0 where this happens", type(self).__name__,
                            self._k)
                self._warned_M2 = True
            return M0, C0
        return M2, C0 + dC

    def estimated_correction(self, q: np.ndarray,
                             qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dM, dC with ``J_p^T p_tilde_hat = dM zeta_d + dC zeta + dh``, column by column from
        the regressor (it is linear in zeta and zeta_d)."""
        n, m = self.n_q, self.model
        zero = np.zeros(n)
        base = m.regressor(q, qd, zero, zero).T @ self.p_tilde
        dM = np.empty((n, n))
        dC = np.empty((n, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = 1.0
            dM[:, i] = m.regressor(q, qd, zero, e).T @ self.p_tilde - base
            dC[:, i] = m.regressor(q, qd, e, zero).T @ self.p_tilde - base
        return dM, dC


def _gains(p: AdaptiveController.Params, n_q: int, n_u: int, n_p: int, where: str
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None,
                      np.ndarray | None]:
    """K1, R, Gamma^-1 (before scaling and selection), p_hat(0) (None: "zero") and the torque
    limit (None: no limit) from the parameters, each checked (Eq. (11b), (12), (49b))."""
    K1 = gain_matrix(p.K1, n_q, "K1", where=where)
    if p.R is None:
        R = np.linalg.inv(gain_matrix(p.R_inv, n_q, "R_inv", where=where))
    elif "R_inv" in p.model_fields_set:
        raise ControllerConfigError(
            f"{where}: give either R (the gain of u_b = -R xi) or R_inv, not both; "
            f"found R = {p.R!r} and R_inv = {p.R_inv!r}")
    else:
        R = gain_matrix(p.R, n_q, "R", where=where)
    Gamma_inv = gain_matrix(p.Gamma_inv, n_p, "Gamma_inv", allow_zero=True, where=where)
    p0 = None if p.p0 == "zero" else vector(p.p0, n_p, "p0", where)
    tau_max = None
    if p.tau_max_nm is not None:
        tau_max = vector(p.tau_max_nm, n_u, "tau_max_nm", where)
        if np.any(tau_max <= 0.0):
            raise ControllerConfigError(f"{where}: tau_max_nm must be > 0, found "
                                        f"{p.tau_max_nm}")
    return K1, R, Gamma_inv, p0, tau_max


def _compact(A: np.ndarray) -> np.ndarray:
    """The diagonal of A when A is diagonal (products become elementwise), else A."""
    d = np.diag(A).copy()
    return d if np.array_equal(A, np.diag(d)) else A


def _mul(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A v for a matrix A, or diag(A) * v when A was compacted to its diagonal."""
    return A * v if A.ndim == 1 else A @ v


class ModelBasedPD(AdaptiveController):
    """Model-based PD (paper A, Fig. 3a-b: "Eq. (11) without the adaptive term"): the adaptive
    controller with ``Gamma_inv = 0`` and ``adapt = false``, so that
    ``u2 = M0 zeta_d + C0 zeta + h0 - R xi`` with the known model. Give the true model's
    parameters as ``model_params`` for the paper's "known M, C and h"."""

    class Params(AdaptiveController.Params):
        Gamma_inv: Gain = tunable(0.0)
        adapt: bool = tunable(False)
