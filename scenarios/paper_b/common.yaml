# Paper B (Chen et al., safe and individualized motion planning, cable-driven SEA arm): what
# its simulations share. Files include this one and state only what differs.
# The plant is the Exudyn SEA arm with the wearer's arm segments (plant/sea_arm/): J1
# abduction, J2 flexion, J4 elbow actuated (n = 3, the paper's experiments), each through a
# series spring from a motor rotor, with Table II's cable friction. The wearer is the human
# FMU with 3 channels and an impedance law around its intention: a minimum-jerk reach to the
# mouth and back (PAPER_B.md Sec. 4.2: peaks J1 25, J2 50, J4 100 deg in 6 s).
name: paper_b_common
description: SEA arm (Eq. 1-2, Table II friction), 3-joint wearer reaching to the mouth.
duration: 8 s
step: 1 ms
seed: 11
components:
  plant:
    fmu: sea_arm_plant
  human:
    fmu: human
    parameters:
      n: 3
      law: 1                                     # impedance around the intention
      stiffness_nm_per_rad: [40.0, 40.0, 20.0]   # assumed: a few N.m per 0.1 rad
      damping_nms_per_rad: [4.0, 4.0, 2.0]
      tau_max_nm: 30.0
      intention: 2                               # minimum-jerk reach and back
      reach_duration_s: 6.0
      reach_start_s: 1.0
      reach_repeats: 1
connections:
  - plant.q -> human.q                           # the wearer feels the true arm
  - plant.qd -> human.qd
  - human.tau -> plant.tau_e
