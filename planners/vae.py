"""The safety grader of paper B: a small VAE in numpy with analytic gradients, its anomaly score
s = f(q, tau_o) of Eq. (8) and the gradients Eq. (9) needs (PAPER_B.md §4.3).

Model
-----
Input x = standardized [q; tau_o] in R^(2n), one sample at a time (the paper's f(q, tau_o) has
no window). Encoder 2n -> 32 -> 32 (tanh) -> mu_z, log sigma_z^2 in R^2; decoder
2 -> 32 -> 32 (tanh) -> x_hat in R^(2n) (linear output). Training loss per sample
``1/2 ||x - x_hat||^2 + beta KL(N(mu_z, sigma_z^2) || N(0, I))`` with the reparametrisation
``z = mu_z + sigma_z eps``; seeded Adam (lr 2e-3, batch 256, 4000 steps by default); all
gradients by hand (backpropagation written out in :meth:`VAEGrader.loss_and_grad`; no
deep-learning framework, PAPER_B.md §6).

Score (Eq. (8)) on the deterministic path, so it is smooth:
``s = kappa * 1/2 ||x - dec(mu_z(x))||^2``; ``ds/dq`` (1/rad) and ``ds/dtau_o`` (1/(N.m)) by
backpropagation through decoder and encoder and the standardization (Eq. (9)). ``kappa`` is
calibrated so that the 99th percentile of healthy data is 2.5, below the onset of the
experiment's w(s) transition at 3.49 (Eq. (17); the paper gives no scale).

Speed: :meth:`VAEGrader.score_grad` is one compiled call with ``backend="numba"`` (the default
``"auto"`` when numba imports; :mod:`planners._vae_numba`), else numpy; both give the same
numbers to rounding (tested). ``benchmarks/bench_paper_b.py`` prints its cost.

Files: :meth:`VAEGrader.save` writes a plain .npz with the weights, the standardization,
kappa and the SHA-256 of the training data (:func:`planners._store.sha256_of` of the
(N, 2n) array [q, tau_o] in SI units).

:class:`SafetyGrader` is the 250 Hz block: inputs ``q[n]`` (rad), ``tau_o[n]`` (N.m); outputs
``s``, ``ds_dq[n]`` (1/rad), ``ds_dtau[n]`` (1/(N.m)).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from types import ModuleType
from typing import Literal

import numpy as np
from pydantic import Field, ValidationInfo, field_validator

from cosim.block import Block, BlockParams, Input, Output, file_path
from cosim.errors import ExocosimError
from cosim.kernels import CompiledBackend
from planners._store import load_npz, save_npz, sha256_of

__all__ = ["SafetyGrader", "VAEError", "VAEGrader"]

log = logging.getLogger(__name__)
FORMAT, VERSION = "exocosim.vae_grader", 1
_KERNELS = "planners._vae_numba"
Backend = Literal["auto", "numpy", "numba"]


class VAEError(ExocosimError, ValueError):
    """Bad grader settings, data or weights file; the message names the argument."""


def layer_shapes(n_in: int, hidden: int, latent: int) -> dict[str, tuple[int, ...]]:
    """Weight names and shapes in the order of the flat parameter vector."""
    return {"W1": (hidden, n_in), "b1": (hidden,), "W2": (hidden, hidden), "b2": (hidden,),
            "Wmu": (latent, hidden), "bmu": (latent,), "Wlv": (latent, hidden),
            "blv": (latent,), "D1": (hidden, latent), "d1": (hidden,),
            "D2": (hidden, hidden), "d2": (hidden,), "D3": (n_in, hidden), "d3": (n_in,)}


def _views(flat: np.ndarray, shapes: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    out, i = {}, 0
    for name, shape in shapes.items():
        size = math.prod(shape)
        out[name] = flat[i:i + size].reshape(shape)
        i += size
    return out


def _warm_up(module: ModuleType) -> None:
    """Compile the kernel (or load it from numba's cache) with the real argument types."""
    out = np.zeros(3)
    theta = np.zeros(sum(math.prod(s) for s in layer_shapes(2, 4, 1).values()))
    module.score_grad(np.zeros(1), np.zeros(1), theta, np.zeros(2), np.ones(2), 1.0, 1, 4, 1,
                      out)


class VAEGrader(CompiledBackend):
    """VAE anomaly grader over ``n_joints`` joints (x = [q; tau_o], 2n inputs).

    Parameters: ``hidden`` (32) and ``latent`` (2) sizes, ``beta`` (1) of the KL term, ``seed``
    of the weight initialisation, ``backend`` of :meth:`score_grad`.
    """

    KERNELS = _KERNELS
    KERNEL_PREPARE = _warm_up
    BACKEND_ERRORS = (VAEError, ImportError)

    def __init__(self, n_joints: int = 3, *, hidden: int = 32, latent: int = 2,
                 beta: float = 1.0, seed: int = 0, backend: Backend = "auto"):
        if n_joints < 1 or hidden < 1 or latent < 1:
            raise VAEError(f"VAEGrader: n_joints, hidden and latent must be >= 1, found "
                           f"{n_joints}, {hidden}, {latent}")
        if not beta >= 0:
            raise VAEError(f"VAEGrader: beta must be >= 0, found {beta}")
        self.n, self.hidden, self.latent, self.beta = int(n_joints), int(hidden), int(latent), \
            float(beta)
        self.n_in = 2 * self.n
        self.shapes = layer_shapes(self.n_in, self.hidden, self.latent)
        self.theta = np.zeros(sum(math.prod(s) for s in self.shapes.values()))
        self.w = _views(self.theta, self.shapes)
        rng = np.random.default_rng(seed)
        for name, shape in self.shapes.items():
            if name[0] in "WD":                                       # Glorot uniform
                lim = math.sqrt(6.0 / (shape[0] + shape[1]))
                self.w[name][:] = rng.uniform(-lim, lim, shape)
        self.mean = np.zeros(self.n_in)
        self.sd = np.ones(self.n_in)
        self.kappa = float("nan")
        self.data_sha256 = ""
        self.info: dict = {"seed": seed}
        self.use_backend(backend, "VAEGrader")
        self._out = np.zeros(1 + self.n_in)

    # copy and pickle (CompiledBackend drops and reloads the kernel module): ``w`` holds views
    # into ``theta``, which a copy would split, so it is rebuilt
    def __getstate__(self) -> dict:
        state = super().__getstate__()
        del state["w"]
        return state

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        self.w = _views(self.theta, self.shapes)

    # -- the network ---------------------------------------------------------------------------
    def encode(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        w = self.w
        h1 = np.tanh(x @ w["W1"].T + w["b1"])
        h2 = np.tanh(h1 @ w["W2"].T + w["b2"])
        return h1, h2, h2 @ w["Wmu"].T + w["bmu"], h2 @ w["Wlv"].T + w["blv"]

    def decode(self, z: np.ndarray) -> tuple[np.ndarray, ...]:
        w = self.w
        g1 = np.tanh(z @ w["D1"].T + w["d1"])
        g2 = np.tanh(g1 @ w["D2"].T + w["d2"])
        return g1, g2, g2 @ w["D3"].T + w["d3"]

    def loss_and_grad(self, x: np.ndarray, eps: np.ndarray) -> tuple[float, np.ndarray]:
        """Mean loss over the batch ``x`` (B, 2n) (standardized) with noise ``eps`` (B, latent),
        and its gradient with respect to the flat parameters (same layout as ``theta``)."""
        w, beta, B = self.w, self.beta, x.shape[0]
        h1, h2, mu, lv = self.encode(x)
        sig = np.exp(0.5 * lv)
        z = mu + sig * eps
        g1, g2, xh = self.decode(z)
        r = xh - x
        kl = 0.5 * (mu ** 2 + sig ** 2 - 1.0 - lv)
        loss = float((0.5 * np.sum(r ** 2) + beta * np.sum(kl)) / B)
        grad = np.zeros_like(self.theta)
        gw = _views(grad, self.shapes)
        dxh = r / B                                                    # decoder
        gw["D3"][:], gw["d3"][:] = dxh.T @ g2, dxh.sum(0)
        dc2 = (dxh @ w["D3"]) * (1 - g2 ** 2)
        gw["D2"][:], gw["d2"][:] = dc2.T @ g1, dc2.sum(0)
        dc1 = (dc2 @ w["D2"]) * (1 - g1 ** 2)
        gw["D1"][:], gw["d1"][:] = dc1.T @ z, dc1.sum(0)
        dz = dc1 @ w["D1"]
        dmu = dz + beta * mu / B                                        # reparametrisation, KL
        dlv = dz * eps * 0.5 * sig + beta * 0.5 * (sig ** 2 - 1.0) / B
        gw["Wmu"][:], gw["bmu"][:] = dmu.T @ h2, dmu.sum(0)            # encoder
        gw["Wlv"][:], gw["blv"][:] = dlv.T @ h2, dlv.sum(0)
        da2 = (dmu @ w["Wmu"] + dlv @ w["Wlv"]) * (1 - h2 ** 2)
        gw["W2"][:], gw["b2"][:] = da2.T @ h1, da2.sum(0)
        da1 = (da2 @ w["W2"]) * (1 - h1 ** 2)
        gw["W1"][:], gw["b1"][:] = da1.T @ x, da1.sum(0)
        return loss, grad

    # -- training ------------------------------------------------------------------------------
    def fit(self, q: np.ndarray, tau_o: np.ndarray, *, steps: int = 4000, batch: int = 256,
            lr: float = 2e-3, seed: int = 0, calibrate: bool = True) -> VAEGrader:
        """Train on healthy samples ``q`` (N, n) rad and ``tau_o`` (N, n) N.m with seeded Adam;
        then (``calibrate``) set kappa so that the data's 99th percentile score is 2.5."""
        raw = self._raw(q, tau_o, "fit")
        if steps < 1 or batch < 1 or not lr > 0:
            raise VAEError(f"VAEGrader.fit: steps, batch must be >= 1 and lr > 0, found "
                           f"{steps}, {batch}, {lr}")
        self.mean = raw.mean(0)
        self.sd = raw.std(0)
        if (self.sd <= 0).any():
            cols = [f"{'q' if i < self.n else 'tau_o'}[{i % self.n + 1}]"
                    for i in np.flatnonzero(self.sd <= 0)]
            raise VAEError(f"VAEGrader.fit: constant training column(s) {', '.join(cols)}: "
                           "cannot standardize")
        self.data_sha256 = sha256_of(raw)
        x = (raw - self.mean) / self.sd
        rng = np.random.default_rng(seed)
        m = np.zeros_like(self.theta)
        v = np.zeros_like(self.theta)
        b1, b2, e = 0.9, 0.999, 1e-8
        losses = []
        for it in range(1, steps + 1):
            idx = rng.integers(0, x.shape[0], min(batch, x.shape[0]))
            loss, g = self.loss_and_grad(x[idx], rng.standard_normal((idx.size, self.latent)))
            m = b1 * m + (1 - b1) * g                                  # Adam
            v = b2 * v + (1 - b2) * g * g
            self.theta -= lr * (m / (1 - b1 ** it)) / (np.sqrt(v / (1 - b2 ** it)) + e)
            losses.append(loss)
        self.info.update({"steps": steps, "batch": batch, "lr": lr, "train_seed": seed,
                          "n_samples": int(x.shape[0]),
                          "loss_first_100": float(np.mean(losses[:100])),
                          "loss_last_100": float(np.mean(losses[-100:]))})
        self.losses = np.asarray(losses)
        if calibrate:
            self.calibrate(q, tau_o)
        return self

    def calibrate(self, q: np.ndarray, tau_o: np.ndarray, percentile: float = 99.0,
                  target: float = 2.5) -> float:
        """kappa such that the ``percentile`` of healthy scores equals ``target``."""
        e = self.reconstruction_error(q, tau_o)
        p = float(np.percentile(e, percentile))
        if not p > 0:
            raise VAEError(f"VAEGrader.calibrate: the {percentile}th percentile of the "
                           f"reconstruction error is {p}; cannot scale it to {target}")
        self.kappa = target / p
        self.info.update({"calibration_percentile": percentile, "calibration_target": target})
        return self.kappa

    # -- the score (Eq. (8)) and its gradient (for Eq. (9)) -----------------------------------
    def _raw(self, q: np.ndarray, tau_o: np.ndarray, where: str) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        tau = np.atleast_2d(np.asarray(tau_o, dtype=float))
        if q.shape != tau.shape or q.shape[1] != self.n:
            raise VAEError(f"VAEGrader.{where}: q and tau_o must both have shape (N, {self.n}),"
                           f" found {q.shape} and {tau.shape}")
        raw = np.hstack([q, tau])
        if not np.isfinite(raw).all():
            r, c = np.argwhere(~np.isfinite(raw))[0]
            name = f"q[{c + 1}]" if c < self.n else f"tau_o[{c - self.n + 1}]"
            raise VAEError(f"VAEGrader.{where}: non-finite {name} in row {r}")
        return raw

    def reconstruction_error(self, q: np.ndarray, tau_o: np.ndarray) -> np.ndarray:
        """1/2 ||x - dec(mu_z(x))||^2 per row (the score without kappa)."""
        x = (self._raw(q, tau_o, "reconstruction_error") - self.mean) / self.sd
        xh = self.decode(self.encode(x)[2])[2]
        return 0.5 * np.sum((x - xh) ** 2, axis=1)

    def score(self, q: np.ndarray, tau_o: np.ndarray) -> np.ndarray:
        """s of Eq. (8) per row of q, tau_o (N, n)."""
        self._check_calibrated("score")
        return self.kappa * self.reconstruction_error(q, tau_o)

    def score_grad(self, q: np.ndarray, tau_o: np.ndarray) -> np.ndarray:
        """``[s, ds/dq (n), ds/dtau_o (n)]`` at one sample (a view, valid until the next call).

        q and tau_o are float64 vectors of length n; no checks here (this is the 250 Hz path;
        :meth:`score_grad_checked` checks)."""
        if self._nb is not None:
            self._nb.score_grad(q, tau_o, self.theta, self.mean, self.sd, self.kappa,
                                self.n, self.hidden, self.latent, self._out)
            return self._out
        return self._score_grad_numpy(q, tau_o)

    def score_grad_checked(self, q: np.ndarray, tau_o: np.ndarray) -> np.ndarray:
        self._check_calibrated("score_grad")
        raw = self._raw(q, tau_o, "score_grad")[0]
        return self.score_grad(np.ascontiguousarray(raw[:self.n]),
                               np.ascontiguousarray(raw[self.n:])).copy()

    def _score_grad_numpy(self, q: np.ndarray, tau_o: np.ndarray) -> np.ndarray:
        w = self.w
        x = (np.concatenate((q, tau_o)) - self.mean) / self.sd
        h1 = np.tanh(w["W1"] @ x + w["b1"])
        h2 = np.tanh(w["W2"] @ h1 + w["b2"])
        mu = w["Wmu"] @ h2 + w["bmu"]
        g1 = np.tanh(w["D1"] @ mu + w["d1"])
        g2 = np.tanh(w["D2"] @ g1 + w["d2"])
        r = w["D3"] @ g2 + w["d3"] - x                                 # x_hat - x
        dc2 = (r @ w["D3"]) * (1 - g2 * g2)                            # backpropagate r
        dc1 = (dc2 @ w["D2"]) * (1 - g1 * g1)
        da2 = ((dc1 @ w["D1"]) @ w["Wmu"]) * (1 - h2 * h2)
        dx = ((da2 @ w["W2"]) * (1 - h1 * h1)) @ w["W1"] - r
        out = self._out
        out[0] = self.kappa * 0.5 * (r @ r)
        out[1:] = self.kappa * dx / self.sd
        return out

    def _check_calibrated(self, where: str) -> None:
        if not np.isfinite(self.kappa):
            raise VAEError(f"VAEGrader.{where}: kappa is not set; call fit() (it calibrates) "
                           "or calibrate(), or load() a trained grader")

    # -- files ---------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        self._check_calibrated("save")
        meta = {"n_joints": self.n, "hidden": self.hidden, "latent": self.latent,
                "beta": self.beta, "kappa": self.kappa, "training_data_sha256": self.data_sha256,
                "standardization": "x = ([q; tau_o] - mean) / sd, SI units", **self.info}
        arrays = {**{k: v for k, v in self.w.items()}, "mean": self.mean, "sd": self.sd}
        return save_npz(path, FORMAT, VERSION, arrays, meta)

    @classmethod
    def load(cls, path: str | Path, backend: Backend = "auto") -> VAEGrader:
        probe = layer_shapes(2, 1, 1)
        arrays, meta = load_npz(path, FORMAT, VERSION, tuple(probe) + ("mean", "sd"))
        g = cls(meta["n_joints"], hidden=meta["hidden"], latent=meta["latent"],
                beta=meta["beta"], backend=backend)
        for name, shape in g.shapes.items():
            if arrays[name].shape != shape:
                raise VAEError(f"'{path}': weight {name} has shape {arrays[name].shape}, "
                               f"expected {shape} for n = {g.n}, hidden = {g.hidden}")
            g.w[name][:] = arrays[name]
        g.mean[:], g.sd[:] = arrays["mean"], arrays["sd"]
        g.kappa = float(meta["kappa"])
        g.data_sha256 = meta["training_data_sha256"]
        g.info = {k: v for k, v in meta.items() if k not in (
            "n_joints", "hidden", "latent", "beta", "kappa", "training_data_sha256",
            "format", "format_version", "standardization")}
        return g


class SafetyGraderParams(BlockParams):
    weights_file: str = Field(description="trained VAEGrader .npz (VAEGrader.save)")
    n: int = Field(3, ge=1, description="number of joints; must match the weights file")
    backend: Backend = Field("auto", description="score+gradient compiled by numba or numpy")

    @field_validator("weights_file")
    @classmethod
    def _exists(cls, v: str, info: ValidationInfo) -> str:
        return file_path(v, info, "VAEGrader weights")


class SafetyGrader(Block):
    """The VAE safety grader as a 250 Hz block (paper B, Eq. (8)-(9)).

    Inputs: ``q[n]`` (rad), ``tau_o[n]`` (N.m). Outputs: ``s`` (1), ``ds_dq[n]`` (1/rad),
    ``ds_dtau[n]`` (1/(N.m)). The weights file is read in setup.
    """

    Params = SafetyGraderParams
    period_s = 0.004

    @classmethod
    def ports(cls, p: SafetyGraderParams) -> list:
        n = p.n
        return [Input("q", n, "rad", description="joint angles"),
                Input("tau_o", n, "N.m", description="SEA output torque"),
                Output("s", 1, "1", description="anomaly score s (Eq. (8))"),
                Output("ds_dq", n, "1/rad", description="ds/dq (Eq. (9))"),
                Output("ds_dtau", n, "1/(N.m)", description="ds/dtau_o (Eq. (9))")]

    def setup(self) -> None:
        self.q, self.tau_o = self.inputs["q"], self.inputs["tau_o"]
        self.s, self.ds_dq = self.outputs["s"], self.outputs["ds_dq"]
        self.ds_dtau = self.outputs["ds_dtau"]
        self.grader = VAEGrader.load(self.p.weights_file, backend=self.p.backend)
        if self.grader.n != self.p.n:
            raise VAEError(f"SafetyGrader: weights file '{self.p.weights_file}' is for "
                           f"{self.grader.n} joints, the block has n = {self.p.n}")

    def step(self, t: float) -> None:
        q, tau = self.q.v, self.tau_o.v
        out = self.grader.score_grad(q, tau)
        if not math.isfinite(out[0]):
            raise VAEError(f"SafetyGrader at t = {t:.6g} s: score is {out[0]} for q = "
                           f"{q.tolist()}, tau_o = {tau.tolist()}")
        n = self.p.n
        self.s.v[0] = out[0]
        self.ds_dq.v[:] = out[1:1 + n]
        self.ds_dtau.v[:] = out[1 + n:]
