"""The test plant as an FMU (data only)."""

FMU_NAME = "mass_spring_test_plant"
DESCRIPTION = "A mass-spring-damper, m xdd + c xd + k x = f, for the builder's tests."
REQUIRES = ("numpy", "scipy")
INPUTS = (("f", "n_masses", "N", "applied force"),)
OUTPUTS = (
    ("x", "n_masses", "m", "position"),
    ("v", "n_masses", "m/s", "velocity"),
    ("f_spring", "n_masses", "N", "spring force -k x"),
)
PARAMS = "params:MassSpringParams"
SETTINGS = "stepper:Settings"
STATE_PARAMETERS = (("x0", "n_masses", "m", "initial position", 0.01),
                    ("v0", "n_masses", "m/s", "initial velocity"))
STRUCTURAL = (("n_masses", 1, "number of independent masses"),)
STEPPER = "stepper:MassSpringStepper"
