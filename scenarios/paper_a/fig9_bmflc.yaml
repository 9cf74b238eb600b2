# Paper A, Fig. 9: Fig. 8 plus BMFLC tremor suppression (3-6 Hz) through the adaptive law of
# Eq. (11b), whose weights are the harmonic amplitudes (controllers/bmflc.py).
# Departures from the literal Eq. (11b), each measured on the linearized loop
# (controllers/loop_analysis.py, tests/controllers/test_loop_analysis.py):
# * the weights are driven by xi of the EKF estimate before the 2 Hz low-pass (bmflc_input: raw),
#   not by the controller's xi-bar: the IIR-3 takes 11-29 dB and 190-230 degrees off the
#   3-6 Hz band, and with xi-bar the resonators' loop is unstable at the lines (3-3.5 Hz);
# * the gain per line is 0.15 N.m/rad (31 lines): the bank acts like a stiffness of about
#   1.2 g per line above the band, and with the EKF's peaking and the 4 ms hold the loop turns
#   unstable at 10.7 Hz for g > 0.33 (g = 0.5 gave the old Fig. 9, held only by the 1 N.m
#   torque limit); 0.15 keeps a gain margin of 2.2;
# * leakage 0.02 1/s bounds the weights under any persistent error, and they do not learn
#   while the command is clipped (anti-windup, common.yaml);
# * the error is not band-passed (bmflc_input_band_hz): a 2nd-order band-pass lowers the gain
#   margin (1.6 -> 1.2-1.3 at g = 0.2) by its phase at the band edges.
include: fig8_disturbed.yaml
name: paper_a_fig9_bmflc
components:
  controller:
    parameters: {bmflc: true, bmflc_input: raw, bmflc_band_hz: [3.0, 6.0],
                 Gamma_bmflc_inv: 0.15, bmflc_leakage_per_s: 0.02}
add_connections:
  - ekf.q_hat -> controller.q_raw
  - ekf.qd_hat -> controller.qd_raw
report: {title: "Paper A, Fig. 9: Fig. 8 with BMFLC"}
