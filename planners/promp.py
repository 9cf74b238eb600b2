"""Probabilistic movement primitive of paper B, Eq. (3)-(7), learned by EM with a MAP
inverse-Wishart prior (PAPER_B.md §4.1, after the paper's [15], [16]).

Model
-----
Phase ``z = t / T`` in [0, 1]. Per joint i the observation is ``[q_i, dq_i/dz]``: positions and
velocities in *phase units* (PAPER_B.md §1 (4)); at playback duration T the physical velocity
is ``qd = (dq/dz) / T``, the acceleration ``(d2q/dz2) / T^2``.

* Basis (Eq. (4)): ``b_j(z) = exp(-(z - c_j)^2 / (2 sigma_b^2))``, normalised
  ``phi_j = b_j / sum_l b_l``; D per joint, ``c_j = linspace(0, 1, D)``, ``sigma_b = 1/(D-1)``.
* ``y_t = Psi_t^T omega + eps_y`` (Eq. (3)), ``Psi_t = blockdiag_i([phi(z_t), phi'(z_t)])``,
  omega (D n) joint-major, ``y_t`` interleaved ``(q_1, q_1', q_2, ...)``, ``eps_y ~ N(0, Sigma_y)``
  with Sigma_y diagonal (2n).
* ``omega ~ N(mu, Sigma)``; a trajectory's distribution is Eq. (6),
  ``N(Psi^T mu, Psi^T Sigma Psi + Sigma_y)``; the plan is its mean (Eq. (7) read as
  ``q_d = position rows of Psi^T mu``).

EM (demonstrations j = 1..k on one phase grid of N_z points; Phi the stacked Psi_t^T)
-----------------------------------------------------------------------------------------
* E-step: ``S = (Sigma^-1 + Phi^T Sy^-1 Phi)^-1`` (the same for every demonstration, as they
  share the grid), ``m_j = S (Sigma^-1 mu + Phi^T Sy^-1 y_j)``.
* M-step: ``mu = mean_j m_j``; ``Sigma = (Lambda0 + sum_j [(m_j - mu)(m_j - mu)^T + S]) /
  (nu0 + k + Dn + 1)`` (the mode under an inverse-Wishart prior IW(Lambda0, nu0));
  ``Sigma_y = diag((1 / (k N_z)) sum_{j,t} [r r^T + Psi_t^T S Psi_t])``, floored at
  ``sigma_y2_min`` (the constrained maximiser, so EM stays monotone).
* Objective: the log posterior ``sum_j log N(y_j; Phi mu, Phi Sigma Phi^T + Sy) + log IW(Sigma)``
  up to a constant; it never decreases (tested). Stop when it improves by less than ``tol``
  (relative) or after ``max_iter`` iterations.
* Everything runs on sufficient statistics (``B^T q_j``, ``q_j^T q_j`` per joint, the basis
  Gram matrices), so an iteration costs O(k D^2 n + (Dn)^3), not O(k N_z).

The prior (a departure from PAPER_B.md §4.1, which proposes nu0 = Dn + 2)
--------------------------------------------------------------------------
With nu0 = Dn + 2 and k = 7 the divisor is nu0 + k + Dn + 1 = 100: Sigma becomes about 7 % of the
demonstrations' scatter covariance, and the +-1 / +-2 sigma bands hold about 17 % / 35 % of
held-out demonstrations instead of 68 % / 95 % (F7 fails; tests/planners/test_promp.py keeps
that measurement). Any proper IW prior has nu0 > Dn - 1 and so shrinks as strongly in 45
dimensions. The default here is ``nu0 = -(Dn + 2)``, the improper IW-form prior
``p(Sigma) ~ |Sigma|^(1/2) exp(-tr(Lambda0 Sigma^-1) / 2)`` whose mode is
``Sigma = (Lambda0 + scatter) / (k - 1)``: the unbiased covariance of the demonstrations' weights,
kept positive definite by ``Lambda0`` (needed since k = 7 < Dn = 45); held-out coverage is then
about 66 % / 96 % (F7). It is still MAP-EM with the monotone log posterior above; ``nu0`` stays
a parameter (``-(Dn + 1)`` is maximum likelihood, divisor k). ``Lambda0 = lambda0 I`` with
``lambda0 = 1e-4 (Dn + 2)`` as PAPER_B.md sets it. The divisor must be positive, so the
default needs k >= 2 demonstrations.

Individualization (PAPER_B.md §4.8): :meth:`ProMP.append` adds a demonstration and reruns EM
warm-started from the current parameters (the paper's arrow "mu^(k) <- mu^(k+1)" read the
other way round).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cosim.errors import ExocosimError
from planners._store import load_npz, save_npz

__all__ = ["ProMP", "ProMPError", "gaussian_basis"]

FORMAT, VERSION = "exocosim.promp", 1


class ProMPError(ExocosimError, ValueError):
    """Bad ProMP settings or data (shapes, grids, phases); the message names the argument."""


def gaussian_basis(z: np.ndarray, n_basis: int, width: float | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised Gaussian basis of Eq. (4) and its first two phase derivatives.

    Returns ``phi, dphi, ddphi`` of shape (len(z), D). ``width`` = sigma_b (default 1/(D-1)).
    """
    z = np.atleast_1d(np.asarray(z, dtype=float))[:, None]
    c = np.linspace(0.0, 1.0, n_basis)[None, :]
    s2 = (width if width is not None else 1.0 / max(n_basis - 1, 1)) ** 2
    d = z - c
    b = np.exp(-d ** 2 / (2 * s2))
    db = -d / s2 * b
    ddb = (d ** 2 / s2 ** 2 - 1.0 / s2) * b
    B, dB, ddB = b.sum(1, keepdims=True), db.sum(1, keepdims=True), ddb.sum(1, keepdims=True)
    phi = b / B
    dphi = (db * B - b * dB) / B ** 2
    ddphi = (ddb / B - 2 * db * dB / B ** 2 - b * ddB / B ** 2 + 2 * b * dB ** 2 / B ** 3)
    return phi, dphi, ddphi


class ProMP:
    """ProMP over ``n_joints`` joints with ``n_basis`` basis functions per joint.

    Parameters
    ----------
    n_joints, n_basis: n and D (defaults 3 and 15: 45 weights).
    width: sigma_b of the basis (default 1/(D-1)).
    nu0, lambda0: IW prior (see the module docstring; defaults -(Dn+2) and 1e-4 (Dn+2)).
    sigma_y2_min: floor of each diagonal entry of Sigma_y (rad^2; demonstrations that lie
        exactly in the basis would otherwise drive Sigma_y to 0).
    """

    def __init__(self, n_joints: int = 3, n_basis: int = 15, *, width: float | None = None,
                 nu0: float | None = None, lambda0: float | None = None,
                 sigma_y2_min: float = 1e-10):
        if n_joints < 1 or n_basis < 2:
            raise ProMPError(f"ProMP: n_joints must be >= 1 and n_basis >= 2, found "
                             f"{n_joints}, {n_basis}")
        if width is not None and not width > 0:
            raise ProMPError(f"ProMP: width (sigma_b) must be > 0, found {width}")
        if not sigma_y2_min > 0:
            raise ProMPError(f"ProMP: sigma_y2_min must be > 0, found {sigma_y2_min}")
        self.n, self.D = int(n_joints), int(n_basis)
        self.dim = self.n * self.D
        self.width = float(width) if width is not None else 1.0 / (self.D - 1)
        self.nu0 = float(nu0) if nu0 is not None else -(self.dim + 2.0)
        self.lambda0 = float(lambda0) if lambda0 is not None else 1e-4 * (self.dim + 2)
        if not self.lambda0 > 0:
            raise ProMPError(f"ProMP: lambda0 must be > 0, found {self.lambda0}")
        self.sigma_y2_min = float(sigma_y2_min)
        self.mu = np.zeros(self.dim)
        self.Sigma = np.eye(self.dim) * self.lambda0
        self.sigma_y2 = np.full(2 * self.n, 1e-4)
        self.q_demos = np.zeros((0, 0, self.n))
        self.dq_demos = np.zeros((0, 0, self.n))
        self.history: list[float] = []
        self.iterations = 0

    # -- basis on the data grid and sufficient statistics -------------------------------------
    @property
    def k(self) -> int:
        """Number of demonstrations the model holds."""
        return self.q_demos.shape[0]

    @property
    def n_z(self) -> int:
        return self.q_demos.shape[1]

    def _basis_grid(self) -> tuple[np.ndarray, np.ndarray]:
        phi, dphi, _ = gaussian_basis(np.linspace(0.0, 1.0, self.n_z), self.D, self.width)
        return phi, dphi

    def _stats(self) -> None:
        phi, dphi = self._basis_grid()
        self._gram = (phi.T @ phi, dphi.T @ dphi)                   # (D, D) each
        # projections B^T y per demo and joint: (k, D, n)
        self._proj = (np.einsum("td,ktn->kdn", phi, self.q_demos),
                      np.einsum("td,ktn->kdn", dphi, self.dq_demos))

    def _check_data(self, q: np.ndarray, dq_dz: np.ndarray, what: str
                    ) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq_dz, dtype=float)
        if q.ndim == 2:
            q, dq = q[None], dq[None] if dq.ndim == 2 else dq
        if q.ndim != 3 or q.shape[2] != self.n or dq.shape != q.shape:
            raise ProMPError(f"ProMP.{what}: q and dq_dz must have shape (k, N_z, {self.n}) "
                             f"(or (N_z, {self.n}) for one demonstration), found {q.shape} "
                             f"and {dq.shape}")
        if q.shape[1] < self.D:
            raise ProMPError(f"ProMP.{what}: N_z = {q.shape[1]} phase points, fewer than the "
                             f"{self.D} basis functions")
        if what == "append" and q.shape[1] != self.n_z:
            raise ProMPError(f"ProMP.{what}: the new demonstrations have N_z = {q.shape[1]}, "
                             f"the model's have {self.n_z}; resample to one grid")
        for name, a in (("q", q), ("dq_dz", dq)):
            bad = np.argwhere(~np.isfinite(a))
            if bad.size:
                j, t, i = bad[0]
                raise ProMPError(f"ProMP.{what}: non-finite {name} in demonstration {j}, "
                                 f"phase point {t}, joint {i + 1}")
        return q, dq

    # -- learning ------------------------------------------------------------------------------
    def fit(self, q: np.ndarray, dq_dz: np.ndarray, *, max_iter: int = 200, tol: float = 1e-6,
            sigma_y2: np.ndarray | None = None) -> ProMP:
        """Learn from demonstrations ``q``, ``dq_dz`` (k, N_z, n) on ``z = linspace(0, 1, N_z)``.

        Cold start (ridge least squares, PAPER_B.md §4.1), then EM. ``sigma_y2`` (2n, in the
        interleaved order of Eq. (3)) holds Sigma_y fixed instead of learning it.
        """
        q, dq = self._check_data(q, dq_dz, "fit")
        self.q_demos, self.dq_demos = q, dq
        self._stats()
        self._init_ridge()
        return self._em(max_iter, tol, sigma_y2)

    def append(self, q: np.ndarray, dq_dz: np.ndarray, *, max_iter: int = 200,
               tol: float = 1e-6, sigma_y2: np.ndarray | None = None) -> ProMP:
        """Add demonstration(s) and rerun EM warm-started from the current parameters."""
        if self.k == 0:
            return self.fit(q, dq_dz, max_iter=max_iter, tol=tol, sigma_y2=sigma_y2)
        q, dq = self._check_data(q, dq_dz, "append")
        self.q_demos = np.concatenate([self.q_demos, q])
        self.dq_demos = np.concatenate([self.dq_demos, dq])
        self._stats()
        return self._em(max_iter, tol, sigma_y2)

    def _init_ridge(self) -> None:
        """omega_j = (Phi^T Phi + 1e-6 I)^-1 Phi^T y_j; mu, Sigma (+1e-4 I), Sigma_y."""
        A = self._gram[0] + self._gram[1] + 1e-6 * np.eye(self.D)
        W = np.linalg.solve(A, self._proj[0] + self._proj[1])       # (k, D, n)
        W = W.transpose(0, 2, 1).reshape(self.k, self.dim)          # joint-major
        self.mu = W.mean(0)
        cov = np.cov(W.T) if self.k > 1 else np.zeros((self.dim, self.dim))
        self.Sigma = cov + 1e-4 * np.eye(self.dim)
        S0 = np.zeros((self.dim, self.dim))
        self.sigma_y2 = self._residual_var(W, S0)

    def _residual_sq(self, M: np.ndarray) -> np.ndarray:
        """sum_j ||y_jc - B_c m_j||^2 per channel c (2n, interleaved), from the residuals
        themselves (sums of squares of the data would cancel to rounding noise)."""
        phi, dphi = self._basis_grid()
        W = M.reshape(self.k, self.n, self.D)
        out = np.empty(2 * self.n)
        out[0::2] = ((self.q_demos - np.einsum("td,kid->kti", phi, W)) ** 2).sum((0, 1))
        out[1::2] = ((self.dq_demos - np.einsum("td,kid->kti", dphi, W)) ** 2).sum((0, 1))
        return out

    def _residual_var(self, M: np.ndarray, S: np.ndarray) -> np.ndarray:
        """Diagonal Sigma_y of the M-step, floored: (1/(k N_z)) sum (r^2 + Psi^T S Psi)."""
        D = self.D
        trace = np.empty(2 * self.n)
        for i in range(self.n):
            Sii = S[i * D:(i + 1) * D, i * D:(i + 1) * D]
            trace[2 * i] = np.sum(Sii * self._gram[0])
            trace[2 * i + 1] = np.sum(Sii * self._gram[1])
        out = (self._residual_sq(M) + self.k * trace) / (self.k * self.n_z)
        return np.maximum(out, self.sigma_y2_min)

    def _G_b(self, sigma_y2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """G = Phi^T Sy^-1 Phi (block-diagonal) and b_j = Phi^T Sy^-1 y_j (k, Dn)."""
        D, n = self.D, self.n
        G = np.zeros((self.dim, self.dim))
        b = np.empty((self.k, n, D))
        for i in range(n):
            sp, sv = sigma_y2[2 * i], sigma_y2[2 * i + 1]
            G[i * D:(i + 1) * D, i * D:(i + 1) * D] = self._gram[0] / sp + self._gram[1] / sv
            b[:, i, :] = self._proj[0][:, :, i] / sp + self._proj[1][:, :, i] / sv
        return G, b.reshape(self.k, self.dim)

    def _em(self, max_iter: int, tol: float, sigma_y2: np.ndarray | None) -> ProMP:
        fixed = sigma_y2 is not None
        if fixed:
            sigma_y2 = np.asarray(sigma_y2, dtype=float)
            if sigma_y2.shape != (2 * self.n,) or not (sigma_y2 > 0).all():
                raise ProMPError(f"ProMP.fit: sigma_y2 must be {2 * self.n} positive "
                                 f"variances (q_1, dq_1/dz, q_2, ...), found {sigma_y2}")
            self.sigma_y2 = sigma_y2.copy()
        k, d = self.k, self.dim
        if self.nu0 + k + d + 1 <= 0:
            raise ProMPError(f"ProMP: {k} demonstration(s) with nu0 = {self.nu0:g} give the "
                             f"M-step divisor nu0 + k + Dn + 1 = {self.nu0 + k + d + 1:g}; it "
                             f"must be > 0 (the default prior needs k >= 2)")
        self.history = [self.log_posterior()]
        self.iterations = 0
        for _ in range(max_iter):
            G, b = self._G_b(self.sigma_y2)
            _, S, M = self._e_step(_inv_spd(self.Sigma), G, b)       # E-step: S, m_j (rows)
            self.mu = M.mean(0)                                       # M-step
            R = M - self.mu
            self.Sigma = _sym((self.lambda0 * np.eye(d) + R.T @ R + k * S)
                              / (self.nu0 + k + d + 1))
            if not fixed:
                self.sigma_y2 = self._residual_var(M, S)
            self.iterations += 1
            self.history.append(self.log_posterior())
            if abs(self.history[-1] - self.history[-2]) <= tol * abs(self.history[-2]):
                break
        return self

    def _e_step(self, Sinv: np.ndarray, G: np.ndarray, b: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cholesky factor of S^-1 = Sigma^-1 + G, S, and the posterior means m_j (rows)."""
        L = np.linalg.cholesky(Sinv + G)
        Li = np.linalg.solve(L, np.eye(self.dim))
        S = Li.T @ Li
        return L, S, (Sinv @ self.mu + b) @ S

    def log_posterior(self) -> float:
        """sum_j log N(y_j; Phi mu, C) + log IW(Sigma), C = Phi Sigma Phi^T + Sy (Eq. (6)), up
        to a constant. log det C by the determinant lemma; the quadratic form as
        ``||y_j - Phi m_j||^2_(Sy^-1) + (m_j - mu)^T Sigma^-1 (m_j - mu)`` (the Woodbury identity
        in a form without cancellation), so no N_z-size matrix is formed."""
        k, d = self.k, self.dim
        G, b = self._G_b(self.sigma_y2)
        Sinv = _inv_spd(self.Sigma)
        L, _, M = self._e_step(Sinv, G, b)
        logdet_S = -2.0 * np.log(np.diag(L)).sum()
        logdet_Sigma = 2.0 * np.log(np.diag(np.linalg.cholesky(self.Sigma))).sum()
        logdet_C = self.n_z * np.log(self.sigma_y2).sum() + logdet_Sigma - logdet_S
        R = M - self.mu
        quad = (self._residual_sq(M) / self.sigma_y2).sum() + np.einsum("kd,de,ke->", R, Sinv, R)
        n_obs = self.n_z * 2 * self.n
        loglik = -0.5 * (k * (n_obs * math.log(2 * math.pi) + logdet_C) + quad)
        prior = -0.5 * ((self.nu0 + d + 1) * logdet_Sigma + self.lambda0 * np.trace(Sinv))
        return float(loglik + prior)

    # -- the distribution over trajectories ----------------------------------------------------
    def weights_of_joint(self, i: int) -> slice:
        return slice(i * self.D, (i + 1) * self.D)

    def trajectory(self, z: np.ndarray | float, duration_s: float = 1.0, *,
                   noise: bool = True) -> dict[str, np.ndarray]:
        """Mean and std of q (rad), qd (rad/s) and the mean qdd (rad/s^2) at phases ``z`` for
        playback duration ``duration_s`` (Eq. (6)): arrays (len(z), n). ``noise`` adds Sigma_y
        to the variances, as Eq. (6) does. Phases outside [0, 1] are an error."""
        z = np.atleast_1d(np.asarray(z, dtype=float))
        if ((z < -1e-12) | (z > 1 + 1e-12)).any() or not np.isfinite(z).all():
            raise ProMPError(f"ProMP.trajectory: phase must lie in [0, 1], found "
                             f"{z[(z < 0) | (z > 1) | ~np.isfinite(z)][:3]}")
        if not duration_s > 0:
            raise ProMPError(f"ProMP.trajectory: duration_s must be > 0, found {duration_s}")
        phi, dphi, ddphi = gaussian_basis(z, self.D, self.width)
        mu = self.mu.reshape(self.n, self.D).T                       # (D, n)
        out = {"q": phi @ mu, "qd": dphi @ mu / duration_s, "qdd": ddphi @ mu / duration_s ** 2}
        var_q = np.empty((z.size, self.n))
        var_v = np.empty((z.size, self.n))
        for i in range(self.n):
            Sii = self.Sigma[self.weights_of_joint(i), self.weights_of_joint(i)]
            var_q[:, i] = np.einsum("td,de,te->t", phi, Sii, phi)
            var_v[:, i] = np.einsum("td,de,te->t", dphi, Sii, dphi)
        if noise:
            var_q += self.sigma_y2[0::2]
            var_v += self.sigma_y2[1::2]
        out["q_std"] = np.sqrt(var_q)
        out["qd_std"] = np.sqrt(var_v) / duration_s
        return out

    def mean(self, z: np.ndarray, duration_s: float) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
        """The plan of Eq. (7): mean q (rad), qd (rad/s), qdd (rad/s^2) at phases ``z`` (m,)
        in [0, 1] for duration ``duration_s``, arrays (m, n); no checks (the planner's path)."""
        phi, dphi, ddphi = gaussian_basis(z, self.D, self.width)
        mu = self.mu.reshape(self.n, self.D).T
        return phi @ mu, dphi @ mu / duration_s, ddphi @ mu / duration_s ** 2

    def psi(self, z: float) -> np.ndarray:
        """Psi_z^T (2n, Dn) of Eq. (3)-(4), rows interleaved (q_1, dq_1/dz, q_2, ...)."""
        phi, dphi, _ = gaussian_basis(np.array([z]), self.D, self.width)
        H = np.zeros((2 * self.n, self.dim))
        for i in range(self.n):
            H[2 * i, self.weights_of_joint(i)] = phi[0]
            H[2 * i + 1, self.weights_of_joint(i)] = dphi[0]
        return H

    def conditioned(self, z: float, q: Sequence[float] | None = None,
                    dq_dz: Sequence[float] | None = None, std: float = 1e-6) -> ProMP:
        """A copy conditioned on a via-point at phase ``z``: observed ``q`` (rad) and/or
        ``dq_dz`` (rad per unit phase), NaN entries unobserved, observation std ``std``.

        Gaussian closed form: K = Sigma H^T (H Sigma H^T + std^2 I)^-1,
        mu' = mu + K (y - H mu), Sigma' = Sigma - K H Sigma.
        """
        if not 0.0 <= z <= 1.0:
            raise ProMPError(f"ProMP.conditioned: phase z must lie in [0, 1], found {z}")
        if not std > 0:
            raise ProMPError(f"ProMP.conditioned: std must be > 0, found {std}")
        y = np.full(2 * self.n, np.nan)
        for off, vals, name in ((0, q, "q"), (1, dq_dz, "dq_dz")):
            if vals is not None:
                vals = np.asarray(vals, dtype=float)
                if vals.shape != (self.n,):
                    raise ProMPError(f"ProMP.conditioned: {name} needs {self.n} values (NaN "
                                     f"= unobserved), found shape {vals.shape}")
                y[off::2] = vals
        rows = np.flatnonzero(np.isfinite(y))
        if rows.size == 0:
            raise ProMPError("ProMP.conditioned: nothing observed (give q and/or dq_dz)")
        H = self.psi(z)[rows]
        Sy = H @ self.Sigma @ H.T + std ** 2 * np.eye(rows.size)
        K = np.linalg.solve(Sy, H @ self.Sigma).T
        out = copy.deepcopy(self)
        out.mu = self.mu + K @ (y[rows] - H @ self.mu)
        out.Sigma = _sym(self.Sigma - K @ H @ self.Sigma)
        return out

    def sample(self, rng: np.random.Generator, count: int, z: np.ndarray,
               duration_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``count`` trajectories with omega ~ N(mu, Sigma): q (count, len(z), n) rad and qd
        (rad/s at duration ``duration_s``); Sigma_y noise is not added."""
        w = rng.multivariate_normal(self.mu, self.Sigma, size=count, method="cholesky")
        phi, dphi, _ = gaussian_basis(np.asarray(z, dtype=float), self.D, self.width)
        W = w.reshape(count, self.n, self.D)
        return (np.einsum("td,knd->ktn", phi, W),
                np.einsum("td,knd->ktn", dphi, W) / duration_s)

    # -- evaluation helpers (F7, F8, individualization) ----------------------------------------
    def fraction_within(self, q: np.ndarray, k_sigma: float) -> float:
        """Fraction of the points of demonstrations ``q`` (m, N_z, n), on z = linspace(0, 1,
        N_z), that lie within mean +- k_sigma std of the position distribution (Eq. (6))."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 2:
            q = q[None]
        tr = self.trajectory(np.linspace(0.0, 1.0, q.shape[1]))
        return float(np.mean(np.abs(q - tr["q"]) <= k_sigma * tr["q_std"]))

    def rmse(self, q: np.ndarray) -> np.ndarray:
        """Per-joint RMS of (mean - q) over a trajectory q (N_z, n) on z = linspace(0, 1, N_z),
        in rad."""
        q = np.asarray(q, dtype=float)
        mean = self.trajectory(np.linspace(0.0, 1.0, q.shape[0]))["q"]
        return np.sqrt(np.mean((mean - q) ** 2, axis=0))

    # -- files ---------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """A plain .npz: mu, Sigma, sigma_y2, the demonstrations, JSON metadata."""
        meta = {"n_joints": self.n, "n_basis": self.D, "width": self.width, "nu0": self.nu0,
                "lambda0": self.lambda0, "sigma_y2_min": self.sigma_y2_min,
                "n_demos": self.k, "n_z": self.n_z, "iterations": self.iterations,
                "log_posterior": self.history[-1] if self.history else None,
                "layout": "omega joint-major (D per joint); sigma_y2 interleaved q_i, dq_i/dz; "
                          "velocities in phase units"}
        arrays = {"mu": self.mu, "Sigma": self.Sigma, "sigma_y2": self.sigma_y2,
                  "q_demos": self.q_demos, "dq_demos": self.dq_demos}
        return save_npz(path, FORMAT, VERSION, arrays, meta)

    @classmethod
    def load(cls, path: str | Path) -> ProMP:
        arrays, meta = load_npz(path, FORMAT, VERSION,
                                ("mu", "Sigma", "sigma_y2", "q_demos", "dq_demos"))
        pm = cls(meta["n_joints"], meta["n_basis"], width=meta["width"], nu0=meta["nu0"],
                 lambda0=meta["lambda0"], sigma_y2_min=meta["sigma_y2_min"])
        if arrays["mu"].shape != (pm.dim,) or arrays["Sigma"].shape != (pm.dim, pm.dim):
            raise ProMPError(f"'{path}': mu {arrays['mu'].shape} and Sigma "
                             f"{arrays['Sigma'].shape} do not fit {pm.n} joints x {pm.D} basis")
        pm.mu, pm.Sigma, pm.sigma_y2 = arrays["mu"], arrays["Sigma"], arrays["sigma_y2"]
        pm.q_demos, pm.dq_demos = arrays["q_demos"], arrays["dq_demos"]
        pm.iterations = int(meta.get("iterations") or 0)
        if pm.k:
            pm._stats()
            pm.history = [pm.log_posterior()]
        return pm


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + a.T)


def _inv_spd(a: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive definite matrix through its Cholesky factor."""
    L = np.linalg.cholesky(a)
    Li = np.linalg.solve(L, np.eye(a.shape[0]))
    return Li.T @ Li
