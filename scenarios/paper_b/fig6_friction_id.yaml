# Paper B, Step 2 (Fig. 6, Table II): friction identification. No wearer (tau_e = 0); the arm
# tracks a persistently exciting trajectory q_f (controllers/trajectories.py) under Eq. (19) with
# q_d = q_f and C_d^-1 K_d = alpha I, so that z is the bracket of Eq. (15), while the friction
# adaptation of Eq. (15) estimates psi (a, b, c of Table II per joint). The estimate is
# recorded (friction.psi_hat); fig7_compensation.yaml starts from its last row in the newest
# complete run of this scenario (psi0_from, see controllers/friction.py).
#
# Departures from the paper, each measured (tests/controllers/sea_arm/, the report to issue 9):
# * Gamma = 40 x diag(1, 0.5, 0.5) per joint: the paper's ratios, a larger scale. With the
#   paper's Gamma the weakest direction of E[Y^T Y] (about 1/400 of the strongest) converges
#   with a time constant of K_z / (Gamma lambda_min) ~ 10^4 s; the paper's own scale depends on
#   its unpublished K_z and units.
# * regressor_velocity: reference (Y of q_f', the desired-compensation form): Y of the
#   measured q' correlates with the arm's stick-slip at reversals and biases psi_hat.
# * K_v_washout_hz: 1 Hz on the K_v term of Eq. (19): the plain term adds K_v (theta' - q')
#   = K_v tau_o' / K to the z equation, a torque error that follows the motion and that
#   Eq. (15) would otherwise fit into psi_hat.
include: common.yaml
name: paper_b_fig6_friction_id
description: Friction identification (Eq. 15) on a persistently exciting trajectory, no wearer.
duration: 600 s
components:
  human: null                          # no wearer (tau_e = 0)
  plant:
    parameters: {"q0[1]": 0.95, "q0[2]": 1.0, "q0[3]": 1.2}   # q_f(0): the arm starts at rest
  reference:
    block: controllers.trajectories.ExcitationTrajectory
  friction:
    block: controllers.friction.FrictionAdaptation
    parameters:
      alpha: 10.0                       # paper B, Step 2
      Gamma: [40.0, 20.0, 20.0]         # 40 x the paper's diag(1, 0.5, 0.5), see above
      regressor_velocity: reference
  controller:
    block: controllers.impedance.VariableImpedanceController
    parameters:
      C_d: 5.0                          # C_d^-1 K_d = alpha = 10 /s (Eq. (15) with Eq. (18))
      K_d: 50.0
      K_v_washout_hz: 1.0
connections:
  - plant.q -> friction.q
  - plant.qd -> friction.qd
  - reference.q_f -> friction.q_f
  - reference.qd_f -> friction.qd_f
  - plant.q -> controller.q
  - plant.qd -> controller.qd
  - plant.theta -> controller.theta
  - plant.thetad -> controller.thetad
  - reference.q_f -> controller.q_d
  - reference.qd_f -> controller.qd_d
  - reference.qdd_f -> controller.qdd_d
  - friction.tau_f_hat -> controller.tau_f_hat
  - controller.u -> plant.u
record: [friction.psi_hat, controller.abs_error, plant.q, plant.qd, reference.q_f]
metrics:
  - {name: mean_abs_error, kind: mean, a: controller.abs_error, start: 500 s}
report:
  title: "Paper B, Fig. 6 / Table II: friction identification (Eq. 15)"
  figures:
    - {title: "J1: psi_hat (a, b, c)", signals: ["friction.psi_hat[1]", "friction.psi_hat[2]", "friction.psi_hat[3]"]}
    - {title: "J2: psi_hat (a, b, c)", signals: ["friction.psi_hat[4]", "friction.psi_hat[5]", "friction.psi_hat[6]"]}
    - {title: "J4: psi_hat (a, b, c)", signals: ["friction.psi_hat[7]", "friction.psi_hat[8]", "friction.psi_hat[9]"]}
    - {title: "mean |q - q_f| over the joints", signals: [controller.abs_error]}
