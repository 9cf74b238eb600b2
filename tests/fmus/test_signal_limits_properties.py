"""The signal FMUs stay inside the limits they declare, for any parameters and inputs
(hypothesis): the human's |tau| <= tau_max_nm and |r1 - offset| <= amplitude (its target
r_target inside the range when impaired), the tremor's |tau| <= amplitude_nm and |disturbance| <=
dist_amplitude_nm at any time, the sensor's quantization error <= half a count."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

fixture_ok = settings(max_examples=30, deadline=None,
                      suppress_health_check=[HealthCheck.function_scoped_fixture])
gain = st.floats(0.0, 200.0)


def _wild(seed: int, steps: int, scale: float) -> np.ndarray:
    """Inputs that jump around: a random walk plus spikes, two channels."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(0.0, 0.05 * scale, (steps, 2)), axis=0)
    spikes = rng.choice([0.0, 1.0], (steps, 2), p=[0.95, 0.05]) * rng.normal(0, scale, (steps, 2))
    return walk + spikes


@fixture_ok
@given(seed=st.integers(0, 2**31 - 1), kp=gain, ki=gain, kd=gain,
       tau_max=st.floats(0.01, 50.0), law=st.sampled_from([0, 1]),
       amplitude=st.tuples(st.floats(0.0, 1.5), st.floats(0.0, 1.5)),
       offset=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
       impaired=st.booleans(), lo=st.floats(-1.0, 0.0), width=st.floats(0.05, 2.0),
       scale=st.sampled_from([0.1, 3.0, 100.0]))
def test_human_torque_and_intention_stay_inside_their_limits(
        signal_fmu, open_fmu, run_fmu, seed, kp, ki, kd, tau_max, law, amplitude, offset,
        impaired, lo, width, scale):
    d = open_fmu(signal_fmu("human", "2.0"), name=f"h{seed}")
    d.setup({"seed": seed, "kp": kp, "ki": ki, "kd": kd, "tau_max_nm": tau_max, "law": law,
             "stiffness_nm_per_rad[1]": kp, "stiffness_nm_per_rad[2]": kp,
             "damping_nms_per_rad[1]": kd, "damping_nms_per_rad[2]": kd,
             "amplitude[1]": amplitude[0], "amplitude[2]": amplitude[1],
             "offset[1]": offset[0], "offset[2]": offset[1], "impaired": impaired,
             "range_lo[1]": lo, "range_lo[2]": lo, "range_hi[1]": lo + width,
             "range_hi[2]": lo + width})
    steps, h = 300, 4e-3
    q, qd = _wild(seed, steps, scale), _wild(seed + 1, steps, 10 * scale)
    out = run_fmu(d, {"q[1]": q[:, 0], "q[2]": q[:, 1], "qd[1]": qd[:, 0], "qd[2]": qd[:, 1]},
                  ["tau[1]", "tau[2]", "r1[1]", "r1[2]", "r_target[1]", "r_target[2]"], h,
                  steps)
    d.close()
    assert np.all(np.isfinite(out))
    assert np.all(np.abs(out[:, :2]) <= tau_max * (1 + 1e-15))
    r1, target = out[:, 2:4], out[:, 4:]
    assert np.all(np.abs(r1 - np.array(offset)) <= np.array(amplitude) * (1 + 1e-12) + 1e-15)
    if impaired:
        assert np.all(target >= lo - 1e-15) and np.all(target <= lo + width + 1e-15)
    else:
        assert np.array_equal(target, r1)


@fixture_ok
@given(seed=st.integers(0, 2**31 - 1), amplitude=st.floats(0.0, 5.0),
       dist_amplitude=st.floats(0.0, 5.0), f_lo=st.floats(0.5, 20.0), band=st.floats(0.5, 10.0),
       drift=st.floats(0.0, 0.5), drift_rate=st.just(0.0) | st.floats(1e-9, 1.0),
       amp_ratio=st.floats(0.0, 1.0),
       amp_rate=st.floats(0.0, 1.0), harmonic=st.floats(0.0, 1.0),
       components=st.integers(1, 16), t0=st.floats(0.0, 1e5))
def test_tremor_and_disturbance_stay_inside_their_amplitudes(
        signal_fmu, open_fmu, run_fmu, seed, amplitude, dist_amplitude, f_lo, band, drift,
        drift_rate, amp_ratio, amp_rate, harmonic, components, t0):
    d = open_fmu(signal_fmu("tremor", "2.0"), name=f"t{seed}")
    d.setup({"seed": seed, "amplitude_nm": amplitude, "dist_amplitude_nm": dist_amplitude,
             "f_lo_hz": f_lo, "f_hi_hz": f_lo + band, "freq_drift_hz": drift * band,
             "freq_drift_rate_hz": drift_rate, "amp_drift_ratio": amp_ratio,
             "amp_drift_rate_hz": amp_rate, "harmonic2_ratio": harmonic,
             "dist_f_lo_hz": 10.0 + f_lo, "dist_f_hi_hz": 10.0 + f_lo + 4 * band,
             "dist_components": components}, start=t0)
    out = run_fmu(d, {}, ["tau[1]", "tau[2]", "disturbance[1]", "disturbance[2]"], 1e-3, 500,
                  t0=t0)
    d.close()
    assert np.all(np.isfinite(out))
    assert np.all(np.abs(out[:, :2]) <= amplitude * (1 + 1e-12))
    assert np.all(np.abs(out[:, 2:]) <= dist_amplitude * (1 + 1e-12))


def test_tremor_with_a_subnormal_drift_rate_is_finite(signal_fmu, open_fmu, run_fmu):
    """Found by the property test above before its rates were bounded below by 1e-9 Hz
    (beta = depth / nu overflowed: NaN). A drift this slow is its limit, a fixed offset of
    each line's frequency by at most the drift: the tremor stays in its band (and its second
    harmonic's) and amplitude."""
    d = open_fmu(signal_fmu("tremor", "2.0"))
    d.setup({"seed": 0, "amplitude_nm": 0.1, "f_lo_hz": 1.0, "f_hi_hz": 3.0,
             "freq_drift_hz": 1.0, "freq_drift_rate_hz": 2.225073858507203e-309})
    out = run_fmu(d, {}, ["tau[1]", "tau[2]"], 1e-3, 8000)
    assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= 0.1 * (1 + 1e-12))
    for x in out.T:
        f = np.fft.rfftfreq(x.size, 1e-3)
        p = np.abs(np.fft.rfft(x * np.hanning(x.size))) ** 2
        assert 1.0 <= f[p.argmax()] <= 3.0                   # the lines, in their band
        assert p[(f >= 0.9) & (f <= 6.2)].sum() > 0.99 * p.sum()   # with the 2nd harmonic


@fixture_ok
@given(counts=st.integers(1, 2**20), seed=st.integers(0, 2**31 - 1),
       scale=st.sampled_from([1e-3, 1.0, 1e3]))
def test_quantization_error_is_at_most_half_a_count(signal_fmu, open_fmu, run_fmu, counts,
                                                    seed, scale):
    d = open_fmu(signal_fmu("sensor_filter", "2.0"), name=f"s{seed}")
    d.setup({"filter_on": False, "noise": 0, "quantization_counts": counts})
    u = _wild(seed, 200, scale)
    y = run_fmu(d, {"u[1]": u[:, 0], "u[2]": u[:, 1]}, ["y[1]", "y[2]"], 1e-3, len(u))
    d.close()
    step = 2 * np.pi / counts
    assert np.all(np.abs(y - u) <= step / 2 * (1 + 1e-9) + 4 * np.spacing(np.abs(u)))
    # and y sits on the grid of counts
    np.testing.assert_allclose(y / step, np.round(y / step), rtol=0, atol=1e-6)
