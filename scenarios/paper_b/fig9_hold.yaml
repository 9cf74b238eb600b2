# Paper B, Fig. 9 (Step 3): variable impedance while the wearer holds the robot. The plan q_d is
# the reach to the mouth and back (controllers/trajectories.py, the healthy intention's timing:
# 1-7 s); the wearer (human FMU, impedance law around the same reach) holds J4 stiffly
# (200 N.m/rad) from 3 s to 6 s, "subject intentionally holds the robot". The safety grader
# (planners.vae.SafetyGrader, Eq. (8)) scores (q, tau_o); w(s) of Eq. (17) stiffens the
# impedance of Eq. (16) when the score leaves the safe region and relaxes after the release.
# tau_e_hat comes from the momentum observer (no force sensor); the friction compensation is
# Table II's psi (paper B's converged values), frozen, on the measured velocity.
# Controller: paper B's Step 3 set, C_d = 30 I, K_d = 50 I, lambda1 = -4.5, m = 0.1, h = 36,
# lambda2 = 10.5 (the block's defaults).
# The grader is the project's trained healthy grader (data/vae_healthy.npz,
# experiments/paper_b_data.py), the one episode.yaml uses.
# Metrics: max w during the hold, w 1 s after the release (paper: w escalates, then relaxes),
# and the RMS of the impedance error C_d (qd - qd_d) + K_d (q - q_d) - tau_e_hat / w ("remains
# at zero", Fig. 9 d).
include: common.yaml
name: paper_b_fig9_hold
description: Variable impedance (Eq. 16-19) while the wearer holds J4 for 3 s (Fig. 9).
duration: 10 s
components:
  human:
    parameters:
      reach_start_s: 1.0
      reach_repeats: 1
      hold: [false, false, true]
      hold_start_s: 3.0
      hold_end_s: 6.0
  reference:
    block: controllers.trajectories.ReachTrajectory
    parameters: {start_s: 1.0, repeats: 1}
  friction:
    block: controllers.friction.FrictionAdaptation
    parameters:
      update: false                                 # frozen whenever a wearer is present
      psi0: [4.014, -1.012, 0.311, 2.251, 0.848, -1.118, 6.136, -18.632, 16.428]
  observer:
    block: controllers.observer.InteractionObserver
  grader:
    block: planners.vae.SafetyGrader
    parameters: {weights_file: data/vae_healthy.npz}
  controller:
    block: controllers.impedance.VariableImpedanceController
add_connections:
  - plant.q -> friction.q
  - plant.qd -> friction.qd
  - reference.q_d -> friction.q_f
  - reference.qd_d -> friction.qd_f
  - plant.q -> observer.q
  - plant.qd -> observer.qd
  - plant.tau_o -> observer.tau_o
  - friction.tau_f_hat -> observer.tau_f_hat
  - plant.q -> grader.q
  - plant.tau_o -> grader.tau_o
  - plant.q -> controller.q
  - plant.qd -> controller.qd
  - plant.theta -> controller.theta
  - plant.thetad -> controller.thetad
  - reference.q_d -> controller.q_d
  - reference.qd_d -> controller.qd_d
  - reference.qdd_d -> controller.qdd_d
  - grader.s -> controller.s
  - friction.tau_f_hat -> controller.tau_f_hat
  - observer.tau_e_hat -> controller.tau_e_hat
  - controller.u -> plant.u
record: [plant.q, plant.qd, plant.tau_o, reference.q_d, human.tau, observer.tau_e_hat, grader.s,
         controller.w, controller.impedance_error, controller.u]
metrics:
  - {name: max w during the hold, kind: max_abs, a: controller.w, start: 3 s, stop: 6 s}
  - {name: w 1 s after the release, kind: mean, a: controller.w, start: 7 s, stop: 7.004 s}
  - {name: RMS impedance error, kind: rms, a: controller.impedance_error, start: 1 s}
  - {name: RMS interaction estimate, kind: rms, a: observer.tau_e_hat, start: 1 s}
report:
  title: "Paper B, Fig. 9: variable impedance while the wearer holds J4"
  figures:
    - {title: "weight w(s) and score s", signals: [controller.w, grader.s]}
    - {title: "J4: q_d and q", signals: ["reference.q_d[3]", "plant.q[3]"]}
    - {title: "tau_e_hat per joint", signals: [observer.tau_e_hat]}
    - {title: "q per joint", signals: [plant.q]}
    - {title: "impedance error (Eq. 16 residual)", signals: [controller.impedance_error]}
