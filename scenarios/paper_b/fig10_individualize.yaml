# Paper B, Step 4 (Fig. 10 and 11): the ProMP individualized from the impaired wearer's own
# motion, repetition by repetition, until the RMSE between what the arm did and the plan is
# below 2 degrees on every joint. The episode is episode.yaml; the study records the healthy
# demonstrations first (demo_transparent.yaml), learns the initial ProMP from 7 of them and the
# VAE grader from all, then loops (experiments/individualize.py).
include: episode.yaml
name: paper_b_fig10_individualize
study:
  kind: experiments.individualize.Individualization
  parameters:
    healthy_scenario: demo_transparent.yaml
    subjects: 3
    repetitions: 10
    n_initial: 7
    max_repetitions: 80
    stop_rmse_deg: 2.0
