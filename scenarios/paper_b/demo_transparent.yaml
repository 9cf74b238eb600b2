# Paper B, Step 1: a healthy subject's demonstration, recorded in transparent mode. The robot
# compensates gravity (the worn arm's too: our wearer model carries no weight of its own, see
# controllers/transparent.py) and the cable friction; the wearer moves along the intention.
# The recorded q and tau_o are one demonstration for the ProMP (and data for the VAE).
include: common.yaml
name: paper_b_demo_transparent
components:
  robot:
    block: controllers.transparent.TransparentController
    parameters: {gravity: arm}
add_connections:
  - plant.q -> robot.q
  - plant.qd -> robot.qd
  - plant.theta -> robot.theta
  - plant.thetad -> robot.thetad
  - robot.u -> plant.u
record: [plant.q, plant.qd, plant.tau_o, human.r1, human.tau, robot.u]
metrics:
  - {kind: rmse, a: plant.q, b: human.r1, start: 1 s}
report:
  title: "Paper B, Step 1: a healthy demonstration in transparent mode"
  figures:
    - {title: "J1 abduction", signals: ["human.r1[1]", "plant.q[1]"]}
    - {title: "J2 flexion", signals: ["human.r1[2]", "plant.q[2]"]}
    - {title: "J4 elbow", signals: ["human.r1[3]", "plant.q[3]"]}
    - {title: "SEA torques", signals: ["plant.tau_o[1]", "plant.tau_o[2]", "plant.tau_o[3]"]}
