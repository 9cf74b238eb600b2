# The wrist plant contract (paper A, TAWE). Read by cosim/contract.py; the tables of
# docs/plant-contract.md are generated from this file (python -m cosim.contract_docs).
name: wrist
title: 2-DOF wrist exoskeleton (paper A, TAWE)
builtin: wrist_plant
source: paper A Eq. (1)-(2) (seeds/000_37bbf62aa3ec4bad.txt), Asm. 1-2
equation: "M(q) qdd = -C(q, qd) qd - h(q, qd) + J_w^T w + u1 + u_tremor + J_ue(q)^T u_e"
equation_notes: >-
  with q = (q_RUD, q_FE), u1 the human torque, the tremor torque and the disturbance w
  (J_w = I) as generalized torques, and u2 = J_ue^T u_e (Eq. (2)) from the actuator
  torques u_e.
sign: >-
  A positive generalized torque on a coordinate accelerates it in its positive direction;
  a positive actuator torque tau_exo[i] drives the actuator angle theta[i] positive.
sizes: {}
coordinates:
  - variable: q[1]
    name: RUD
    meaning: radial-ulnar deviation
    positive: radial deviation (towards the thumb)
    zero: hand in line with the forearm
    rom_min_deg: -30.0
    rom_max_deg: 20.0
    rom_source: AAOS normal values (ulnar 30, radial 20 deg); the built-in plant's soft stops
  - variable: q[2]
    name: FE
    meaning: flexion-extension
    positive: flexion (towards the palm)
    zero: hand in line with the forearm
    rom_min_deg: -70.0
    rom_max_deg: 80.0
    rom_source: AAOS normal values (extension 70, flexion 80 deg); the built-in plant's soft stops
ports:
  - {name: tau_exo, causality: input, size: 2, unit: N.m, required: true, sums: true,
     meaning: "actuator torques u_e (Eq. (2)); element i drives actuator angle theta[i] positive"}
  - {name: tau_human, causality: input, size: 2, unit: N.m, required: true, sums: true,
     meaning: "human torque u1, generalized, on (RUD, FE)"}
  - {name: tau_tremor, causality: input, size: 2, unit: N.m, required: true, sums: true,
     meaning: "tremor torque, generalized, on (RUD, FE)"}
  - {name: tau_dist, causality: input, size: 2, unit: N.m, required: true, sums: true,
     meaning: "disturbance J_w^T w, generalized, on (RUD, FE)"}
  - {name: q, causality: output, size: 2, unit: rad, required: true,
     meaning: "(q_RUD, q_FE)"}
  - {name: qd, causality: output, size: 2, unit: rad/s, required: true,
     meaning: "time derivative of q"}
  - {name: theta, causality: output, size: 2, unit: rad, required: false,
     meaning: "actuator angles"}
  - {name: thetad, causality: output, size: 2, unit: rad/s, required: false,
     meaning: "actuator velocities"}
  - {name: constraint_error, causality: output, size: null, unit: m, required: false,
     meaning: "max over the kinematic loops of the loop-closure residual"}
state_parameters:
  - {name: q0, size: 2, unit: rad, meaning: "initial q"}
  - {name: qd0, size: 2, unit: rad/s, meaning: "initial qd"}
probe:
  input: tau_human
  position: q
  velocity: qd
  torque_nm: 0.05
  seconds: 0.2
  step_s: 0.001
