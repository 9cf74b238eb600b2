# Paper B, Fig. 3 online: one repetition of the task with the impaired wearer. The planner
# plays the ProMP's mean (Eq. 7) through the safe MPC (Eq. 9-13), which keeps the VAE grader's
# score s (Eq. 8) under s_safe; the variable-impedance controller (Eq. 16-19) tracks it through
# the SEAs with w(s) (Eq. 17), the interaction torque from the observer and the cable friction
# compensated with Table II's parameters (as identified by fig6_friction_id.yaml). The wearer
# pushes towards their own, impaired version of the reach (PAPER_B.md Sec. 4.8).
# The ProMP and the grader are the trained files in data/ (experiments/paper_b_data.py); the
# individualization study (fig10_individualize.yaml) runs this episode with its own.
include: common.yaml
name: paper_b_episode
duration: 8 s
components:
  human:
    parameters:
      # the impaired wearer (assumed): a stiffer arm (spasticity) with extra damping (the
      # paper: "additional damping to the impedance model") that wants a smaller shoulder
      # reach and cannot straighten the elbow fully (a flexion contracture of 7 deg): the
      # elbow's range is shifted, not shrunk, so an individualized plan keeps it (F10)
      stiffness_nm_per_rad: [130.0, 130.0, 130.0]
      damping_nms_per_rad: [10.0, 10.0, 6.0]
      impaired: true
      impaired_scale: [0.8, 0.75, 0.95]
      impaired_offset: [0.05, 0.0, 0.12]
      impaired_damping_nms_per_rad: [3.0, 3.0, 2.0]
  grader:
    block: planners.vae.SafetyGrader
    parameters: {weights_file: data/vae_healthy.npz}
  planner:
    block: planners.mpc.SafeMPCPlanner
    parameters:
      promp_file: data/promp_healthy.npz
      duration_s: 6.0
      start_s: 1.0
      band_sigma: 3.0                  # the safe region: the ProMP mean +- 3 std
      # keep the tau_o term of Eq. (9), closed through the wearer (SafeMPCPlanner docstring)
      wearer_stiffness_nm_per_rad: 130.0
  friction:
    block: controllers.friction.FrictionAdaptation
    parameters:
      update: false                    # frozen: a wearer is present (PAPER_B.md Sec. 1 (15))
      psi0: [4.014, -1.012, 0.311, 2.251, 0.848, -1.118, 6.136, -18.632, 16.428]
  observer:
    block: controllers.observer.InteractionObserver
  controller:
    block: controllers.impedance.VariableImpedanceController
add_connections:
  - plant.q -> grader.q
  - plant.tau_o -> grader.tau_o
  - grader.s -> planner.s
  - grader.ds_dq -> planner.ds_dq
  - grader.ds_dtau -> planner.ds_dtau
  - plant.tau_o -> planner.tau_o
  - plant.q -> friction.q
  - plant.qd -> friction.qd
  - planner.q_d -> friction.q_f
  - planner.qd_d -> friction.qd_f
  - plant.q -> observer.q
  - plant.qd -> observer.qd
  - plant.tau_o -> observer.tau_o
  - friction.tau_f_hat -> observer.tau_f_hat
  - plant.q -> controller.q
  - plant.qd -> controller.qd
  - plant.theta -> controller.theta
  - plant.thetad -> controller.thetad
  - planner.q_d -> controller.q_d
  - planner.qd_d -> controller.qd_d
  - planner.qdd_d -> controller.qdd_d
  - grader.s -> controller.s
  - friction.tau_f_hat -> controller.tau_f_hat
  - observer.tau_e_hat -> controller.tau_e_hat
  - controller.u -> plant.u
record: [plant.q, plant.qd, plant.tau_o, planner.q_d, planner.mpc_ok, grader.s, controller.w,
         controller.u, observer.tau_e_hat, human.tau, human.r1, human.r_target]
metrics:
  - {kind: rmse, a: plant.q, b: planner.q_d, start: 1 s, stop: 7 s}
  - {kind: mean, a: controller.w, start: 1 s, stop: 7 s}
  - {kind: max_abs, a: grader.s, start: 1 s, stop: 7 s}
report:
  title: "Paper B: one repetition with the impaired wearer"
  figures:
    - {title: "J1 abduction", signals: ["human.r1[1]", "human.r_target[1]", "planner.q_d[1]", "plant.q[1]"]}
    - {title: "J2 flexion", signals: ["human.r1[2]", "human.r_target[2]", "planner.q_d[2]", "plant.q[2]"]}
    - {title: "J4 elbow", signals: ["human.r1[3]", "human.r_target[3]", "planner.q_d[3]", "plant.q[3]"]}
    - {title: "score and weight", signals: ["grader.s", "controller.w"]}
    - {title: "interaction torque", signals: ["human.tau[1]", "human.tau[2]", "human.tau[3]", "observer.tau_e_hat[1]", "observer.tau_e_hat[2]", "observer.tau_e_hat[3]"]}
