"""Band-limited multiple Fourier linear combiner (BMFLC), after Veluvolu & Ang (2011), ref. [25]
of paper A.

A tremor in a band [f_low, f_high] is modelled as a linear combination of sines and cosines at
fixed frequencies ``f_r = f_low + r * step`` (r = 0 .. n_f - 1, ``f_high`` included):

    x_k = [sin(2 pi f_r t_k) ..., cos(2 pi f_r t_k) ...]       (2 n_f,)
    y_k = w_k^T x_k                                            estimate (a priori)
    e_k = s_k - y_k
    w_{k+1} = w_k + 2 mu x_k e_k                               LMS update

Two uses in this project:

* :class:`BMFLC` / :class:`BMFLCBlock`: the standalone LMS estimator, for analysis of a tremor
  signal (feed it a high-passed coordinate, a tracking error or the tremor torque itself).
* :class:`HarmonicCompensator` (on :class:`FourierBasis`): the regressor columns that
  :class:`controllers.adaptive.AdaptiveController` appends to J_p when ``bmflc`` is on, so that
  the harmonic amplitudes are adapted by Eq. (11b) of paper A instead of by LMS (the paper's
  "BMFLC applied directly through the adaptive controller"), with band-limited input, leakage
  and anti-windup.

The basis is evaluated at the absolute time ``t = k * h`` handed to ``step`` (never an
accumulated phase), so results do not drift over long runs.
"""

from __future__ import annotations

import numpy as np
from pydantic import field_validator, model_validator

from cosim.block import Block, BlockParams, Input, Output, tunable

from ._common import ControllerConfigError


def band_frequencies(f_low_hz: float, f_high_hz: float, step_hz: float) -> np.ndarray:
    """The frequency grid ``f_low, f_low + step, ..., f_high`` in Hz (both ends included)."""
    if not (0.0 < f_low_hz < f_high_hz):
        raise ControllerConfigError(
            f"BMFLC band: expected 0 < f_low < f_high, found [{f_low_hz}, {f_high_hz}] Hz")
    if step_hz <= 0.0:
        raise ControllerConfigError(f"BMFLC step: must be > 0 Hz, found {step_hz}")
    n = int(np.floor((f_high_hz - f_low_hz) / step_hz + 1e-9)) + 1
    return f_low_hz + step_hz * np.arange(n)


class FourierBasis:
    """``x(t) = [sin(omega t), cos(omega t)]`` for the BMFLC frequency grid."""

    def __init__(self, frequencies_hz: np.ndarray):
        self.frequencies_hz = np.asarray(frequencies_hz, dtype=float)
        self.omega = 2.0 * np.pi * self.frequencies_hz
        self.n_f = self.omega.size
        self._x = np.zeros(2 * self.n_f)

    def __call__(self, t: float) -> np.ndarray:
        """The regressor at time ``t`` (s). Returns an internal buffer: copy it to keep it."""
        phase = self.omega * t
        np.sin(phase, out=self._x[: self.n_f])
        np.cos(phase, out=self._x[self.n_f:])
        return self._x


class HarmonicCompensator:
    """The BMFLC columns of J_p adapted by Eq. (11b) (paper A: "the amplitudes of the harmonic
    waves are the unknown parameters constantly estimated by the update law in Eq. (11b)"),
    with the protections the closed loop of Figs. 9-10 needs (see the analysis below).

    Per joint j and line r: ``u_j = sum_r W_jr^T x_r(t)`` (torque, N.m), and after each step

        e_j   = BP(xi_b,j)                 band-limited error (``band_hz``; None: xi_b itself)
        W    <- rho W - T g e x(t)^T       Eq. (11b), forward Euler, leakage rho = 1 - T sigma

    ``x(t) = [sin(omega t), cos(omega t)]`` at the absolute time (no accumulated phase).

    Why the protections (the loop as a linear filter)
    -------------------------------------------------
    With rho = 1 and no band-pass the law is exactly linear and time-invariant: since
    ``sin a sin b + cos a cos b = cos(a - b)``, ``u_k = -T g sum_r sum_(j<k) cos(omega_r (k - j) T)
    e_j``, i.e. the transfer function (z-domain, per joint)

        B(z) = -T g sum_r (z cos(omega_r T) - rho) / (z^2 - 2 rho z cos(omega_r T) + rho^2)

    (exact also with leakage), a bank of resonators, ~ -g s / (s^2 + omega_r^2) each. Above the
    band each acts like a stiffness: the bank of 31 lines is about 1.2 g N.m/rad per line at
    10 Hz, 18.9 N.m/rad for g = 0.5, against the 2-3 N.m/rad of the wrist and the wearer, and
    with the EKF's peaking near 10 Hz and the 4 ms hold that closes an unstable loop at about
    10.7 Hz (controllers/loop_analysis.py computes it). Hence: a per-line gain g chosen with
    the linearized loop, a band-pass on the error (out-of-band content, the tremor's 2nd
    harmonic, the disturbance above 10 Hz and the sensor noise do not drive the weights; the
    out-of-band gain falls with |BP|), leakage sigma (bounded weights under any persistent
    error), and no update while the actuators saturate (:meth:`update` is then skipped by the
    controller: anti-windup).
    """

    def __init__(self, frequencies_hz: np.ndarray, n_ch: int, gain: float, period_s: float,
                 leakage_per_s: float = 0.0, band_hz: tuple[float, float] | None = None):
        self.basis = FourierBasis(frequencies_hz)
        self.n_ch, self.T = int(n_ch), float(period_s)
        self.W = np.zeros((self.n_ch, 2 * self.basis.n_f))
        self.set_gains(gain, leakage_per_s)
        #: band-pass biquad [b0, b1, b2, a1, a2] (a0 = 1), or None; its state (n_ch, 2)
        self.sos = None if band_hz is None else bandpass_biquad(band_hz, period_s)
        self.zi = np.zeros((self.n_ch, 2))

    def set_gains(self, gain: float, leakage_per_s: float) -> None:
        self.c = self.T * float(gain)                 # T g of the Euler step
        self.rho = 1.0 - self.T * float(leakage_per_s)
        if not 0.0 < self.rho <= 1.0:
            raise ControllerConfigError(
                f"BMFLC leakage: 1 - T sigma = {self.rho:.6g} must be in (0, 1] "
                f"(sigma = {leakage_per_s} 1/s, T = {self.T} s)")

    def reset(self) -> None:
        self.W[:] = 0.0
        self.zi[:] = 0.0

    def torque(self, t: float) -> np.ndarray:
        """``W x(t)`` per channel, N.m (the regressor stays in ``basis._x`` for update)."""
        return self.W @ self.basis(t)

    def filter(self, e: np.ndarray) -> np.ndarray:
        """One sample of the band-pass (direct form II transposed), or ``e`` itself."""
        if self.sos is None:
            return e
        b0, b1, b2, a1, a2 = self.sos
        z = self.zi
        y = b0 * e + z[:, 0]
        z[:, 0] = (b1 * e - a1 * y) + z[:, 1]
        z[:, 1] = b2 * e - a2 * y
        return y

    def update(self, e: np.ndarray) -> None:
        """Eq. (11b) on the harmonic columns with the regressor of the last :meth:`torque`."""
        if self.rho != 1.0:
            self.W *= self.rho
        self.W -= self.c * np.outer(e, self.basis._x)


def bandpass_biquad(band_hz: tuple[float, float], period_s: float) -> np.ndarray:
    """[b0, b1, b2, a1, a2] of the 2nd-order Butterworth band-pass (scipy.signal.butter(1,
    band, "bandpass"), bilinear with prewarping) at the sampling period ``period_s``."""
    from scipy.signal import butter

    lo, hi = band_hz
    nyq = 0.5 / period_s
    if not 0.0 < lo < hi < nyq:
        raise ControllerConfigError(f"BMFLC input band: expected 0 < lo < hi < {nyq:g} Hz "
                                    f"(Nyquist of {period_s} s), found [{lo}, {hi}] Hz")
    b, a = butter(1, [lo, hi], btype="bandpass", fs=1.0 / period_s)
    return np.array([b[0], b[1], b[2], a[1], a[2]]) / a[0]


class BMFLC:
    """LMS BMFLC estimator for ``n_ch`` independent channels sharing one frequency grid.

    Parameters
    ----------
    f_low_hz, f_high_hz, step_hz:
        The band and its frequency step (default 3-6 Hz by 0.1 Hz: the tremor band of paper A).
    mu:
        LMS gain. Plain LMS is stable for ``0 < mu < 1 / n_f`` (the regressor has
        ``x^T x = n_f``); each weight converges with a time constant of about
        ``1 / mu`` samples.
    n_ch:
        Number of channels (e.g. 2 for RUD and FE).
    """

    def __init__(self, f_low_hz: float = 3.0, f_high_hz: float = 6.0, step_hz: float = 0.1,
                 mu: float = 0.01, n_ch: int = 1):
        if not mu > 0.0:
            raise ControllerConfigError(f"BMFLC mu: must be > 0, found {mu}")
        if n_ch < 1:
            raise ControllerConfigError(f"BMFLC n_ch: must be >= 1, found {n_ch}")
        self.basis = FourierBasis(band_frequencies(f_low_hz, f_high_hz, step_hz))
        if mu >= 1.0 / self.basis.n_f:
            raise ControllerConfigError(
                f"BMFLC mu: LMS is unstable for mu >= 1/n_f = {1.0 / self.basis.n_f:.4g} "
                f"with {self.basis.n_f} frequencies, found {mu}")
        self.mu = float(mu)
        self.n_ch = int(n_ch)
        self.w = np.zeros((self.n_ch, 2 * self.basis.n_f))

    def reset(self) -> None:
        self.w[:] = 0.0

    def estimate(self, t: float) -> np.ndarray:
        """The current estimate ``y = w^T x(t)`` per channel, without updating."""
        return self.w @ self.basis(t)

    def update(self, t: float, s: np.ndarray) -> np.ndarray:
        """One LMS step on the sample ``s`` (n_ch,) at time ``t``; returns the a priori
        estimate ``y_k`` (computed before the weights see ``s_k``)."""
        x = self.basis(t)
        y = self.w @ x
        e = np.asarray(s, dtype=float) - y
        self.w += (2.0 * self.mu) * np.outer(e, x)
        return y

    def run(self, t: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Run over a whole record: ``t`` (N,), ``s`` (N,) or (N, n_ch); returns the a priori
        estimates with the shape of ``s``."""
        s = np.asarray(s, dtype=float)
        flat = s.ndim == 1
        s2 = s.reshape(-1, 1) if flat else s
        if s2.shape != (len(t), self.n_ch):
            raise ControllerConfigError(
                f"BMFLC.run: expected s of shape ({len(t)},) or ({len(t)}, {self.n_ch}), "
                f"found {s.shape}")
        y = np.empty_like(s2)
        for k, tk in enumerate(t):
            y[k] = self.update(float(tk), s2[k])
        return y.ravel() if flat else y

    def amplitudes(self) -> np.ndarray:
        """Amplitude per channel and frequency, ``sqrt(a^2 + b^2)``, shape (n_ch, n_f)."""
        n = self.basis.n_f
        return np.hypot(self.w[:, :n], self.w[:, n:])


class BMFLCBlock(Block):
    """The LMS BMFLC as a block: input ``s`` (the signal to model), outputs ``s_hat`` (a priori
    estimate) and ``e = s - s_hat``. Runs at the sensor rate (1 ms) by default."""

    period_s = 0.001
    feedthrough = True

    class Params(BlockParams):
        n_ch: int = 2
        f_low_hz: float = 3.0
        f_high_hz: float = 6.0
        step_hz: float = 0.1
        #: LMS gain, tunable; LMS is stable for 0 < mu_lms < 1 / n_f (n_f frequencies)
        mu_lms: float = tunable(0.01)
        unit: str | None = "rad"

        @field_validator("n_ch")
        @classmethod
        def _positive(cls, v: int) -> int:
            if v < 1:
                raise ValueError(f"must be >= 1, found {v}")
            return v

        @model_validator(mode="after")
        def _band(self) -> BMFLCBlock.Params:
            if not (0.0 < self.f_low_hz < self.f_high_hz):
                raise ValueError(f"expected 0 < f_low_hz < f_high_hz, found "
                                 f"{self.f_low_hz}, {self.f_high_hz}")
            n_f = band_frequencies(self.f_low_hz, self.f_high_hz, self.step_hz).size
            if not 0.0 < self.mu_lms < 1.0 / n_f:
                raise ValueError(f"mu_lms must be in (0, 1/n_f = {1.0 / n_f:.4g}) with {n_f} "
                                 f"frequencies (LMS stability), found {self.mu_lms}")
            return self

    @classmethod
    def ports(cls, p: Params) -> list:
        return [Input("s", p.n_ch, p.unit, description="signal to estimate"),
                Output("s_hat", p.n_ch, p.unit, description="BMFLC a priori estimate"),
                Output("e", p.n_ch, p.unit, description="s - s_hat")]

    @classmethod
    def check(cls, p: Params, period_s: float) -> None:
        if p.f_high_hz >= 0.5 / period_s:
            raise ControllerConfigError(
                f"BMFLCBlock: f_high_hz = {p.f_high_hz} is at or above the Nyquist frequency "
                f"{0.5 / period_s:g} Hz of period {period_s} s")

    def setup(self) -> None:
        p = self.p
        self.est = BMFLC(p.f_low_hz, p.f_high_hz, p.step_hz, p.mu_lms, p.n_ch)
        self.s, self.s_hat, self.e = self.inputs["s"], self.outputs["s_hat"], self.outputs["e"]

    def reset(self) -> None:
        super().reset()
        self.est.reset()

    def step(self, t: float) -> None:
        y = self.est.update(t, self.s.v)
        self.s_hat.v[:] = y
        self.e.v[:] = self.s.v - y

    def retune(self) -> None:
        self.est.mu = float(self.p.mu_lms)
