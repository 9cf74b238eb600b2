"""The ``wrist_plant_native`` FMU as data: what fmus/native_build.py needs to build this
package's reduced model as a C FMU (FMI 2.0 and 3.0) that loads without Python, and
:class:`NativeWrist`, the same stepping in Python (numba) for checks and sweeps.

The FMU has the ports of ``wrist_plant`` (this package's fmu_table.py: the ``wrist`` plant
contract) and the same timing: after doStep(t, h) the outputs are the state at t + h, the
inputs set before the doStep held over [t, t + h], any h > 0. Its equations are
:mod:`plant.wrist.dynamics` (the reduced model's closed forms of :mod:`plant.wrist.kernels`),
translated to C at build time by fmus/kernel_c.py; the integrator is RK4 at sub-steps of at
most ``max_step_s`` (fmus/c/wrist_native.c says why).

Parameters: the physical parameters that enter the equations directly (gravity, passive
stiffness and damping, range of motion and its stops, the torque limit) are FMU parameters
under their :class:`~plant.wrist.params.WristParams` names. The mechanism's geometry and
inertia are constants of the build (the :class:`WristParams` defaults, or a lab's own values
given as build parameters, fmus/native_build.py), because they enter through the loop
closure and the link inertias that the build computes in Python. The modelDescription's
description lists the build constants that differ from the defaults.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .params import WristParams
from .reduced import PARAMETER_NAMES, WristModel

FMU_NAME = "wrist_plant_native"
C_MODEL = "wrist_native.c"
DESCRIPTION = (
    "exocosim wrist_plant_native: the TAWE wrist of paper A as its reduced model in minimal "
    "coordinates (2 DOF, q[1] = RUD, q[2] = FE; Eq. (1)-(2): M, C, h and J_ue in closed form, "
    "the crank-coupler loops closed exactly, soft range-of-motion stops), in C99 generated "
    "from the same numba kernels as exocosim's Python reduced model, integrated by classical "
    "RK4 at sub-steps of at most max_step_s. Needs no Python on the importing side. "
    "constraint_error is 0 (the loops close by construction). Geometry and inertia are "
    "constants of this build.")
#: WristParams fields that are FMU parameters of the native FMU
RUNTIME_PARAMETERS = (
    "gravity_x_mps2", "gravity_y_mps2", "gravity_z_mps2",
    "stiffness_rud_nm_per_rad", "stiffness_fe_nm_per_rad", "stiffness_coupling_nm_per_rad",
    "damping_rud_nms_per_rad", "damping_fe_nms_per_rad", "damping_coupling_nms_per_rad",
    "rom_rud_min_rad", "rom_rud_max_rad", "rom_fe_min_rad", "rom_fe_max_rad",
    "stop_stiffness_nm_per_rad", "stop_damping_nms_per_rad", "torque_limit_nm")
#: ranges the FMU checks at initialization (besides its own checks of the stiffness and damping
#: matrices, the ranges of motion and the loop closure): name -> (min, max, strictly above min)
LIMITS = {
    "stiffness_rud_nm_per_rad": (0.0, None, False), "stiffness_fe_nm_per_rad": (0.0, None, False),
    "damping_rud_nms_per_rad": (0.0, None, False), "damping_fe_nms_per_rad": (0.0, None, False),
    "stop_stiffness_nm_per_rad": (0.0, None, False),
    "stop_damping_nms_per_rad": (0.0, None, False), "torque_limit_nm": (0.0, None, True),
    "max_step_s": (0.0, None, True),
}
#: prefix of the C names of the translated kernels, and their module in this package
C_PREFIX = "wrist"
KERNEL_MODULE = "dynamics"
#: solver settings: (name, FMI type, default, unit, description)
SETTINGS = (
    ("max_step_s", "Real", 1e-3, "s",
     "largest RK4 sub-step; a communication step h is split into ceil(h / max_step_s) equal "
     "sub-steps"),
)
def kernels(n: int = 2) -> dict[str, tuple]:
    """The kernels of plant.wrist.dynamics translated to C, with their argument shapes
    ((name, kind, shape), ...): kind f8 / i8 / bool, shape None for a scalar."""
    state = (("q0", "f8", None), ("q1", "f8", None), ("qd0", "f8", None), ("qd1", "f8", None))
    return {
        "advance": (("cs", "f8", (None,)), ("x", "f8", (4,)), ("tq0", "f8", None),
                    ("tq1", "f8", None), ("te0", "f8", None), ("te1", "f8", None),
                    ("h", "f8", None), ("n_sub", "i8", None)),
        "actuators": (("cs", "f8", (None,)), *state, ("out", "f8", (4,))),
        "terms": (("cs", "f8", (None,)), *state, ("out", "f8", (14,))),
    }


def consts(params: WristParams | None = None) -> np.ndarray:
    """The kernels' constant vector ``cs`` of ``params`` (:meth:`WristModel.kernel_constants`)."""
    return WristModel(params, backend="python").kernel_constants()


def constants(params: WristParams | None = None, **structural: int) -> dict[str, object]:
    """What the build bakes into the C (``<fmu>_consts.h``): the constant vector and the index
    of every entry, named as the kernels name them (``CS_gx``, ``CS_P_stop_k``)."""
    if structural:
        raise ValueError(f"{FMU_NAME}: no structural parameters, found {sorted(structural)}")
    from .kernels import CONSTS  # numba compiles the kernels on import: only when building

    cs = consts(params)
    index = {f"CS_{name}": i for i, name in enumerate(CONSTS)}
    index.update({f"CS_P_{name}": len(CONSTS) + i for i, name in enumerate(PARAMETER_NAMES)})
    return {"arrays": {"BAKED_CS": ("double", cs.tolist())}, "enums": index, "n": 2}


class NativeWrist:
    """The native FMU's stepping in Python: the same kernel (plant.wrist.dynamics.advance,
    numba) with the same sub-steps, inputs in the FMU's order (tau_exo[2], tau_human[2],
    tau_tremor[2], tau_dist[2]); the state is ``x`` = (q_RUD, q_FE, qd_RUD, qd_FE)."""

    def __init__(self, params: WristParams | None = None, q0: Sequence[float] = (0.0, 0.0),
                 qd0: Sequence[float] = (0.0, 0.0), max_step_s: float = 1e-3):
        self.params = params if params is not None else WristParams()
        self.cs = consts(self.params)
        self.x = np.array([*q0, *qd0], dtype=float)
        self.max_step_s = float(max_step_s)
        self.limit = self.params.torque_limit_nm

    def step(self, u: Sequence[float], h: float) -> None:
        from .dynamics import advance

        lim = self.limit
        te0, te1 = (min(max(float(v), -lim), lim) for v in u[:2])
        tq0, tq1 = u[2] + u[4] + u[6], u[3] + u[5] + u[7]
        n_sub = max(1, math.ceil(h / self.max_step_s - 1e-9))
        bad = advance(self.cs, self.x, tq0, tq1, te0, te1, float(h), n_sub)
        if bad:
            raise ValueError(f"NativeWrist: loop {bad} cannot close at q = {self.x[:2]}")

    def outputs(self) -> np.ndarray:
        """q, qd, theta, thetad, constraint_error (the FMU's outputs)."""
        from .dynamics import actuators

        out = np.empty(4)
        actuators(self.cs, *self.x, out)
        return np.concatenate([self.x, out, [0.0]])
