# Paper B, Fig. 6 and Fig. 7 (red): the same tracking task with the friction compensation
# identified by fig6_friction_id.yaml: the friction block starts from the last psi_hat of the
# newest complete run of that scenario under results/ (psi0_from; run fig6_friction_id.yaml
# first, or point psi0_from at a run folder or a JSON file, controllers/friction.py) and stays
# frozen (update: false), so Eq. (19) subtracts tau_f_hat = Y psi_hat.
# Metric mean_abs_error as in fig7_no_compensation.yaml. Paper: 0.034 rad with compensation
# (0.068 without: a ratio of 0.5).
include: fig7_no_compensation.yaml
name: paper_b_fig7_compensation
description: Tracking with the identified friction compensation (Fig. 6, 7), no wearer.
components:
  friction:
    parameters:
      update: false
      psi0_from: results/paper_b_fig6_friction_id
report:
  title: "Paper B, Fig. 6 / 7: tracking with the identified friction compensation"
