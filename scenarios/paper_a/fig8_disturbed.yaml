# Paper A, Fig. 8: disturbances (above 10 Hz), sensor noise (above 10 Hz) and 3-6 Hz tremor,
# all seeded quasi-periodic signals; the wrist kinematics estimated by the EKF, then a
# 3rd-order IIR low-pass at 2 Hz; m = mu = 50. The wearer still feels the true wrist.
#   plant.q -> noise (noise on, filter off) -> EKF -> lowpass (IIR, noise off) -> q_bar
include: adaptive.yaml
name: paper_a_fig8_disturbed
components:
  tremor:
    fmu: tremor
    # the fundamental in 3-6 Hz, as the paper's; a real tremor also carries a 2nd harmonic
    # (here 0.2 of it: energy at 6-12 Hz, outside the paper's band, which neither the BMFLC's
    # band nor the "3-6 Hz power" metric covers; 0 gives the paper's band only)
    parameters: {amplitude_nm: 0.2, f_lo_hz: 3.0, f_hi_hz: 6.0, harmonic2_ratio: 0.2,
                 dist_amplitude_nm: 0.05, dist_f_lo_hz: 10.0, dist_f_hi_hz: 30.0}
  noise:
    fmu: sensor_filter
    parameters: {noise: 2, noise_std: 0.005, noise_corner_hz: 10.0, filter_on: false}
  ekf:
    block: controllers.ekf.EKFKinematics
    period: 1 ms
    parameters: {meas_std_rad: 0.005}
  lowpass:
    fmu: sensor_filter
    parameters: {noise: 0, filter_on: true, order: 3, cutoff_hz: 2.0}
  planner: {parameters: {m: 50, mu: 50}}
remove_connections:
  - plant.q -> planner.q
  - plant.q -> controller.q
  - plant.qd -> controller.qd
add_connections:
  - tremor.tau -> plant.tau_tremor
  - tremor.disturbance -> plant.tau_dist
  - plant.q -> noise.u
  - noise.y -> ekf.y
  - ekf.q_hat -> lowpass.u
  - lowpass.y -> planner.q
  - lowpass.y -> controller.q
  - lowpass.dy -> controller.qd
record: [plant.q, plant.qd, human.r1, human.tau, planner.r, controller.delta, controller.tau,
         controller.tau_cmd, controller.p_hat, controller.u_bmflc, planner.limited,
         planner.fallback, planner.psi_max, lowpass.y, ekf.q_hat, tremor.tau]
report: {title: "Paper A, Fig. 8: disturbances, noise, tremor, EKF and IIR-3 at 2 Hz"}
