"""The online LS-SVR motion planner of paper A, Eq. (20)-(48), as a 250 Hz block.

:class:`SVRMotionPlanner` is the planner as plain numpy (no ports); :class:`SVRPlanner` wraps
it in the :class:`cosim.block.Block` interface. The numerics of the window and of ``Pi^-1``
are in :mod:`planners._svr_math` (its docstring maps the paper's indices to the arrays).

What is fitted, and why it reduces delta (checked derivation)
-------------------------------------------------------------
From Eq. (16b) and (18) with ``zeta = r_dot - K1 eps`` and ``xi = eps_dot + K1 eps``
(``eps = q - r2``): ``M2 xi_dot + C2 xi + R xi = lambda + v``, so

    delta = M2^-1 (lambda + v) = xi_dot + M2^-1 (C + R) xi
          = q_ddot - r2_ddot + z_delta,   z_delta = K1 eps_dot + M2^-1 C xi + M2^-1 R xi,

which is Eq. (24)-(25) with ``r2_ddot = gamma``. (Eq. (25) prints ``K1 eps``; the derivation and
the units, rad/s^2, give ``K1 eps_dot``. z_delta comes from the controller block; this planner
uses it as given.) Eq. (31) defines ``y = q_ddot + z_delta - C_p xi``; with gamma of Eq. (29),
``gamma = Omega phi + b + C_p xi``, this is ``y = Omega phi + b + delta`` - the constraint
Eq. (33b) with delta as the regression error. Minimising ``|Omega|^2 + |delta|^2 / c_Q`` over the
window (Eq. (27), P = I, Q = I/c_Q) is the LS-SVR whose KKT system is Eq. (34)-(37). The fitted
model predicts the acceleration that would have made the recent delta zero, so gamma of Eq. (39)
drives r2 the way the interaction pushes q; the impedance term C_p xi keeps r2 near q.

What the closed loop needs (seen in tests/planners/test_svr_closed_loop.py)
---------------------------------------------------------------------------
With the exoskeleton's designated share M2 of the inertia and the wearer's share M1 = M - M2,
``delta = (u1 - M1 q_ddot) / M2``: the planner lowers delta by moving r2 so that the wearer's
torque u1 accelerates only the wearer's own M1 - transparency. With M1 > 0 (M1 = M2 = 0.1,
Eq. (49) gains) the loop with the SVR follows the "wearer alone" motion within 0.002 rad and
RMS delta drops ~500x against impedance only. If M2 is set to the whole inertia (M1 = 0),
delta = u1 / M2 does not depend on r2 at all, the SVR can only integrate the wearer's torque
(RMS delta 6 against 0.006), and with R = 16 it diverged. So z_delta must be built
with a genuine share M2 < M.

Timing: which samples enter which step
--------------------------------------
The block steps at c_s = 1/period (250 Hz). Its j-th step (t = j / c_s) reads ``q = q_bar_j``
and the controller's ``z_delta``, ``xi`` - from the controller's previous step, i.e. for sample
j-1, because the controller needs this step's r2 (Gauss-Seidel order planner -> controller, the
loop broken at the planner's z_delta/xi inputs; Jacobi order gives the same). It then does the
paper's step "k = j - 1" (the paper's y_k needs q_bar_(k+1) = q_bar_j):

1. ``y_(j-1) = c_s^2 (q_bar_j - 2 q_bar_(j-1) + q_bar_(j-2)) + z_delta_(j-1) - C_p xi_(j-1)``
   (Eq. (26), (31)) completes the sample ``u_(j-1)`` already in the window (Eq. (37)).
2. Theta, b of Eq. (36) from the window ``u_(j-1) .. u_(j-1-mu)`` - used through
   ``[Theta^T b] [psi; 1] = Y^T (Pi^-1 [psi; 1])[:W]`` (the same numbers, Pi^-1 being
   symmetric; :meth:`SVRMotionPlanner.theta_b` gives them explicitly).
3. ``u_j = [q_bar_j .. q_bar_(j-m), r2_j .. r2_(j-m)]`` (Eq. (22)-(23)), psi (Eq. (40)).
4. ``gamma_j = Theta^T psi + b + C_p xi`` (Eq. (39)). The impedance term uses the newest xi
   available, ``xi_(j-1)``; Eq. (39) has xi_(k+1) = xi_j, which the controller computes only
   after this step (it needs r2_j). This is a one-period (4 ms) lag of the impedance term.
5. ``Pi^-1`` gets u_j and drops ``u_(j-1-mu)`` (Eq. (41)-(48)); y_j follows at step j+1.

Outputs of step j: ``r = r2_j``, ``rd = r2_dot_j``, ``rdd = gamma_j``; then Eq. (21),
``r2_(j+1) = r2_j + r2_dot_j / c_s``, ``r2_dot_(j+1) = r2_dot_j + gamma_j / c_s``. At j = 0 the
planner starts at rest on the measurement: ``r2_0 = q_bar_0``, ``r2_dot_0 = 0``.

Start-up
--------
u_j exists from j = m (m+1 samples of q_bar and r2). From then on every step adds its sample;
Pi^-1 starts from the closed-form inverse of the one-sample system and grows by Eq. (43)-(44)
(no removal, no inversion) until it holds W = mu + 1 samples, at step j = m + mu; y of each
sample follows one step later. Until the window is full, gamma = C_p xi (impedance only); the
SVR term is used from step j = m + mu + 1 on.

Stopping the update (Figs. 6-7)
-------------------------------
``update = False`` at step j: y_(j-1) still completes the newest sample, Theta and b are computed
once from that window and frozen together with its inputs (the support vectors); every later
step still computes psi of the new u_j against the frozen inputs and predicts. Setting update
back to True resumes: new samples again replace the oldest ones (the window then has a gap in
time until mu + 1 new samples have entered). In ``mode = "impedance"`` (Fig. 3a-b)
``gamma = C_p xi`` exactly; switching to "svr" during a run starts an empty window.

Backends
--------
There is one step (:meth:`SVRMotionPlanner.step`, numpy). ``backend="numba"`` (the default
``"auto"`` when numba imports) does the arithmetic of the steady-state case - window full of
consecutive samples, learning, no refine - as one compiled call,
:func:`planners._svr_numba.steady_step`, on the same arrays (one :class:`Arena`); the lag
history and the regressor then do their own bookkeeping (:meth:`LagHistory.advance`,
:meth:`OnlineLSSVR.slide`) as in the numpy step, and so does the planner (``_added``). It
agrees with numpy to rounding, which the window's conditioning amplifies (see that module),
at ~10 us instead of ~47 us per step (m = mu = 50; ``benchmarks/bench_svr_planner.py``).
Start-up, stopped updates, the mu + 2 steps after a resume and the refine option stay in
numpy. The first import compiles the step (~6-8 s once, then cached in
``planners/__pycache__``; a fresh process loads it in ~0.3-1 s, numba's import included); it
happens when the first numba planner of a process is constructed (``Master.build``, never
``validate``), so no step of a run pays for it. Copies and pickles of a planner (deepcopy,
Dask) are rebuilt from the constructor arguments plus the state (see ``__reduce__``: the
arrays are views into one arena, which a plain copy would split).
"""

from __future__ import annotations

import logging
from math import isfinite as _isfinite
from types import ModuleType
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from cosim import kernels
from cosim.block import Block, BlockParams, Input, Output, matrix, tunable
from cosim.kernels import CompiledBackend
from planners._svr_limits import MotionLimits, apply_limits
from planners._svr_math import Arena, LagHistory, OnlineLSSVR, rbf_sqdist_matrix

__all__ = ["MotionLimits", "SVRMotionPlanner", "SVRPlanner", "numba_available"]

log = logging.getLogger(__name__)

Backend = Literal["auto", "numpy", "numba"]
_KERNELS = "planners._svr_numba"


def _warm_up(_module: ModuleType) -> None:
    """A few compiled steps of a tiny planner: numba sets up its BLAS calls lazily on the
    first call (~0.4 ms), which would otherwise land in the first steady step of a run."""
    pl = SVRMotionPlanner(1, 1, 1, 1e-2, 1.0, np.eye(1), 250.0, backend="numba")
    zero = np.zeros(1)
    for j in range(8):
        pl.step(np.array([0.1 * np.sin(0.3 * j)]), zero, zero)


def numba_available() -> bool:
    """Whether the numba backend can be used in this process."""
    return kernels.load_kernels(_KERNELS, _warm_up) is not None


# ufuncs called with a positional ``out`` in the hot path (measurably cheaper than keywords)
_add, _subtract, _exp = np.add, np.subtract, np.exp


class SVRMotionPlanner(CompiledBackend):
    """The planner of Eq. (20)-(48) on plain arrays: one :meth:`step` per sample.

    Parameters
    ----------
    n_q: coordinates (2 for the wrist). m: delays in u (Eq. (23)), >= 1.
    mu: delays of the training window (Eq. (28)), >= 1; the window holds mu + 1 samples.
    c_Q: regularisation (Eq. (27)), > 0. c_K: RBF width (Eq. (38)), > 0.
    C_p: impedance matrix (Eq. (29)), n_q x n_q, symmetric positive definite.
    c_s_hz: sampling rate of the planner (Eq. (20)), > 0.
    refine_every: 0 (the paper) or N > 0: a Newton-Schulz clean-up of Pi^-1 every N updates.
    backend: "numba" does the arithmetic of the steady-state step (window full of consecutive
    samples, learning) in one compiled call (:mod:`planners._svr_numba`, equal to numpy to
    rounding); "numpy" keeps the numpy step, the reference; "auto" takes numba when it imports,
    else numpy (logged once). All other steps (start-up, stop, resume, refine) are numpy in
    both. The resolved choice is :attr:`backend`. With numba, q, z_delta and xi must be
    float64 arrays.
    """

    KERNELS = _KERNELS
    KERNEL_PREPARE = staticmethod(_warm_up)

    def __init__(self, n_q: int, m: int, mu: int, c_Q: float, c_K: float, C_p: np.ndarray,
                 c_s_hz: float, refine_every: int = 0, backend: Backend = "auto",
                 limits: MotionLimits | None = None):
        given = {"n_q": n_q, "m": m, "mu": mu, "c_Q": c_Q, "c_K": c_K, "c_s_hz": c_s_hz,
                 "refine_every": refine_every}
        low = {"n_q": 1, "m": 1, "mu": 1, "refine_every": 0}
        bad = [f"{k} = {v!r} (expected {'>= ' + str(low[k]) if k in low else '> 0'})"
               for k, v in given.items()
               if not np.isfinite(v) or (v < low[k] if k in low else v <= 0)]
        if bad:
            raise ValueError("SVRMotionPlanner: invalid " + "; ".join(bad))
        C_p = np.asarray(C_p, dtype=float)
        if C_p.shape != (n_q, n_q):
            raise ValueError(f"SVRMotionPlanner: C_p must be {n_q}x{n_q}, found {C_p.shape}")
        self.n_q, self.m, self.mu, self.W = int(n_q), int(m), int(mu), int(mu) + 1
        self.c_Q, self.c_K, self.c_s = float(c_Q), float(c_K), float(c_s_hz)
        self.C_p = C_p.copy()
        self.refine_every = int(refine_every)
        self._init_args = (n_q, m, mu, c_Q, c_K, C_p.copy(), c_s_hz, refine_every, backend,
                           limits)
        self.limits = limits if limits is not None and limits.active else None
        if self.limits is not None:
            self._r_lo, self._r_hi, self._rd_max, self._rdd_max = self.limits.arrays(n_q)
        nb = self.use_backend(backend, "SVRMotionPlanner")
        W, nq = self.W, self.n_q
        depth = self.m + W + 1
        self._neg_inv_cK2 = -1.0 / self.c_K ** 2
        # all float state of the hot path in one buffer (what the numba step receives)
        shapes = {**OnlineLSSVR.shapes(W, nq), **LagHistory.shapes(nq, self.m, W, depth),
                  "pl.Cp": (nq, nq), "pl.stencil": (3,), "pl.A": (2 * nq, 3 * nq),
                  "pl.bufs": (2, 3 * nq), "pl.cpxi": (nq,), "pl.kz": (W + 1,)}
        if nb is not None:
            shapes.update(nb.scratch_shapes(nq, W))
        self.arena = arena = Arena(shapes)
        self.svr = OnlineLSSVR(W, nq, self.c_Q, arena=arena)
        self.hist = LagHistory(nq, self.m, W, depth=depth, scale=self._neg_inv_cK2,
                               arena=arena)
        self.C_p = arena["pl.Cp"]
        self.C_p[:] = C_p
        self._stencil = arena["pl.stencil"]
        self._stencil[:] = self.c_s ** 2 * np.array([1.0, -2.0, 1.0])   # Eq. (26)
        h = 1.0 / self.c_s
        eye = np.eye(nq)
        # Eq. (21) as one product: [r2, r2_dot]_(j+1) = A [r2, r2_dot, gamma]_j
        self._A = arena["pl.A"]
        self._A[:] = np.block([[eye, h * eye, 0 * eye], [0 * eye, eye, h * eye]])
        bufs = arena["pl.bufs"]
        self._bufs = (bufs[0], bufs[1])          # [r2, r2_dot, gamma], swapped each step
        self._next = (self._bufs[0][: 2 * nq], self._bufs[1][: 2 * nq])
        self._r_of = (self._bufs[0][:nq], self._bufs[1][:nq])
        self._g_of = (self._bufs[0][2 * nq:], self._bufs[1][2 * nq:])
        self._parts = tuple((b[:nq], b[nq:2 * nq], b[2 * nq:]) for b in self._bufs)
        self._cur = 0
        self._cpxi = arena["pl.cpxi"]
        self._kz = arena["pl.kz"]                # [psi; 1] in slot order (Eq. (42), i = -1)
        self._kz[:] = 1.0
        self._z1 = self.svr.z1                   # z_Pi,1 of Eq. (44), a row of the update
        self._kernel = None if nb is None else nb.steady_step
        if nb is not None:
            arena["nb.c_Q"][0] = self.c_Q
            self._layout = nb.make_layout(arena, nq, self.m, W, depth)
        self._arg = np.zeros(W)
        S = self.hist.S                          # psi from the lag sums: slot (c + r) % W
        self._S_lo = [S[: W - r] for r in range(W)]
        self._S_hi = [S[W - r:] for r in range(W)]
        self._kz_hi = [self._kz[r:W] for r in range(W)]
        self._kz_lo = [self._kz[:r] for r in range(W)]
        self._usup = np.zeros((W, 2 * nq * (self.m + 1)))   # support inputs, when needed
        self._ubuf = np.zeros_like(self._usup)
        self._frozen_tb: np.ndarray | None = None
        self._y_slot = -1
        self.svr_enabled = True
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    # copy and pickle: the arrays are views into one arena (and into each other), which a
    # plain deepcopy or pickle would turn into separate copies; so rebuild, then set the state
    _STATE = {"": ("k", "_cur", "_pending", "_y_slot", "_last_add", "_run", "_usup_valid",
                   "n_updates", "svr_enabled", "limited", "fallback", "n_limited",
                   "n_fallback"),
              "svr": ("n_active", "n_added", "_last_s"), "hist": ("t", "_p", "sums_time")}

    def __reduce__(self):
        ints = {(part, k): getattr(getattr(self, part) if part else self, k)
                for part, keys in self._STATE.items() for k in keys}
        arrays = {"arena": self.arena.buf.copy(), "slot_time": self.svr.slot_time.copy(),
                  "usup": self._usup.copy(),
                  "frozen_tb": None if self._frozen_tb is None else self._frozen_tb.copy()}
        return (_rebuild_planner, (self._init_args, ints, arrays))

    def reset(self) -> None:
        self.limited, self.fallback = False, 0.0  # a bound acted / the fallback's weight, last step
        self.n_limited = self.n_fallback = 0
        self.hist.reset()
        for b in self._bufs:
            b[:] = 0.0
        self._cur = 0
        self.k = 0
        self._restart_window()

    def _restart_window(self) -> None:
        self.svr.reset()
        self._pending = -1
        self._y_slot = -1
        self._last_add = -10
        self._run = 0
        self._usup_valid = False
        self._frozen_tb = None
        self.n_updates = 0

    def set_svr_enabled(self, on: bool) -> None:
        """``False``: impedance only (gamma = C_p xi). Turning it on starts an empty window."""
        if on and not self.svr_enabled:
            self._restart_window()
        if not on:
            self._run, self._last_add = 0, -10        # keeps the steady path off
        self.svr_enabled = bool(on)

    @property
    def window_full(self) -> bool:
        return self.svr.full

    @property
    def psi_max(self) -> float:
        """The largest kernel value of the last prediction (0 while the window fills)."""
        if not (self.svr_enabled and self.svr.n_active == self.W):
            return 0.0
        return float(self._kz[:self.W].max())

    @property
    def out(self) -> np.ndarray:
        """``[r2_j, r2_dot_j, gamma_j]`` of the last step (valid until the next step)."""
        return self._bufs[1 - self._cur]

    @property
    def state(self) -> np.ndarray:
        """``[r2, r2_dot]`` that the next step will output (its first 2 n_q entries)."""
        return self._bufs[self._cur]

    @property
    def out_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r2_j, r2_dot_j, gamma_j)`` of the last step, views valid until the next step."""
        return self._parts[1 - self._cur]

    @property
    def y_last(self) -> np.ndarray:
        """The newest regression target y (Eq. (31)); zeros before the first one."""
        if self._y_slot < 0:
            return np.zeros(self.n_q)
        return self.svr.Y[self._y_slot]

    # -- one sample ----------------------------------------------------------------------------
    def step(self, q: np.ndarray, z_delta: np.ndarray, xi: np.ndarray,
             learn: bool = True) -> np.ndarray:
        """One planner step (see the module docstring for the timing).

        Returns ``[r2_j, r2_dot_j, gamma_j]`` (a view, valid until the next step).
        """
        j, cur = self.k, self._cur
        st = self._bufs[cur]
        if self._kernel is not None and self._steady(j, learn):
            self._steady_compiled(j, cur, q, z_delta, xi)
        else:
            if j == 0:
                st[: self.n_q] = q
                st[self.n_q:] = 0.0
            self.hist.push(q, self._r_of[cur])
            self.C_p.dot(xi, self._cpxi)
            gamma = self._g_of[cur]
            if self.svr_enabled:
                self._svr_step(j, z_delta, learn, gamma)
            else:
                gamma[:] = self._cpxi                      # impedance only (Fig. 3a-b)
            self._A.dot(st, self._next[1 - cur])           # Eq. (21)
        if self.limits is not None:
            self._limit(cur, xi)
        self._cur = 1 - cur
        self.k = j + 1
        return st

    def _limit(self, cur: int, xi: np.ndarray) -> None:
        apply_limits(self, cur, xi)

    def _steady(self, j: int, learn: bool) -> bool:
        """The window is full of consecutive samples, learning goes on, no refine, and the lag
        sums are those of the previous sample (not so right after a resume): the case the
        compiled step covers."""
        return (learn and self._last_add == j - 1 and self._run >= self.W
                and self._frozen_tb is None and not self.refine_every
                and self.hist.sums_time == self.hist.t)

    def _svr_step(self, j: int, z_delta: np.ndarray, learn: bool, gamma: np.ndarray) -> None:
        svr = self.svr
        if self._pending >= 0:                              # step (1): y_(j-1), Eq. (31)
            y = svr.Y[self._pending]
            self._stencil.dot(self.hist.q3(), y)
            _add(y, z_delta, y)
            _subtract(y, self._cpxi, y)
            self._y_slot = self._pending
            self._pending = -1
        if not learn and self._frozen_tb is None:
            self._freeze()
        elif learn and self._frozen_tb is not None:
            self._frozen_tb = None
        can_add = learn and j >= self.m
        predict = svr.n_active == self.W
        fast = self._last_add == j - 1 and self._run >= svr.n_active
        if svr.n_active > 0 and (can_add or predict):
            self._kernel_column(j, fast)                    # step (3): psi, Eq. (38), (40)
            if learn:
                svr.P.dot(self._kz, self._z1)               # z_Pi,1 of Eq. (44)
        if predict:                                          # steps (2) and (4), Eq. (36), (39)
            if learn:
                svr.predict(self._z1, gamma)
            else:
                self._kz.dot(self._frozen_tb, gamma)
            _add(gamma, self._cpxi, gamma)
        else:
            gamma[:] = self._cpxi
        if can_add:                                          # step (5), Eq. (41)-(48)
            self._add(j, fast)

    def _steady_compiled(self, j: int, cur: int, q: np.ndarray, z_delta: np.ndarray,
                         xi: np.ndarray) -> None:
        """Steps (1)-(5) and Eq. (21) of a steady step in one compiled call
        (:func:`planners._svr_numba.steady_step`); then the same bookkeeping as
        :meth:`_svr_step`, by the history, the regressor and :meth:`_added`."""
        hist, svr = self.hist, self.svr
        try:
            bad = self._kernel(self.arena.buf, self._layout, q, z_delta, xi, hist.t,
                               svr.n_added, cur)
        except TypeError as err:
            raise TypeError(self._bad_types(q, z_delta, xi)) from err
        if bad:
            raise ValueError(f"SVRMotionPlanner.step: q, z_delta and xi must have n_q = "
                             f"{self.n_q} entries, found {len(q)}, {len(z_delta)}, {len(xi)}")
        hist.advance(sums=True)                  # the sample and its lag sums are written
        self._y_slot = self._pending             # step (1): y of the pending sample
        self._added(svr.slide(None, j, computed=True), j, fast=True)

    @staticmethod
    def _bad_types(*arrays: object) -> str:
        found = ", ".join(f"{type(a).__name__}"
                          + (f" of {a.dtype} {a.shape}" if isinstance(a, np.ndarray) else "")
                          for a in arrays)
        return ("SVRMotionPlanner.step (numba backend): q, z_delta and xi must be float64 "
                f"numpy vectors, found {found}; convert them or use backend='numpy'")

    def _kernel_column(self, j: int, fast: bool) -> None:
        """psi in slot order into ``_kz[:W]``: from the lag sums when the window holds
        u_(j-1), u_(j-2), ... (consecutive), else by explicit differences to the stored inputs."""
        W, kz = self.W, self._kz
        if fast:
            self.hist.update_sums()                          # -|u_j - u_(j-tau)|^2 / c_K^2
            r = self.svr.n_added % W                         # column c -> slot (c + r) % W
            _exp(self._S_lo[r], self._kz_hi[r])
            if r:
                _exp(self._S_hi[r], self._kz_lo[r])
            return
        if not self._usup_valid:
            self._materialize_support()
        np.subtract(self._usup, self.hist.u(j), out=self._ubuf)
        np.einsum("ij,ij->i", self._ubuf, self._ubuf, out=self._arg)
        self._arg *= self._neg_inv_cK2
        _exp(self._arg, kz[:W])

    def _materialize_support(self) -> None:
        for s, t in enumerate(self.svr.slot_time):
            if t >= 0:
                self._usup[s] = self.hist.u(int(t))
        self._usup_valid = True

    def _freeze(self) -> None:
        """Stop updating: keep Theta, b (Eq. (36)) and the support inputs fixed."""
        if self.svr.n_active and not self._usup_valid:
            self._materialize_support()
        theta, b = self.svr.theta_b()
        self._frozen_tb = np.vstack([theta, b])

    def _add(self, j: int, fast: bool) -> None:
        if self.svr.n_active == 0:
            self._z1[:] = 0.0
        self._added(self.svr.add(self._kz, self._z1, j), j, fast)

    def _added(self, slot: int, j: int, fast: bool) -> None:
        """Bookkeeping after sample j entered ``slot`` (both backends): the run of consecutive
        samples, the pending target, the support inputs, the optional refine."""
        self._run = self._run + 1 if self._last_add == j - 1 else 1
        self._last_add = j
        self._pending = slot
        self.n_updates += 1
        if fast or not self._usup_valid:
            self._usup_valid = False
        else:
            self._usup[slot] = self.hist.u(j)
        if self.refine_every and self.svr.full and self.n_updates % self.refine_every == 0:
            self._refine()

    def _refine(self) -> None:
        if not self._usup_valid:
            self._materialize_support()
        K = np.exp(rbf_sqdist_matrix(self._usup) * self._neg_inv_cK2)
        resid = self.svr.refine(K)
        log.debug("SVR planner: Pi^-1 refined at step %d, residual %.3g", self.k, resid)

    # -- inspection (tests, reports) -----------------------------------------------------------
    def theta_b(self) -> tuple[np.ndarray, np.ndarray]:
        """Theta (rows in slot order) and b of Eq. (36) for the current window and targets."""
        if self._frozen_tb is not None:
            return self._frozen_tb[:-1].copy(), self._frozen_tb[-1].copy()
        return self.svr.theta_b()


def _rebuild_planner(args: tuple, ints: dict, arrays: dict) -> SVRMotionPlanner:
    pl = SVRMotionPlanner(*args)
    n = min(pl.arena.buf.size, arrays["arena"].size)    # the backends' arenas share a prefix
    pl.arena.buf[:n] = arrays["arena"][:n]
    for (part, k), v in ints.items():
        setattr(getattr(pl, part) if part else pl, k, v)
    pl.svr.slot_time[:] = arrays["slot_time"]
    pl._usup[:] = arrays["usup"]
    pl._frozen_tb = arrays["frozen_tb"]
    return pl


class SVRPlannerParams(BlockParams):
    """Parameters of :class:`SVRPlanner`; defaults of Eq. (49)."""

    m: int = Field(25, ge=1, description="delays in the SVR input u (Eq. (23))")
    mu: int = Field(25, ge=1, description="delays of the training window (Eq. (28))")
    c_Q: float = Field(1e-4, gt=0, description="regularisation c_Q (Eq. (27), Q = I/c_Q)")
    c_K: float = Field(1.0, gt=0, description="RBF kernel width c_K (Eq. (38))")
    C_p: float | list[float] | list[list[float]] = Field(
        1.0, description="impedance matrix C_p (Eq. (29)): scalar (times I), diagonal or full")
    n_q: int = Field(2, ge=1, description="number of coordinates")
    update: bool = tunable(True, description="False stops updating Theta and b (Figs. 6-7)")
    mode: Literal["svr", "impedance"] = tunable("svr", description="impedance: gamma = C_p xi")
    refine_every: int = Field(0, ge=0, description="0 = the paper; N: clean Pi^-1 every N steps")
    r_min_rad: list[float] | None = Field(None, description="lower bound of r2 per coordinate "
                                                            "(the joint's range of motion)")
    r_max_rad: list[float] | None = Field(None, description="upper bound of r2 per coordinate")
    rd_max_rad_s: float | list[float] | None = Field(None, description="bound on |r2_dot|")
    rdd_max_rad_s2: float | list[float] | None = Field(None, description="bound on |gamma|")
    kernel_floor: float = Field(0.0, ge=0.0, lt=1.0,
                                description="the SVR term fades out as max(psi) falls from 1 to "
                                            "this floor (gamma -> C_fb xi); 0 = off")
    fallback_C_p: float | None = Field(None, gt=0.0, description="impedance gain C_fb of the "
                                                                 "fallback (times I); None: C_p")
    backend: Backend = Field("auto", description="steady step compiled by numba or in numpy "
                                                 "(auto: numba when it imports)")

    @field_validator("C_p")
    @classmethod
    def _finite(cls, v):
        if not np.all(np.isfinite(np.asarray(v, dtype=float))):
            raise ValueError(f"C_p must be finite, found {v!r}")
        return v

    @model_validator(mode="after")
    def _limits(self):
        if (self.r_min_rad is None) != (self.r_max_rad is None):
            raise ValueError("give both r_min_rad and r_max_rad, or neither")
        for name in ("r_min_rad", "r_max_rad", "rd_max_rad_s", "rdd_max_rad_s2"):
            v = getattr(self, name)
            if v is not None and isinstance(v, list) and len(v) != self.n_q:
                raise ValueError(f"{name} must have n_q = {self.n_q} entries, found {v}")
            if v is not None and name.startswith("rd") and np.any(np.asarray(v) <= 0):
                raise ValueError(f"{name} must be > 0, found {v}")
        if self.r_min_rad is not None and not np.all(np.asarray(self.r_min_rad)
                                                     < np.asarray(self.r_max_rad)):
            raise ValueError(f"r_min_rad must be below r_max_rad, found {self.r_min_rad} and "
                             f"{self.r_max_rad}")
        return self

    def motion_limits(self) -> MotionLimits:
        def vec(v):
            return None if v is None else tuple(np.broadcast_to(np.asarray(v, float),
                                                                (self.n_q,)).tolist())
        return MotionLimits(vec(self.r_min_rad), vec(self.r_max_rad), vec(self.rd_max_rad_s),
                            vec(self.rdd_max_rad_s2), self.kernel_floor, self.fallback_C_p)

    @model_validator(mode="after")
    def _cp_shape(self):
        Cp = matrix(self.C_p, self.n_q, "C_p")
        if not np.allclose(Cp, Cp.T, rtol=0, atol=1e-12 * max(1.0, np.abs(Cp).max())):
            raise ValueError(f"C_p must be symmetric (Eq. (29): C_p = C_p^T > 0), found {Cp}")
        if np.linalg.eigvalsh(Cp).min() <= 0:
            raise ValueError(f"C_p must be positive definite (Eq. (29)), eigenvalues "
                             f"{np.linalg.eigvalsh(Cp)}")
        return self


class SVRPlanner(Block):
    """Online LS-SVR motion planner (paper A), 250 Hz by default.

    Inputs: ``q`` (n_q, rad) = q_bar; ``z_delta`` (n_q, rad/s2) and ``xi`` (n_q, rad/s) from
    the controller (Eq. (25), (12b); values of the controller's previous step).
    Outputs: ``r`` = r2 (rad), ``rd`` = r2_dot (rad/s), ``rdd`` = r2_ddot = gamma (rad/s2),
    ``y`` (rad/s2, the newest regression target, Eq. (31)), ``window_full`` (1 once the window
    holds mu + 1 samples; the SVR term acts from the next step on). See the module docstring
    for timing, start-up and the update stop.
    """

    Params = SVRPlannerParams
    period_s = 0.004

    @classmethod
    def ports(cls, p: SVRPlannerParams) -> list:
        n = p.n_q
        return [Input("q", n, "rad", description="filtered coordinate q_bar"),
                Input("z_delta", n, "rad/s2", description="z_delta of Eq. (25), previous step"),
                Input("xi", n, "rad/s", description="xi of Eq. (12b)"),
                Output("r", n, "rad", description="planned reference r2"),
                Output("rd", n, "rad/s", description="r2_dot"),
                Output("rdd", n, "rad/s2", description="r2_ddot = gamma"),
                Output("y", n, "rad/s2", description="newest y (Eq. (31))"),
                Output("window_full", 1, "1", description="1 once the window is full"),
                Output("limited", 1, "1", description="1 when a bound on r2, r2_dot or gamma "
                                                      "acted in this step"),
                Output("fallback", 1, "1", description="weight of the fallback C_fb xi in gamma "
                                                       "(0: the SVR term, 1: far from the window)"),
                Output("psi_max", 1, "1", description="largest kernel value of psi (Eq. (40)) "
                                                      "in this step; 0 before the window fills")]

    def setup(self) -> None:
        n = self.p.n_q
        ins, outs = self.inputs, self.outputs
        self.q, self.z_delta, self.xi = ins["q"], ins["z_delta"], ins["xi"]
        self.r, self.rd, self.rdd, self.y = outs["r"], outs["rd"], outs["rdd"], outs["y"]
        self.window_full = outs["window_full"]
        self.limited, self.fallback = outs["limited"], outs["fallback"]
        self.psi_max = outs["psi_max"]
        self.core = SVRMotionPlanner(n, self.p.m, self.p.mu, self.p.c_Q, self.p.c_K,
                                     matrix(self.p.C_p, n, "C_p"), 1.0 / self.period_s,
                                     self.p.refine_every, self.p.backend,
                                     self.p.motion_limits())
        self.core.set_svr_enabled(self.p.mode == "svr")

    @property
    def backend(self) -> str:
        """The implementation of the steady step that runs: "numba" or "numpy"."""
        return self.core.backend

    def reset(self) -> None:
        super().reset()
        self.core.reset()
        self.core.set_svr_enabled(self.p.mode == "svr")

    def step(self, t: float) -> None:
        core = self.core
        out = core.step(self.q.v, self.z_delta.v, self.xi.v, self.p.update)
        if not _isfinite(out.dot(out)):             # a NaN or inf anywhere (or |out| > 1e154)
            raise ValueError(self._not_finite(t))
        r, rd, rdd = core.out_parts
        self.r.v[:] = r
        self.rd.v[:] = rd
        self.rdd.v[:] = rdd
        self.y.v[:] = core.y_last
        self.window_full.v[0] = (1.0 if core.svr.n_active == core.W and core.svr_enabled
                                 else 0.0)
        self.limited.v[0] = 1.0 if core.limited else 0.0
        self.fallback.v[0] = core.fallback
        self.psi_max.v[0] = core.psi_max

    def _not_finite(self, t: float) -> str:
        bad = [f"{p.name} = {p.v.tolist()}" for p in (self.q, self.z_delta, self.xi)
               if not np.isfinite(p.v).all()]
        if bad:
            return (f"SVRPlanner at t = {t:.6g} s: non-finite input {', '.join(bad)}; a NaN "
                    "would poison the window and Pi^-1 for good, so the run stops here")
        return (f"SVRPlanner at t = {t:.6g} s: the planned motion became non-finite or huge "
                f"(r, rd, rdd = {self.core.out.tolist()}) with finite inputs; the SVR "
                "diverged (check the closed loop: z_delta, xi and the exoskeleton share M2)")

    def retune(self) -> None:
        self.core.set_svr_enabled(self.p.mode == "svr")    # update is read in every step
