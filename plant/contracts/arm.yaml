# The arm plant contract (paper B, cable-driven SEA arm). Read by cosim/contract.py; the
# tables of docs/plant-contract.md are generated from this file (python -m cosim.contract_docs).
name: arm
title: cable-driven SEA arm exoskeleton (paper B)
builtin: sea_arm_plant
source: paper B Eq. (1)-(2) (seeds/003_015bb0d14928e11e.txt); ../shared/PAPER_B.md sections 1 and 3
equation: "M(q) qdd + C(q, qd) qd + g(q) = K (theta - q) + tau_e + tau_f + tau_dist  (Eq. (1)),   B thetadd + K (theta - q) = u  (Eq. (2))"
equation_notes: >-
  with tau_o = K (theta - q) the SEA output torque and tau_f the cable friction (Eq. (14),
  opposing motion), for the n active joints (default n = 3: J1 abduction, J2 flexion, J4 elbow, the joints of
  the paper's experiments), with the motor angle theta on the joint side of the cable drive
  (ratio 1 by default), u the motor torque, tau_e the wearer's muscle torque on the links (the
  worn arm's segments are part of the plant) and tau_dist a disturbance on the links.
sign: >-
  A positive motor torque u[i] or wearer torque tau_e[i] moves q[i] in its positive direction;
  tau_o[i] = K (theta[i] - q[i]) is positive when the spring pushes q[i] positive.
sizes: {n: 3}
coordinates:
  - variable: q[1]
    name: J1
    meaning: shoulder abduction-adduction
    positive: abduction (the arm lifts laterally)
    zero: arm hanging down, elbow straight
    rom_min_deg: -10.0
    rom_max_deg: 120.0
    rom_source: A (assumed exoskeleton range, inside AAOS normal shoulder abduction 0-180 deg)
  - variable: q[2]
    name: J2
    meaning: shoulder flexion-extension
    positive: flexion (the arm lifts forward)
    zero: arm hanging down, elbow straight
    rom_min_deg: -30.0
    rom_max_deg: 150.0
    rom_source: A (assumed, inside AAOS normal shoulder extension 60 and flexion 180 deg)
  - variable: q[3]
    name: J4
    meaning: elbow flexion-extension
    positive: flexion
    zero: elbow straight
    rom_min_deg: 0.0
    rom_max_deg: 140.0
    rom_source: A (assumed, inside AAOS normal elbow flexion 0-150 deg)
ports:
  - {name: u, causality: input, size: n, unit: N.m, required: true, sums: true,
     meaning: "motor torques, on the motor angles theta"}
  - {name: tau_e, causality: input, size: n, unit: N.m, required: true, sums: true,
     meaning: "the wearer's muscle torques on the links"}
  - {name: tau_dist, causality: input, size: n, unit: N.m, required: true, sums: true,
     meaning: "disturbance torques on the links"}
  - {name: q, causality: output, size: n, unit: rad, required: true,
     meaning: "link (joint) angles of the active joints"}
  - {name: qd, causality: output, size: n, unit: rad/s, required: true,
     meaning: "time derivative of q"}
  - {name: theta, causality: output, size: n, unit: rad, required: true,
     meaning: "motor angles, on the joint side of the cable drive"}
  - {name: thetad, causality: output, size: n, unit: rad/s, required: true,
     meaning: "time derivative of theta"}
  - {name: tau_o, causality: output, size: n, unit: N.m, required: true,
     meaning: "SEA output torques K (theta - q)"}
state_parameters:
  - {name: q0, size: n, unit: rad, meaning: "initial q"}
  - {name: qd0, size: n, unit: rad/s, meaning: "initial qd"}
probe:
  input: tau_e
  position: q
  velocity: qd
  # above the Coulomb friction of Table II (J4: 6.1 N.m), so each joint really moves
  torque_nm: 10.0
  seconds: 0.2
  step_s: 0.001
  # inside the range of motion: at q = 0 the elbow rests on its lower stop
  start: {"q0[1]": 0.3, "q0[2]": 0.3, "q0[3]": 0.8}
