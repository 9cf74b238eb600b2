"""How wrist_plant_reference_726b7a5.npz was made: the wrist stepped directly (which the
wrist_plant FMU equals bit for bit) with the pre-refactor plant/wrist.py of commit 726b7a5, when
the wrist was one module. It runs only at that commit (``git stash; git checkout 726b7a5``):

    python tests/fmus/data/make_wrist_reference.py tests/fmus/data/wrist_plant_reference_726b7a5.npz
"""

import math
import sys

import numpy as np

from plant import wrist as w


def inputs(k, scale=1.0):
    t = k * 1e-3
    return [scale * 0.4 * math.sin(5 * t), scale * (0.3 * math.cos(3 * t) - 0.1),
            0.05 * math.sin(2 * t), -0.03, 0.01 * math.sin(40 * t), 0.01 * math.cos(37 * t),
            0.002 * math.sin(90 * t), 0.0]

N = 100
cases = {
    "default": ({}, w.StepperSettings()),
    "offset": ({"axis_offset_m": 0.003, "hand_mass_kg": 0.5}, w.StepperSettings()),
    "full_restart": ({}, w.StepperSettings(full_restart=True)),
    "no_restart": ({}, w.StepperSettings(restart_on_input_change=False)),
}
q0, qd0 = (0.1, 0.3), (0.0, -0.4)
out = {}
for name, (pp, st) in cases.items():
    p = w.WristParams(**pp)
    rows = np.empty((N, 9))
    with w.WristStepper(p, q0, qd0, st) as s:
        for k in range(N):
            u = inputs(k)
            s.set_inputs(tau_exo=u[0:2], tau_human=u[2:4], tau_tremor=u[4:6], tau_dist=u[6:8])
            s.advance_to(k * 1e-3 + 1e-3)
            q, qd, th, thd = s.state()
            rows[k] = [*q, *qd, *th, *thd, s.constraint_error()]
    out[name] = rows

np.savez_compressed(sys.argv[1], q0=np.array(q0), qd0=np.array(qd0), **out)
print({k: v.shape for k, v in out.items()})
