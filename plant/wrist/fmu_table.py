"""The ``wrist_plant`` FMU as data: what fmus/python_plant.py needs to pack this package as a
pythonfmu FMI 2.0 co-simulation FMU (DATA only: no imports, no live objects).

The ports are the ``wrist`` plant contract (plant/contracts/wrist.yaml). Timing: after
doStep(t, h) the outputs are the state at t + h, computed with the inputs set before the
doStep held constant over [t, t + h]; any h > 0 works.
"""

FMU_NAME = "wrist_plant"
#: the pythonfmu slave class, which is also the FMU's model identifier (binary name)
CLASS_NAME = "WristPlant"
DESCRIPTION = (
    "exocosim wrist_plant: the TAWE wrist of paper A as a closed-chain Exudyn multibody model "
    "(2 DOF, q[1] = RUD, q[2] = FE; two crank-coupler loops; generalized-alpha, index-3 "
    "constraints).")
#: Python distributions the importing side needs; the build writes their versions into the
#: model description's description
REQUIRES = ("exudyn", "numpy")

#: (name, size, unit, description); size n >= 1 gives name[1] .. name[n], None a scalar
INPUTS = (
    ("tau_exo", 2, "N.m", "actuator torques u_e (Eq. (2)), clipped to +-torque_limit_nm"),
    ("tau_human", 2, "N.m", "human torque u1, generalized, on (RUD, FE)"),
    ("tau_tremor", 2, "N.m", "tremor torque, generalized, on (RUD, FE)"),
    ("tau_dist", 2, "N.m", "disturbance J_w^T w, generalized, on (RUD, FE)"),
)
OUTPUTS = (
    ("q", 2, "rad", "joint angles, q[1] = RUD (radial > 0), q[2] = FE (flexion > 0)"),
    ("qd", 2, "rad/s", "time derivative of q"),
    ("theta", 2, "rad", "actuator (crank) angles"),
    ("thetad", 2, "rad/s", "actuator (crank) velocities"),
    ("constraint_error", None, "m", "max loop-closure residual |C_i - B_i| - L_i"),
)
#: (output, input) pairs with direct feedthrough; none: every output depends on the state only
FEEDTHROUGH = ()

#: "module:Class" in this package: a frozen dataclass with from_mapping(values, where),
#: as_dict() and unit_of(name); every as_dict() entry is an FMU parameter (fixed)
PARAMS = "params:WristParams"
#: "module:Class": a frozen dataclass of solver settings; each field an FMU parameter, typed
#: from its default (float -> Real, int -> Integer, bool -> Boolean)
SETTINGS = "stepper:StepperSettings"
#: initial state, FMU parameters: (name, size, unit, description[, start])
STATE_PARAMETERS = (
    ("q0", 2, "rad", "initial joint angles (RUD, FE)"),
    ("qd0", 2, "rad/s", "initial joint velocities (RUD, FE)"),
)
#: build-time integer parameters (name, default, description) that are PARAMS fields and may
#: size ports (a str size names one); each value set is its own FMU file. The wrist has none.
STRUCTURAL = ()
#: "module:Class" of the stepper the slave builds at exitInitializationMode
STEPPER = "stepper:WristStepper"
