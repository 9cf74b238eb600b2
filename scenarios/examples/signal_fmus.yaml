# The C signal FMUs alone (no Python blocks, no Python plant): a system any FMI tool can run,
# and the one the SSP tests export and run in libcosim (exocosim export-ssp THIS OUT.ssp).
# The human FMU tracks its seeded intention r1, here fed a made-up joint state (half the tremor
# torque read as an angle): a wiring test, not physics. r1 goes through a noisy 5 Hz filter;
# the tremor torque, doubled, through a 20 Hz one. Everything at 1 kHz, Jacobi (as SSP tools
# step: every FMU reads the values of the end of the previous step).
name: signal_fmus
description: C signal FMUs only (human, tremor, two sensor filters), Jacobi at 1 kHz.
duration: 2 s
step: 1 ms
seed: 3
components:
  human:
    fmu: human
    parameters: {kp: 1.0, ki: 0.0625, kd: 0.25, amplitude: [0.2, 0.4], offset: [0.0, 0.3]}
  sensor:
    fmu: sensor_filter
    parameters: {noise: 1, noise_std: 0.001, order: 3, cutoff_hz: 5 Hz}
  tremor:
    fmu: tremor
  sensor2:
    fmu: sensor_filter
    parameters: {order: 2, cutoff_hz: 20 Hz}
connections:
  - human.r1 -> sensor.u
  - {from: tremor.tau, to: human.q, gain: 0.5, units: ignore}
  - {from: tremor.disturbance, to: human.qd, units: ignore}
  - {from: tremor.tau, to: sensor2.u, gain: 2.0, units: ignore}
master: {algorithm: jacobi}
record: [human.tau, human.r1, sensor.y, sensor.dy, sensor2.y, tremor.tau]
metrics:
  - {name: "RMSE(filtered r1 - r1)", kind: rmse, a: sensor.y, b: human.r1, start: 0.5 s}
report:
  figures:
    - {title: "r1 and its filtered measurement", signals: ["human.r1[2]", "sensor.y[2]"]}
