"""The ``sea_arm_plant_native`` FMU as data: what fmus/native_build.py needs to build the SEA
arm's reduced model as a C FMU (FMI 2.0 and 3.0) that loads without Python, and
:class:`NativeSeaArm`, the same stepping in Python (numba) for checks and sweeps.

Ports, units, structural parameter (``active_joints``) and timing are those of
``sea_arm_plant`` (this package's fmu_table.py: the ``arm`` plant contract): after
doStep(t, h) the outputs are the state at t + h, the inputs set before it held over
[t, t + h]. The equations and the integrator are :mod:`plant.sea_arm.dynamics` (its docstring
justifies the two-stage L-stable SDIRK method), translated to C by fmus/kernel_c.py for the
build's number of joints.

Parameters: every per-joint field of :class:`~plant.sea_arm.params.SeaArmParams` (SEA
stiffness and damping, rotor inertia, torque limit, Table II friction, stops; ``name[j]`` for
joint Jj, as in ``sea_arm_plant``), the stops' stiffness and damping, the friction's sign
velocity and gravity are FMU parameters. The chain's geometry and inertia are constants of
the build (the build's SeaArmParams for its active joints, J0 locked as in paper B: the
defaults, or a lab's own arm given as build parameters, fmus/native_build.py), because
:func:`plant.sea_arm.chain.build_chain` merges the locked links in Python. The
modelDescription's description lists the build constants that differ from the defaults.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .chain import build_chain
from .params import PER_JOINT_FIELDS, SeaArmParameterError, SeaArmParams

FMU_NAME = "sea_arm_plant_native"
C_MODEL = "sea_arm_native.c"
DESCRIPTION = (
    "exocosim sea_arm_plant_native: the cable-driven SEA arm of paper B with the wearer's arm "
    "as its reduced model in minimal coordinates (the active joints, J0 locked): link "
    "dynamics M, C, g of the kinematic chain, a motor rotor and a series spring per joint "
    "(Eq. (1)-(2)), Table II cable friction (Eq. (14)) opposing motion, range-of-motion "
    "stops; C99 generated from the same numba kernels as exocosim's Python reduced model, "
    "integrated by a two-stage L-stable SDIRK method (order 2, Newton on each stage) at "
    "sub-steps of at most max_step_s. Needs no Python on the importing side. The chain's "
    "geometry and inertia are constants of this build.")
SCALAR_PARAMETERS = ("stop_stiffness_nm_per_rad", "stop_damping_nms_per_rad",
                     "friction_sign_velocity_rad_s", "gravity_mps2")
#: SeaArmParams fields that are FMU parameters (the per-joint ones as name[1]..name[5])
RUNTIME_PARAMETERS = (*PER_JOINT_FIELDS, *SCALAR_PARAMETERS)
#: ranges the FMU checks at initialization (besides the stops, which must contain q = 0):
#: name -> (min, max, strictly above min); per-joint fields are checked for every joint
LIMITS = {
    "sea_stiffness_nm_per_rad": (0.0, None, True), "rotor_inertia_kgm2": (0.0, None, True),
    "torque_limit_nm": (0.0, None, True), "sea_damping_nms_per_rad": (0.0, None, False),
    "stop_stiffness_nm_per_rad": (0.0, None, False),
    "stop_damping_nms_per_rad": (0.0, None, False),
    "friction_sign_velocity_rad_s": (0.0, None, True), "gravity_mps2": (0.0, None, False),
    "max_step_s": (0.0, None, True), "newton_tol": (0.0, None, True),
    "smooth_updates": (1, 12, False),
}
C_PREFIX = "arm"
KERNEL_MODULE = "dynamics"
SETTINGS = (
    ("max_step_s", "Real", 5e-4, "s",
     "largest SDIRK sub-step; a communication step h is split into ceil(h / max_step_s) "
     "equal sub-steps"),
    ("newton_tol", "Real", 1e-10, "1",
     "Newton stops when every link-velocity correction is below newton_tol (1 + |v|)"),
    ("smooth_updates", "Integer", 2, None,
     "evaluations of M, C and g per stage (1 holds them at the predictor; 2, the default, "
     "also at the solution)"),
)
#: the chain arrays in the order plant.sea_arm.kernels.terms takes them
CHAIN = ("axis", "transform", "offset", "base", "mass", "com", "inertia", "gravity")


def kernels(n: int) -> dict[str, tuple]:
    """The kernels of plant.sea_arm.dynamics translated to C for n joints, with their argument
    shapes ((name, kind, shape), ...)."""
    chain = (("axis", "i8", (n,)), ("transform", "f8", (n, 3, 3)), ("offset", "f8", (n, 3)),
             ("base", "f8", (3,)), ("mass", "f8", (n,)), ("com", "f8", (n, 3)),
             ("inertia", "f8", (n, 3, 3)), ("gravity", "f8", (3,)))
    law = (("jp", "f8", (n, 8)), ("v_s", "f8", None), ("k_s", "f8", None),
           ("d_s", "f8", None))
    return {
        "advance": (*chain, *law, ("x", "f8", (4 * n,)), ("u", "f8", (n,)),
                    ("tau", "f8", (n,)), ("h", "f8", None), ("n_sub", "i8", None),
                    ("tol", "f8", None), ("outer_max", "i8", None), ("work", "f8", (None,))),
        "derivative": (*chain, *law, ("x", "f8", (4 * n,)), ("u", "f8", (n,)),
                       ("tau", "f8", (n,)), ("xdot", "f8", (4 * n,)),
                       ("work", "f8", (None,))),
        "smooth_terms": (*chain, ("x", "f8", (4 * n,)), ("tau", "f8", (n,)),
                         ("M", "f8", (n, n)), ("nl", "f8", (n,)), ("work", "f8", (None,))),
    }


def _params(params: SeaArmParams | None, active_joints: int | None) -> SeaArmParams:
    p = params if params is not None else SeaArmParams()
    if active_joints is not None:
        p = p.replace(active_joints=active_joints)
    if not p.j0_locked:
        raise SeaArmParameterError(f"{FMU_NAME}: J0 must be locked (j0_locked = True, as in "
                                   "paper B); the native FMU has the active joints only")
    return p


def chain_arrays(params: SeaArmParams) -> tuple[np.ndarray, ...]:
    """The chain's constant arrays in the kernel's order (axis .. gravity)."""
    from .kernels import pack  # numba is needed only here (the kernels module imports it)

    return pack(build_chain(params))


def joint_table(params: SeaArmParams) -> np.ndarray:
    """The per-joint table ``jp`` (n, 8) of plant.sea_arm.dynamics: K, d_s, B, Table II a, b,
    c, lower and upper stop, for the active joints in port order."""
    cols = ("sea_stiffness_nm_per_rad", "sea_damping_nms_per_rad", "rotor_inertia_kgm2",
            "friction_coulomb_nm", "friction_viscous_nms_per_rad",
            "friction_quadratic_nms2_per_rad2", "stop_lower_rad", "stop_upper_rad")
    return np.array([params.per_active(c) for c in cols]).T.copy()


def constants(params: SeaArmParams | None = None, active_joints: int | None = None
              ) -> dict[str, object]:
    """What the build bakes into the C (``<fmu>_consts.h``): the chain arrays of the build's
    active joints and their numbers."""
    p = _params(params, active_joints)
    arrays = chain_arrays(p)
    out = {name.upper(): ("int64_t" if name == "axis" else "double",
                          np.asarray(a).ravel().tolist())
           for name, a in zip(CHAIN[:-1], arrays[:-1])}
    out["ACTIVE_JOINTS"] = ("int", list(p.active_joints))
    from .dynamics import JP_COLUMNS, work_size

    return {"arrays": out, "enums": {"JP_COLUMNS": JP_COLUMNS, "WORK_SIZE": work_size(p.n)},
            "n": p.n}


class NativeSeaArm:
    """The native FMU's stepping in Python: the same kernel (plant.sea_arm.dynamics.advance,
    numba), inputs in the FMU's order (u[n], tau_e[n], tau_dist[n]); the state ``x`` is
    (q, qd, theta, thetad). The rotors start with the springs holding the arm's weight,
    theta0 = q0 + K^-1 g(q0), as in the Exudyn stepper."""

    def __init__(self, params: SeaArmParams | None = None, q0: Sequence[float] | None = None,
                 qd0: Sequence[float] | None = None, max_step_s: float = 5e-4,
                 newton_tol: float = 1e-10, smooth_updates: int = 2):
        from . import dynamics

        self.params = p = _params(params, None)
        self.n = n = p.n
        self.chain = chain_arrays(p)
        self.jp = joint_table(p)
        self.law = (p.friction_sign_velocity_rad_s, p.stop_stiffness_nm_per_rad,
                    p.stop_damping_nms_per_rad)
        self.limit = np.array(p.per_active("torque_limit_nm"))
        self.settings = (float(max_step_s), float(newton_tol), int(smooth_updates))
        self.work = dynamics.scratch(n)
        q = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float)
        qd = np.zeros(n) if qd0 is None else np.asarray(qd0, dtype=float)
        M, nl = np.empty((n, n)), np.empty(n)
        at_rest = np.concatenate([q, np.zeros(3 * n)])          # g(q0) alone: C(q0, 0) = 0
        dynamics.smooth_terms(*self.chain, at_rest, np.zeros(n), M, nl, self.work)
        self.x = np.concatenate([q, qd, q - nl / self.jp[:, 0], qd])   # theta0 = q0 + g / K

    def step(self, inputs: Sequence[float], h: float) -> None:
        from .dynamics import advance

        n = self.n
        v = np.asarray(inputs, dtype=float)
        u = np.clip(v[:n], -self.limit, self.limit)
        tau = v[n:2 * n] + v[2 * n:3 * n]
        max_step, tol, outer = self.settings
        n_sub = max(1, math.ceil(h / max_step - 1e-9))
        bad = advance(*self.chain, self.jp, *self.law, self.x, u, tau, float(h), n_sub, tol,
                      outer, self.work)
        if bad:
            raise ValueError(f"NativeSeaArm: the step failed (status {bad}) at x = {self.x}")

    def outputs(self) -> np.ndarray:
        """q, qd, theta, thetad, tau_o = K (theta - q) (the FMU's outputs)."""
        n, x = self.n, self.x
        return np.concatenate([x, self.jp[:, 0] * (x[2 * n:3 * n] - x[:n])])
