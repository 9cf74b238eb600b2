# Paper B, Fig. 8: the ProMP learned from healthy demonstrations, against held-out ones.
# The study records 3 simulated healthy subjects x 10 repetitions of the reach task in
# transparent mode (each repetition one run of this scenario, the episode), learns the ProMP
# by EM from 7 of them (round robin over the subjects) and counts how many points of the other
# 23 lie within the mean +- 1 and 2 standard deviations (F7: 68 and 95 % expected).
include: demo_transparent.yaml
name: paper_b_fig8_promp
study:
  kind: experiments.demonstrations.HealthyDemonstrations
  parameters: {subjects: 3, repetitions: 10, seed: 0, n_train: 7}
