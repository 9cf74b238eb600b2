# Paper A (Wang, Blankenship & Barry, TAWE): what all its simulations share. Figure files
# include this one (directly or through adaptive.yaml / fig8_disturbed.yaml) and state only
# what differs.
# The wearer is the human FMU: PID of Eq. (7) with the gains of Eq. (49c), tracking the
# quasi-periodic intention r1 (0.2-0.4 Hz). The exoskeleton is the adaptive controller of
# Eq. (11)-(13) tracking r2 from the SVR planner of Eq. (20)-(48). No noise, no filter (v = 0):
# the planner and the controller read the plant's q, qd directly. Sampling 1 kHz; u1 and u2
# at 250 Hz. r1 is recorded for evaluation only: no exoskeleton block reads it.
name: paper_a_common
description: TAWE wrist, human PID (Eq. 7, 49c), adaptive exoskeleton (Eq. 11-13), SVR planner.
duration: 60 s
step: 1 ms
seed: 7
components:
  plant:
    fmu: wrist_plant
    # the actuators' torque limit (plant/wrist/params.py's default, "light-power
    # augmentation"): the controller clips its command to the same number (&tau_max), and the
    # report counts how often it had to (metrics "clipped fraction" and "peak command"); and
    # the range of motion of the wrist contract (plant/contracts/wrist.yaml, AAOS normal
    # values), which bounds the planner's r2 (&rud_lo ... &fe_hi;
    # tests/evals/test_paper_a_scenarios.py checks both against the plant's)
    parameters: {torque_limit_nm: &tau_max 1.0,
                 rom_rud_min_rad: &rud_lo -0.5235987755982988,
                 rom_rud_max_rad: &rud_hi 0.3490658503988659,
                 rom_fe_min_rad: &fe_lo -1.2217304763960306,
                 rom_fe_max_rad: &fe_hi 1.3962634015954636}
  human:
    fmu: human
    period: 4 ms                       # u1 at 250 Hz
    parameters:
      kp: 1.0                          # Eq. (49c)
      ki: 0.0625
      kd: 0.25
      f_lo_hz: 0.2                     # r1: quasi-periodic in 0.2-0.4 Hz
      f_hi_hz: 0.4
      amplitude: [0.2, 0.4]            # rad, RUD and FE, inside the range of motion
      offset: [0.0, 0.3]               # FE around the wrist's gravity rest posture
  planner:
    block: planners.svr.SVRPlanner
    period: 4 ms
    parameters:
      m: 25                            # Eq. (49a-b); at c_s = 250 Hz (the planner's period)
      mu: 25                           # m = mu = 25 spans 0.1 s: the window's length, and so
      c_Q: 1.0e-4                      # the kernel's conditioning, follow from c_s (issue 15)
      c_K: 1.0
      C_p: 1.0
      # A motion planner must never command beyond the joint's range (issue 15): r2 stays in
      # the plant's range of motion, |r2_dot| <= 5 rad/s and |gamma| <= 300 rad/s^2 (about
      # what 1 N.m gives the 3.5e-3 kg.m^2 hand; while learning the runs stay below 1 rad/s
      # and, with m = 25, 45 rad/s^2). Far from every support input (max psi below 0.95,
      # nothing of it at 0.9: after the update stopped, Figs. 6-7) the SVR term fades out for
      # 16 xi, a critically damped follower of q (C_fb = 4 K1): r2 follows the wearer, where
      # the frozen SVR's bias b drove r2 to 6 rad. The paper's planner: --set
      # planner.kernel_floor=0 (and the limits null for the unbounded one).
      r_min_rad: [*rud_lo, *fe_lo]
      r_max_rad: [*rud_hi, *fe_hi]
      rd_max_rad_s: 5.0
      rdd_max_rad_s2: 300.0
      kernel_floor: 0.9
      fallback_C_p: 16.0
  controller:
    block: controllers.adaptive.AdaptiveController
    period: 4 ms
    parameters:
      K1: 4.0                          # Eq. (49b)
      # Eq. (49b) lists R^-1 = 0.0625 I; the text of Fig. 3 calls R^-1 = 0.25 I "a larger
      # control gain", so the listed number is the feedback gain itself: u_b = -0.0625 xi.
      # (R = 16 makes the 250 Hz loop on a 3e-3 kg.m^2 wrist unstable.)
      R: 0.0625
      # Eq. (49b): Gamma^-1 = I. The wrist model's 24 regressor parameters span six orders of
      # magnitude (inertias ~1e-3 kg.m^2, stiffness ~1 N.m/rad), so I is read in parameters
      # relative to the known ones (Gamma^-1 = diag(p0) I diag(p0)); the literal I diverges
      # within 0.1 s. The uncertain parameters adapted are the hand's inertia and the passive
      # stiffness and damping (Asm. 5); mass and centre of mass stay known.
      Gamma_inv: 1.0
      Gamma_scaling: nominal
      adapt_parameters: [hand_Ixx, hand_Iyy, hand_Izz, K_rud, K_fe, D_rud, D_fe]
      # the plant's torque limit; while the command is clipped the estimates do not learn
      # (anti-windup), and they are projected onto [0.25, 4] times their known values
      # (inertia, stiffness and damping stay physical: issue 15)
      tau_max_nm: *tau_max
      p_bounds_rel: [0.25, 4.0]
connections:
  - plant.q -> human.q                 # the wearer feels the true wrist
  - plant.qd -> human.qd
  - human.tau -> plant.tau_human       # u1
  - plant.q -> planner.q               # q_bar = q (no filter, v = 0)
  - controller.z_delta -> planner.z_delta
  - controller.xi -> planner.xi
  - plant.q -> controller.q
  - plant.qd -> controller.qd
  - planner.r -> controller.r
  - planner.rd -> controller.rd
  - planner.rdd -> controller.rdd
  - controller.tau -> plant.tau_exo    # u_e, u2 = J_ue^T u_e
record: [plant.q, plant.qd, human.r1, human.tau, planner.r, controller.delta, controller.tau,
         controller.tau_cmd, controller.p_hat, planner.limited, planner.fallback,
         planner.psi_max]
metrics:
  - {name: "RMSE(r2 - r1)", kind: rmse, a: planner.r, b: human.r1, start: 5 s}
  - {name: "RMSE(q - r1)", kind: rmse, a: plant.q, b: human.r1, start: 5 s}
  - {name: "RMS delta before 40 s", kind: rms, a: controller.delta, start: 5 s, stop: 40 s}
  - {name: "RMS delta after 40 s", kind: rms, a: controller.delta, start: 40 s}
  - {name: "lag r2 behind r1", kind: lag, a: planner.r, b: human.r1, start: 5 s}
  - {name: "lag q behind r1", kind: lag, a: plant.q, b: human.r1, start: 5 s}
  - {name: "tremor power of q, 3-6 Hz", kind: band_power_db, a: plant.q, band: [3, 6], start: 5 s}
  # saturation made visible: a result held by the torque limit is not a finding
  - {name: "clipped fraction", kind: clip_fraction, a: controller.tau_cmd, limit: *tau_max}
  - {name: "peak command", kind: max_abs, a: controller.tau_cmd}
  - {name: "planner bound active", kind: mean, a: planner.limited}
  - {name: "planner fallback weight", kind: mean, a: planner.fallback}
report:
  figures:
    - {title: "RUD: r1, q and r2", signals: ["human.r1[1]", "plant.q[1]", "planner.r[1]"]}
    - {title: "FE: r1, q and r2", signals: ["human.r1[2]", "plant.q[2]", "planner.r[2]"]}
    - {title: "interaction estimate delta", signals: [controller.delta]}
