"""Test FMU: "a lab's own wrist plant", as paper A's wrist seen by another lab. The dynamics
are exocosim's Exudyn wrist (plant.wrist.stepper, imported from the repository: this FMU runs
only in a process where exocosim is importable), the face is not ours: ulnar deviation and
flexion in degrees (ulnar deviation positive, the opposite of the contract's RUD), rates in
deg/s, and one generalized torque input per axis (torque_ulnar positive towards ulnar
deviation, torque_fe towards flexion). It has no actuator inputs: an exoskeleton drives it
with generalized torques. Units are written into modelDescription.xml by
tests/cosim/lab_plant.py after the build (pythonfmu 0.7 has no unit field)."""
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class ExoTestLabWrist(Fmi2Slave):
    description = "lab wrist: Exudyn wrist in degrees, one torque per axis, ulnar positive"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.torque_ulnar = 0.0
        self.torque_fe = 0.0
        self.ulnar_deg = 0.0
        self.flexion_deg = 0.0
        self.ulnar_rate = 0.0
        self.flexion_rate = 0.0
        self.ulnar0_deg = 0.0
        self.flexion0_deg = 0.0
        self._stepper = None
        for name in ("ulnar0_deg", "flexion0_deg"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        for name in ("torque_ulnar", "torque_fe"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("ulnar_deg", "flexion_deg", "ulnar_rate", "flexion_rate"):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        initial=Fmi2Initial.exact))

    def exit_initialization_mode(self):
        from plant.wrist.stepper import WristStepper

        q0 = (-math.radians(self.ulnar0_deg), math.radians(self.flexion0_deg))
        self._stepper = WristStepper(q0=q0)
        self._publish()

    def do_step(self, current_time, step_size):
        s = self._stepper
        s.set_inputs([0.0, 0.0, -self.torque_ulnar, self.torque_fe, 0.0, 0.0, 0.0, 0.0])
        s.advance_to(current_time + step_size)
        self._publish()
        return True

    def _publish(self):
        q_rud, q_fe, qd_rud, qd_fe = self._stepper.outputs()[:4]
        self.ulnar_deg, self.flexion_deg = -math.degrees(q_rud), math.degrees(q_fe)
        self.ulnar_rate, self.flexion_rate = -math.degrees(qd_rud), math.degrees(qd_fe)

    def terminate(self):
        if self._stepper is not None:
            self._stepper.close()
