# Paper B, Fig. 7 (blue): the identification's tracking task without friction compensation:
# the same arm, reference and controller as fig6_friction_id.yaml, the friction estimate held
# at zero (update: false, psi0 zeros), so Eq. (19) runs with tau_f_hat = 0.
# Metric mean_abs_error: the mean over joints and time of |q - q_d| after the first 10 s (the
# 2 s fade-in and its transient), in rad. Paper: 0.068 rad without compensation.
include: fig6_friction_id.yaml
name: paper_b_fig7_no_compensation
description: Tracking without friction compensation (Fig. 7), no wearer.
duration: 60 s
components:
  friction:
    parameters: {update: false}
record: [controller.abs_error, plant.q, reference.q_f, controller.u, friction.psi_hat]
metrics:
  - {name: mean_abs_error, kind: mean, a: controller.abs_error, start: 10 s}
report:
  title: "Paper B, Fig. 7: tracking without friction compensation"
  figures:
    - {title: "J1: q_d and q", signals: ["reference.q_f[1]", "plant.q[1]"]}
    - {title: "J2: q_d and q", signals: ["reference.q_f[2]", "plant.q[2]"]}
    - {title: "J4: q_d and q", signals: ["reference.q_f[3]", "plant.q[3]"]}
    - {title: "mean |q - q_d| over the joints", signals: [controller.abs_error]}
