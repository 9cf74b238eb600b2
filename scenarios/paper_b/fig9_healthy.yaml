# The healthy run behind fig9_hold.yaml's safety grader: the same task, robot and wearer, no
# hold and no grader (s = 0, so w = w(0) = 6 throughout). Its recorded plant.q and plant.tau_o
# train the VAE (see fig9_hold.yaml), as paper B trains its grader on healthy motion.
include: fig9_hold.yaml
name: paper_b_fig9_healthy
description: "The fig9 task without the hold, training data for the safety grader."
duration: 8 s
components:
  human:
    parameters: {hold_end_s: 3.0}                   # an empty hold window
  grader: null
remove_connections:
  - plant.q -> grader.q
  - plant.tau_o -> grader.tau_o
  - grader.s -> controller.s
record: [plant.q, plant.qd, plant.tau_o, reference.q_d, human.tau, observer.tau_e_hat,
         controller.w, controller.impedance_error]
metrics:
  - {name: RMS impedance error, kind: rms, a: controller.impedance_error, start: 1 s}
  - {name: RMS interaction estimate, kind: rms, a: observer.tau_e_hat, start: 1 s}
report:
  title: "Paper B, Fig. 9: the healthy run that trains the grader"
  figures:
    - {title: "q and q_d per joint", signals: [plant.q, reference.q_d]}
    - {title: "tau_e_hat per joint", signals: [observer.tau_e_hat]}
