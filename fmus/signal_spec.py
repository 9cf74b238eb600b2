"""Declarations of the three C signal FMUs: their variables, units, defaults and descriptions.

One table per FMU is the single source for both the generated C header (the ``Vars`` struct,
the value-reference table, start values and range checks) and ``modelDescription.xml`` of
either FMI version, so the two cannot disagree. Vector variables are scalars named
``name[1]..name[n]`` (FMI 2 array convention), ``n`` being the structural channel count.
The C models are in ``fmus/c``; the build is :mod:`fmus.signal_build`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

#: largest channel count a build accepts (the C sources assume it)
MAX_CHANNELS = 32
#: the Butterworth orders the sensor filter designs (coefficient vectors have MAX_ORDER + 1)
MAX_ORDER = 8

Start = float | int | bool | str | None


@dataclass(frozen=True)
class Var:
    """One FMI variable (or one vector of them).

    ``size`` is ``None`` for a scalar, ``"n"`` for one element per channel, or an int for a
    vector of fixed length. ``start`` is a value (the same for every element) or a function of
    ``n`` giving the start value(s). ``min``/``max`` go into the XML and into the generated
    C range check, which makes initialization fail with a message naming the variable.
    """

    name: str
    type: str  # Real | Integer | Boolean | String
    causality: str  # parameter | input | output | local
    variability: str  # fixed | tunable | continuous | discrete
    description: str
    start: Start | Callable[[int], Start | list[Start]] = None
    unit: str | None = None
    size: int | str | None = None
    min: float | None = None
    max: float | None = None
    #: the value must be strictly greater than min (the XML can only say min, inclusive)
    above_min: bool = False

    def length(self, n: int) -> int:
        if self.size is None:
            return 1
        return n if self.size == "n" else int(self.size)

    def names(self, n: int) -> list[str]:
        if self.size is None:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(1, self.length(n) + 1)]

    def starts(self, n: int) -> list[Start]:
        value = self.start(n) if callable(self.start) else self.start
        if isinstance(value, list):
            if len(value) != self.length(n):
                raise ValueError(f"start of {self.name} has {len(value)} values for "
                                 f"{self.length(n)} elements")
            return value
        return [value] * self.length(n)

    @property
    def has_start(self) -> bool:
        return self.causality in ("parameter", "input")


@dataclass(frozen=True)
class FMUSpec:
    name: str
    c_file: str
    description: str
    variables: tuple[Var, ...]
    #: the FMU accepts any communication step (False: only its step_s parameter)
    variable_step: bool = True
    default_step_s: float = 1e-3
    default_stop_s: float = 10.0
    #: extra files for resources/, as a function of n: {file name: text}
    resources: Callable[[int], dict[str, str]] = field(default=lambda n: {})


def _n(n: int) -> int:
    return n


def _common(seed_use: str) -> list[Var]:
    return [
        Var("n", "Integer", "parameter", "fixed",
            "number of channels; structural: fixed when the FMU is built (setting another "
            "value fails initialization)", start=_n, min=1, max=MAX_CHANNELS),
        Var("seed", "Integer", "parameter", "fixed",
            f"seed of the random streams ({seed_use}); each channel has its own stream",
            start=1),
    ]


SENSOR_FILTER = FMUSpec(
    name="sensor_filter",
    c_file="sensor_filter.c",
    variable_step=False,
    description=(
        "exocosim sensor and filter: per channel seeded additive noise (white, or band-limited "
        "above noise_corner_hz), optional quantization in encoder counts, and a Butterworth "
        "low-pass IIR (order 1-8, cutoff_hz) designed at initialization for step_s with the "
        "bilinear transform (as scipy.signal.butter), run as second-order sections. Outputs the "
        "filtered signal y and its backward-difference derivative dy. doStep(t, h) filters the "
        "sample u set before it and publishes y for that sample; h must equal step_s. With "
        "filter_on = false and noise = 0, y = u exactly."),
    variables=(
        Var("u", "Real", "input", "continuous", "measured signal", start=0.0, unit="rad",
            size="n"),
        Var("y", "Real", "output", "continuous", "noisy, quantized, filtered signal", unit="rad",
            size="n"),
        Var("dy", "Real", "output", "continuous",
            "derivative of y: backward difference (y_k - y_(k-1)) / h, 0 at the first step",
            unit="rad/s", size="n"),
        *_common("sensor noise"),
        Var("noise", "Integer", "parameter", "fixed",
            "0: no noise, 1: white Gaussian, 2: Gaussian band-limited above noise_corner_hz "
            "(2nd-order Butterworth high-pass)", start=0, min=0, max=2),
        Var("noise_std", "Real", "parameter", "fixed", "standard deviation of the noise",
            start=0.001, unit="rad", min=0.0),
        Var("noise_corner_hz", "Real", "parameter", "fixed",
            "corner frequency of band-limited noise (noise = 2)", start=10.0, unit="Hz",
            min=0.0, above_min=True),
        Var("quantization_counts", "Integer", "parameter", "fixed",
            "encoder counts per revolution (resolution 2 pi / counts rad); 0: no quantization",
            start=0, min=0),
        Var("filter_on", "Boolean", "parameter", "fixed",
            "apply the low-pass filter (false: y is the measured signal)", start=True),
        Var("order", "Integer", "parameter", "fixed", "order of the Butterworth low-pass",
            start=3, min=1, max=MAX_ORDER),
        Var("cutoff_hz", "Real", "parameter", "fixed",
            "-3 dB cutoff frequency of the low-pass; must be below 1 / (2 step_s)", start=2.0,
            unit="Hz", min=0.0, above_min=True),
        Var("step_s", "Real", "parameter", "fixed",
            "sample period the filter is designed for; every doStep must use it", start=1e-3,
            unit="s", min=0.0, above_min=True),
        Var("filter_init", "Integer", "parameter", "fixed",
            "initial filter state: 0 at rest at zero, 1 at rest at the first sample", start=1,
            min=0, max=1),
        Var("filter_b", "Real", "local", "fixed",
            "numerator of the designed low-pass b(z) (b[1] = b_0; zeros beyond order + 1)",
            unit="1", size=MAX_ORDER + 1),
        Var("filter_a", "Real", "local", "fixed",
            "denominator of the designed low-pass a(z) (a[1] = 1)", unit="1",
            size=MAX_ORDER + 1),
    ),
)

_TREMOR_BAND = "3-6 Hz by default"

TREMOR = FMUSpec(
    name="tremor",
    c_file="tremor.c",
    description=(
        "exocosim tremor and disturbance: per channel a seeded quasi-periodic tremor torque "
        f"tau in the band f_lo_hz..f_hi_hz ({_TREMOR_BAND}): one fundamental whose frequency "
        "and amplitude drift slowly, plus a second harmonic; and a separate disturbance torque: "
        "a sum of dist_components sinusoids in dist_f_lo_hz..dist_f_hi_hz (above 10 Hz by "
        "default), under the same slow amplitude drift. Both are closed-form functions of time "
        "(any step size); after doStep(t, h) "
        "the outputs are the values at t + h. |tau| <= amplitude_nm and |disturbance| <= "
        "dist_amplitude_nm."),
    variables=(
        Var("tau", "Real", "output", "continuous", "tremor torque", unit="N.m", size="n"),
        Var("disturbance", "Real", "output", "continuous", "disturbance torque", unit="N.m",
            size="n"),
        *_common("tremor and disturbance"),
        Var("enable", "Boolean", "parameter", "tunable", "tremor on (false: tau = 0)",
            start=True),
        Var("f_lo_hz", "Real", "parameter", "fixed", "lower edge of the tremor band", start=3.0,
            unit="Hz", min=0.0, above_min=True),
        Var("f_hi_hz", "Real", "parameter", "fixed", "upper edge of the tremor band", start=6.0,
            unit="Hz", min=0.0),
        Var("amplitude_nm", "Real", "parameter", "fixed",
            "peak tremor torque (bound on |tau|)", start=0.1, unit="N.m", min=0.0),
        Var("freq_drift_hz", "Real", "parameter", "fixed",
            "depth of the slow frequency drift of the tremor fundamental (kept inside the band)",
            start=0.3, unit="Hz", min=0.0),
        Var("freq_drift_rate_hz", "Real", "parameter", "fixed",
            "rate of the frequency drift (each channel: 0.5-1.5 times it)", start=0.1,
            unit="Hz", min=0.0),
        Var("amp_drift_ratio", "Real", "parameter", "fixed",
            "depth of the slow amplitude drift of tremor and disturbance: the envelope moves "
            "between 1 - ratio and 1",
            start=0.3, unit="1", min=0.0, max=1.0),
        Var("amp_drift_rate_hz", "Real", "parameter", "fixed",
            "rate of the amplitude drift (each channel: 0.5-1.5 times it)", start=0.2,
            unit="Hz", min=0.0),
        Var("harmonic2_ratio", "Real", "parameter", "fixed",
            "amplitude of the second harmonic relative to the fundamental", start=0.2,
            unit="1", min=0.0),
        Var("dist_enable", "Boolean", "parameter", "tunable",
            "disturbance on (false: disturbance = 0)", start=True),
        Var("dist_f_lo_hz", "Real", "parameter", "fixed", "lower edge of the disturbance band",
            start=10.0, unit="Hz", min=0.0),
        Var("dist_f_hi_hz", "Real", "parameter", "fixed", "upper edge of the disturbance band",
            start=30.0, unit="Hz", min=0.0),
        Var("dist_amplitude_nm", "Real", "parameter", "fixed",
            "peak disturbance torque (bound on |disturbance|)", start=0.02, unit="N.m",
            min=0.0),
        Var("dist_components", "Integer", "parameter", "fixed",
            "number of sinusoids in the disturbance", start=8, min=1, max=16),
    ),
)


def _example_table(n: int) -> dict[str, str]:
    """A demonstration intention for table mode: a smooth reach out and back on every
    channel over 10 s (minimum-jerk profile), sampled every 50 ms."""
    lines = ["# exocosim example intention: time (s), then r1 per channel (rad)",
             "t," + ",".join(f"r1_{c}" for c in range(1, n + 1))]
    for k in range(201):
        t = 0.05 * k
        s = t / 5.0 if t <= 5.0 else (10.0 - t) / 5.0
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        row = [f"{t:.3f}"] + [f"{0.4 * shape * (1.0 - 0.2 * c):.9f}" for c in range(n)]
        lines.append(",".join(row))
    return {"intention_example.csv": "\n".join(lines) + "\n"}


#: paper B's reach to the mouth (PAPER_B.md 4.2): peaks of J1, J2, J4 from rest, in degrees
REACH_PEAKS_DEG = (25.0, 50.0, 100.0)


def _reach_peaks(n: int) -> list[float]:
    """Default reach peaks: paper B's J1, J2, J4 on the first three channels, 0 on the rest."""
    return [math.radians(REACH_PEAKS_DEG[c]) if c < len(REACH_PEAKS_DEG) else 0.0
            for c in range(n)]


HUMAN = FMUSpec(
    name="human",
    c_file="human.c",
    resources=_example_table,
    description=(
        "exocosim human (the wearer): per channel an intention r1 (a seeded quasi-periodic "
        "signal, a sum of sinusoids in f_lo_hz..f_hi_hz with offset and amplitude; a CSV "
        "table interpolated linearly; or a repeated minimum-jerk reach from reach_rest to "
        "reach_peak and back) and a joint torque tau toward the target r_target: the PID of "
        "Eq. (7) of Wang & Barry (PD when ki = 0) or an impedance law with per-channel "
        "stiffness and damping, saturated at tau_max_nm. r_target = r1 for a healthy wearer; "
        "the impaired mode deviates it from r1 (amplitude scale, offset, time stretch), clips "
        "it to a limited range and adds damping. Over the hold window [hold_start_s, "
        "hold_end_s) the channels marked hold are held stiffly where they were when the hold "
        "began. Inputs are the true joint state q, qd. Timing: doStep(t, h) uses q(t), qd(t) "
        "set before it; afterwards r1, r1d, r_target, r_target_d are the values at t + h and "
        "tau the torque at t + h as far as the FMU knows it: the state predicted with the "
        "known velocity, q(t) + h qd(t), and the integral of the error updated exactly over "
        "the step (q first-order hold; the target integrated in closed form). Correct for any "
        "step size, e.g. the 4 ms of paper A. r1 is for evaluation only."),
    variables=(
        Var("q", "Real", "input", "continuous", "true joint angle", start=0.0, unit="rad",
            size="n"),
        Var("qd", "Real", "input", "continuous", "true joint velocity", start=0.0,
            unit="rad/s", size="n"),
        Var("tau", "Real", "output", "continuous", "human joint torque u1", unit="N.m",
            size="n"),
        Var("r1", "Real", "output", "continuous",
            "healthy intention (evaluation only: no exoskeleton block may read it)",
            unit="rad", size="n"),
        Var("r1d", "Real", "output", "continuous", "time derivative of the intention",
            unit="rad/s", size="n"),
        Var("r_target", "Real", "output", "continuous",
            "what the wearer tracks: r1 when healthy; in impaired mode r1 deviated "
            "(impaired_scale, impaired_offset, impaired_time_stretch) and clipped to "
            "[range_lo, range_hi] (evaluation only)", unit="rad", size="n"),
        Var("r_target_d", "Real", "output", "continuous",
            "time derivative of r_target (0 while clipped)", unit="rad/s", size="n"),
        Var("e_int", "Real", "local", "continuous",
            "integral of the tracking error q - r_target since the start, Eq. (8); it does "
            "not advance on a held channel during the hold", unit="rad.s", size="n"),
        Var("q_hold", "Real", "local", "continuous",
            "position a held channel is held at: q predicted at hold_start_s (0 before the "
            "hold begins)", unit="rad", size="n"),
        *_common("intention"),
        Var("intention", "Integer", "parameter", "fixed",
            "source of r1: 0 quasi-periodic band signal, 1 table_file, 2 minimum-jerk reach "
            "task", start=0, min=0, max=2),
        Var("intention_components", "Integer", "parameter", "fixed",
            "number of sinusoids of the band intention", start=5, min=1, max=16),
        Var("f_lo_hz", "Real", "parameter", "fixed", "lower edge of the intention band",
            start=0.2, unit="Hz", min=0.0, above_min=True),
        Var("f_hi_hz", "Real", "parameter", "fixed", "upper edge of the intention band",
            start=0.4, unit="Hz", min=0.0),
        Var("amplitude", "Real", "parameter", "fixed",
            "bound on |r1 - offset| of the band intention", start=0.3, unit="rad", size="n",
            min=0.0),
        Var("offset", "Real", "parameter", "fixed", "centre of the band intention", start=0.0,
            unit="rad", size="n"),
        Var("table_file", "String", "parameter", "fixed",
            "CSV of the intention for intention = 1: time (s), then one column per channel "
            "(rad); relative paths are looked up in the FMU's resources first (the FMU ships "
            "intention_example.csv)", start=""),
        Var("reach_rest", "Real", "parameter", "fixed",
            "rest pose of the reach task (intention = 2)", start=0.0, unit="rad", size="n"),
        Var("reach_peak", "Real", "parameter", "fixed",
            "peak of the reach task (intention = 2); default paper B's J1, J2, J4: 25, 50, "
            "100 deg on channels 1-3, 0 beyond", start=_reach_peaks, unit="rad", size="n"),
        Var("reach_duration_s", "Real", "parameter", "fixed",
            "duration T of one reach: out to reach_peak in T/2, back to reach_rest in T/2, "
            "minimum-jerk each way", start=6.0, unit="s", min=0.0, above_min=True),
        Var("reach_pause_s", "Real", "parameter", "fixed",
            "time at rest between two reaches", start=0.0, unit="s", min=0.0),
        Var("reach_repeats", "Integer", "parameter", "fixed",
            "number of reaches (0: forever); at rest after the last", start=0, min=0),
        Var("reach_start_s", "Real", "parameter", "fixed",
            "start of the first reach (at rest before it)", start=0.0, unit="s"),
        Var("law", "Integer", "parameter", "fixed",
            "0: PID of Eq. (7) with kp, ki, kd; 1: impedance with stiffness and damping",
            start=0, min=0, max=1),
        Var("kp", "Real", "parameter", "fixed", "proportional gain c_u1P, Eq. (49c)",
            start=1.0, unit="N.m/rad", min=0.0),
        Var("ki", "Real", "parameter", "fixed", "integral gain c_u1I, Eq. (49c) (0: PD)",
            start=0.0625, unit="N.m/(rad.s)", min=0.0),
        Var("kd", "Real", "parameter", "fixed", "derivative gain c_u1D, Eq. (49c)", start=0.25,
            unit="N.m.s/rad", min=0.0),
        Var("stiffness_nm_per_rad", "Real", "parameter", "fixed",
            "stiffness of the impedance law (law = 1)", start=1.0, unit="N.m/rad", size="n",
            min=0.0),
        Var("damping_nms_per_rad", "Real", "parameter", "fixed",
            "damping of the impedance law (law = 1)", start=0.25, unit="N.m.s/rad", size="n",
            min=0.0),
        Var("tau_max_nm", "Real", "parameter", "fixed", "saturation of |tau|", start=10.0,
            unit="N.m", min=0.0, above_min=True),
        Var("impaired", "Boolean", "parameter", "fixed",
            "impaired mode: the target deviates from r1, extra damping and a limited range "
            "per channel", start=False),
        Var("impaired_scale", "Real", "parameter", "fixed",
            "impaired mode: scale of the movement about the intention's centre (offset, "
            "reach_rest, or the table's first row)", start=1.0, unit="1", size="n", min=0.0),
        Var("impaired_offset", "Real", "parameter", "fixed",
            "impaired mode: offset of the target from the scaled intention", start=0.0,
            unit="rad", size="n"),
        Var("impaired_time_stretch", "Real", "parameter", "fixed",
            "impaired mode: the target runs this many times slower than r1 (from "
            "reach_start_s for the reach task, from t = 0 otherwise)", start=1.0, unit="1",
            min=0.0, above_min=True),
        Var("impaired_damping_nms_per_rad", "Real", "parameter", "fixed",
            "extra joint damping in impaired mode (0: joint not affected)", start=0.0,
            unit="N.m.s/rad", size="n", min=0.0),
        Var("range_lo", "Real", "parameter", "fixed",
            "lower end of the range of motion in impaired mode", start=-2 * math.pi,
            unit="rad", size="n"),
        Var("range_hi", "Real", "parameter", "fixed",
            "upper end of the range of motion in impaired mode", start=2 * math.pi,
            unit="rad", size="n"),
        Var("range_stiffness_nm_per_rad", "Real", "parameter", "fixed",
            "stiffness of the torque pushing back outside the range in impaired mode",
            start=10.0, unit="N.m/rad", min=0.0),
        Var("hold", "Boolean", "parameter", "fixed",
            "the channel is held stiffly during the hold window (paper B, Fig. 9)",
            start=False, size="n"),
        Var("hold_start_s", "Real", "parameter", "fixed",
            "start of the hold window [hold_start_s, hold_end_s)", start=0.0, unit="s"),
        Var("hold_end_s", "Real", "parameter", "fixed",
            "end of the hold window (equal to hold_start_s: no hold)", start=0.0, unit="s"),
        Var("hold_stiffness_nm_per_rad", "Real", "parameter", "fixed",
            "stiffness holding a held channel at q_hold", start=200.0, unit="N.m/rad",
            min=0.0),
        Var("hold_damping_nms_per_rad", "Real", "parameter", "fixed",
            "damping of a held channel", start=5.0, unit="N.m.s/rad", min=0.0),
    ),
)

SPECS: dict[str, FMUSpec] = {s.name: s for s in (SENSOR_FILTER, TREMOR, HUMAN)}

#: unit name -> SI base-unit exponents (FMI BaseUnit attributes)
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad.s": {"rad": 1, "s": 1},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m/(rad.s)": {"kg": 1, "m": 2, "s": -3, "rad": -1},
}
