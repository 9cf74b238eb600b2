"""The ``sea_arm_plant`` FMU as data: what fmus/python_plant.py needs to pack this package as a
pythonfmu FMI 2.0 co-simulation FMU (DATA only: no imports, no live objects).

The ports are the ``arm`` plant contract (plant/contracts/arm.yaml). Timing: after
doStep(t, h) the outputs are the state at t + h, computed with the inputs set before the
doStep held constant over [t, t + h]; any h > 0 works.
"""

FMU_NAME = "sea_arm_plant"
CLASS_NAME = "SeaArmPlant"
DESCRIPTION = (
    "exocosim sea_arm_plant: the cable-driven SEA upper-limb exoskeleton of paper B with the "
    "wearer's arm (de Leva segments) as an Exudyn multibody model: a kinematic tree over the "
    "active joints (default J1 abduction, J2 flexion, J4 elbow), a motor rotor and a series "
    "spring per joint (Eq. (1)-(2)), Table II cable friction (Eq. (14)) opposing motion, "
    "range-of-motion stops and gravity; generalized-alpha.")
REQUIRES = ("exudyn", "numpy")

INPUTS = (
    ("u", "n", "N.m", "motor torques on the rotors (Eq. (2)), clipped to +-torque_limit_nm"),
    ("tau_e", "n", "N.m", "the wearer's muscle torques on the links (Eq. (1))"),
    ("tau_dist", "n", "N.m", "disturbance torques on the links"),
)
OUTPUTS = (
    ("q", "n", "rad", "link (joint) angles of the active joints, port order J1, J2, J4, ..."),
    ("qd", "n", "rad/s", "time derivative of q"),
    ("theta", "n", "rad", "motor angles on the joint side (after gear and cable)"),
    ("thetad", "n", "rad/s", "time derivative of theta"),
    ("tau_o", "n", "N.m", "SEA output torque K (theta - q), the spring's measured torque"),
)
FEEDTHROUGH = ()

PARAMS = "params:SeaArmParams"
SETTINGS = "stepper:StepperSettings"
STATE_PARAMETERS = (
    ("q0", "n", "rad", "initial angles of the active joints"),
    ("qd0", "n", "rad/s", "initial velocities of the active joints"),
)
#: active_joints: the digits are the actuated joints (124 = J1, J2, J4: paper B's experiments)
STRUCTURAL = (("active_joints", 124, "actuated joints as digits, e.g. 124 = J1, J2, J4"),)
STEPPER = "stepper:SeaArmStepper"
