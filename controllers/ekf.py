"""Wrist-kinematics estimate: a kinematic Kalman filter in EKF form that estimates q, qd (and
qdd) from the noisy joint-angle sensor. This stands in for the "wrist kinematic identification"
(WKI) of paper A (ref. [23], an EKF run along the controller before the 2 Hz IIR filter).

What it assumes
---------------
* Each joint is independent and follows a kinematic random-walk model, not the wrist dynamics:
  ``constant_acceleration`` (default): state (q, qd, qdd), the jerk is white noise of spectral
  density ``process_psd`` (rad^2/s^5), i.e. a Wiener-process acceleration model;
  ``constant_velocity``: state (q, qd), white acceleration of density ``process_psd``
  (rad^2/s^3). Both are discretised exactly at the filter period T (the usual
  ``Q = psd * [[T^5/20, T^4/8, T^3/6], [T^4/8, T^3/3, T^2/2], [T^3/6, T^2/2, T]]``).
* The measurement is the joint angle itself, ``y = q + v`` with white noise ``v`` of standard
  deviation ``meas_std_rad``. It does not identify the joint axes (the ellipsoidal-joint
  parameters of ref. [23]) and does not use the actuator angles.
* With these linear models the EKF's Jacobians are the constant F and H, so the EKF equations are
  exactly those of the Kalman filter; the predict/update code below is the EKF's, written for a
  batch of independent joints.
* Start: the first sample initialises the state to (y_0, 0, 0) with covariance
  diag(meas_std^2, init_std_rate^2, init_std_accel^2): the Kalman update of an uninformative
  (infinite-variance) prior on q with the given priors on the rates.

``steady_state: true`` uses the limit gain of the Riccati recursion (computed at setup by
iterating it to convergence) instead of the time-varying gain from the start. In the default
time-varying mode (``freeze_gain: true``) the gain is frozen once the recursion has reached its
floating-point fixed point (the gain of two successive samples bitwise equal, after about 1 s
with the defaults): the output is then the exact recursion's, at the cost of the steady-state
filter.

The bandwidth of the default tuning is about ``(psd / (meas_std^2 T))^(1/6)`` rad/s, about
11 Hz with the defaults (psd 1e4, 0.01 rad, 1 ms). Like every constant-acceleration Kalman
filter it peaks near its bandwidth: in steady state the gain from y to q_hat is 1.01 at 3 Hz,
1.06 at 4.7 Hz, 1.15 at 6 Hz and about 1.5 at 10 Hz. So the 3-6 Hz tremor is kept nearly
unchanged (BMFLC needs it; the IIR filter after the EKF takes it out of q_bar) and white sensor
noise is reduced about threefold in RMS. A lower psd (1e3) puts the peak (1.4) inside the tremor
band and exaggerates the tremor by 20-40 %.

Speed: ``backend: auto`` (default) runs the block's step as one numba-compiled call
(:func:`controllers._ekf_numba.ekf_step`: the check of y, predict, update and the outputs),
the numpy step of :class:`KinematicKF` being the reference it is tested against; they agree
to rounding (see that module). Medians of one step (benchmarks/bench_controllers.py, AMD
EPYC, 2 joints): gain frozen 24 -> 2.6 us, gain still varying 80 -> 3.1 us.
"""

from __future__ import annotations

from types import ModuleType
from typing import Literal

import numpy as np
from pydantic import field_validator, model_validator

from cosim.block import Block, BlockParams, Input, Output
from cosim.errors import BlockError
from cosim.kernels import CompiledBackend

from ._common import ControllerConfigError, vector


def kinematic_model(kind: str, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Transition F and unit-density process covariance Q1 (multiply by the psd) of one joint."""
    if kind == "constant_acceleration":
        F = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
        Q1 = np.array([[T**5 / 20, T**4 / 8, T**3 / 6],
                       [T**4 / 8, T**3 / 3, T**2 / 2],
                       [T**3 / 6, T**2 / 2, T]])
    elif kind == "constant_velocity":
        F = np.array([[1.0, T], [0.0, 1.0]])
        Q1 = np.array([[T**3 / 3, T**2 / 2], [T**2 / 2, T]])
    else:
        raise ControllerConfigError(f"unknown motion_model {kind!r}; expected "
                                    "'constant_acceleration' or 'constant_velocity'")
    return F, Q1


class KinematicKF:
    """Batch of independent per-joint kinematic filters (state (n_q, d), covariance
    (n_q, d, d)), measurement H = [1, 0, ...].

    :meth:`step` is the numpy reference; :meth:`step_numba` the same step as one compiled
    call that also writes the estimates into three output arrays. Both keep their state in
    the same attributes, so they can alternate.
    """

    def __init__(self, kind: str, T: float, psd: np.ndarray, meas_std: np.ndarray,
                 init_std_rate: float, init_std_accel: float, steady_state: bool = False,
                 freeze_gain: bool = True):
        self.F, Q1 = kinematic_model(kind, T)
        self.d = self.F.shape[0]
        self.n = psd.size
        self.Q = psd[:, None, None] * Q1                     # (n, d, d)
        self.r = meas_std**2                                 # (n,)
        p0 = [0.0, init_std_rate**2, init_std_accel**2][: self.d]
        self.P0 = np.broadcast_to(np.diag(p0), (self.n, self.d, self.d)).copy()
        self.P0[:, 0, 0] = self.r
        self.freeze_gain = bool(freeze_gain)
        self.K_fixed = self.steady_gain() if steady_state else None
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros((self.n, self.d))
        self.P = self.P0.copy()
        self._K_prev = np.zeros((self.n, self.d))
        self._K_buf = np.zeros((self.n, self.d))
        # started, has a frozen gain, freeze_gain, k, frozen_at (-1: none): the numba step's
        # state; the attributes below read and write it
        self._state = np.array([0, 0, int(self.freeze_gain), 0, -1], dtype=np.int64)
        self.K_ss = self.K_fixed

    # -- state shared by the numpy and the numba step ----------------------------------------
    @property
    def started(self) -> bool:
        return bool(self._state[0])

    @started.setter
    def started(self, value: bool) -> None:
        self._state[0] = int(value)

    @property
    def K_ss(self) -> np.ndarray | None:
        """The frozen (or steady-state) gain (n, d), None while the gain still varies."""
        return self._K_buf if self._state[1] else None

    @K_ss.setter
    def K_ss(self, value: np.ndarray | None) -> None:
        if value is not None:
            self._K_buf[:] = value
        self._state[1] = int(value is not None)

    @property
    def frozen_at(self) -> int | None:
        """Sample at which the time-varying gain converged and was frozen (None: not yet)."""
        return None if self._state[4] < 0 else int(self._state[4])

    @frozen_at.setter
    def frozen_at(self, value: int | None) -> None:
        self._state[4] = -1 if value is None else int(value)

    @property
    def _k(self) -> int:
        return int(self._state[3])

    @_k.setter
    def _k(self, value: int) -> None:
        self._state[3] = value

    def step_numba(self, kernels: ModuleType, y: np.ndarray, q_hat: np.ndarray,
                   qd_hat: np.ndarray, qdd_hat: np.ndarray) -> bool:
        """:meth:`step` by :func:`controllers._ekf_numba.ekf_step` (``kernels`` is that
        module), writing x[:, 0], x[:, 1] and (d = 3) x[:, 2] into the three float64 arrays.
        Returns False, changing nothing, when y is not finite."""
        status = kernels.ekf_step(y, self.x, self.P, self.F, self.Q, self.r, self._K_prev,
                                  self._K_buf, self._state, q_hat, qd_hat, qdd_hat)
        if status == 2:
            raise ControllerConfigError(f"KinematicKF.step_numba: state size {self.d}; the "
                                        "kernel covers 2 (constant_velocity) and 3 "
                                        "(constant_acceleration)")
        return status == 0


    def step(self, y: np.ndarray) -> np.ndarray:
        """Predict to this sample (except the first) and update with y (n,). Returns x."""
        if not self.started:
            self.x[:] = 0.0
            self.x[:, 0] = y
            self.started = True
            return self.x
        self._k += 1
        F = self.F
        self.x = self.x @ F.T                                # predict: x = F x
        innov = y - self.x[:, 0]
        if self.K_ss is not None:
            self.x += self.K_ss * innov[:, None]
            return self.x
        self.P = F @ self.P @ F.T + self.Q                   # P = F P F^T + Q
        S = self.P[:, 0, 0] + self.r                         # H P H^T + R
        K = self.P[:, :, 0] / S[:, None]                     # P H^T S^-1
        self.x += K * innov[:, None]
        if self.freeze_gain and np.array_equal(K, self._K_prev):
            self.K_ss, self.frozen_at = K.copy(), self._k    # converged: freeze the gain
        self._K_prev = K
        IKH = np.broadcast_to(np.eye(self.d), self.P.shape).copy()
        IKH[:, :, 0] -= K                                    # I - K H
        self.P = (IKH @ self.P @ IKH.transpose(0, 2, 1)
                  + self.r[:, None, None] * K[:, :, None] * K[:, None, :])   # Joseph form
        return self.x

    def steady_gain(self, tol: float = 1e-13, max_iter: int = 1_000_000) -> np.ndarray:
        """Limit of the time-varying gain, by iterating the Riccati recursion (n, d)."""
        F, P = self.F, self.P0.copy()
        K_old = np.zeros((self.n, self.d))
        for _ in range(max_iter):
            P = F @ P @ F.T + self.Q
            K = P[:, :, 0] / (P[:, 0, 0] + self.r)[:, None]
            P = P - K[:, :, None] * P[:, 0, :][:, None, :]
            if np.max(np.abs(K - K_old) / (np.abs(K) + 1e-300)) < tol:
                return K
            K_old = K
        raise ControllerConfigError("EKFKinematics: the Riccati recursion did not converge")


class EKFKinematics(Block, CompiledBackend):
    """Estimate q, qd (and qdd) of each joint from the noisy measured angle ``y``."""

    period_s = 0.001
    feedthrough = True
    KERNELS = "controllers._ekf_numba"
    BACKEND_ERRORS = (ControllerConfigError, ControllerConfigError)

    class Params(BlockParams):
        n_q: int = 2
        motion_model: Literal["constant_acceleration", "constant_velocity"] = (
            "constant_acceleration")
        #: white jerk (CA, rad^2/s^5) or acceleration (CV, rad^2/s^3) spectral density
        process_psd: float | list[float] = 1.0e4
        meas_std_rad: float | list[float] = 0.01
        init_std_rate: float = 1.0       # rad/s
        init_std_accel: float = 10.0     # rad/s^2
        steady_state: bool = False
        freeze_gain: bool = True         # freeze the gain once it stops changing
        #: "auto": the numba step when numba imports; "numpy": the reference step
        backend: Literal["auto", "numpy", "numba"] = "auto"

        @field_validator("n_q")
        @classmethod
        def _n_q(cls, v: int) -> int:
            if v < 1:
                raise ValueError(f"must be >= 1, found {v}")
            return v

        @field_validator("init_std_rate", "init_std_accel")
        @classmethod
        def _nonneg(cls, v: float) -> float:
            if not v >= 0.0:
                raise ValueError(f"must be >= 0, found {v}")
            return v

        @model_validator(mode="after")
        def _positive_vectors(self) -> EKFKinematics.Params:
            for name in ("process_psd", "meas_std_rad"):
                a = vector(getattr(self, name), self.n_q, name)
                if np.any(~np.isfinite(a)) or np.any(a <= 0.0):
                    raise ValueError(f"{name} must be > 0, found {getattr(self, name)}")
            return self

    @classmethod
    def ports(cls, p: Params) -> list:
        n = p.n_q
        return [Input("y", n, "rad", description="measured joint angles"),
                Output("q_hat", n, "rad"), Output("qd_hat", n, "rad/s"),
                Output("qdd_hat", n, "rad/s2", description="0 with constant_velocity")]

    def setup(self) -> None:
        p, where = self.p, type(self).__name__
        n = p.n_q
        psd = vector(p.process_psd, n, "process_psd", where)
        std = vector(p.meas_std_rad, n, "meas_std_rad", where)
        self.kf = KinematicKF(p.motion_model, float(self.period_s), psd, std,
                              p.init_std_rate, p.init_std_accel, p.steady_state,
                              p.freeze_gain)
        self.y = self.inputs["y"]
        self.q_hat, self.qd_hat = self.outputs["q_hat"], self.outputs["qd_hat"]
        self.qdd_hat = self.outputs["qdd_hat"]
        self.use_backend(p.backend, where)

    def reset(self) -> None:
        super().reset()
        self.kf.reset()

    def step(self, t: float) -> None:
        if self._nb is not None:
            if not self.kf.step_numba(self._nb, self.y.v, self.q_hat.v, self.qd_hat.v,
                                      self.qdd_hat.v):
                self._not_finite(t)
            return
        if not np.all(np.isfinite(self.y.v)):
            self._not_finite(t)
        x = self.kf.step(self.y.v)
        self.q_hat.v[:] = x[:, 0]
        self.qd_hat.v[:] = x[:, 1]
        if x.shape[1] > 2:
            self.qdd_hat.v[:] = x[:, 2]

    def _not_finite(self, t: float) -> None:
        raise BlockError(f"{type(self).__name__} at t = {t:.6g} s: measurement y is not "
                         f"finite: {self.y.v.tolist()}")
