"""Test FMU (pythonfmu) that misbehaves on purpose from t >= at_s: mode 1 raises in do_step,
2 returns False, 3 outputs NaN, 4 calls os._exit(5), 5 busy-waits spin_s per step in Python
(a slow plant, for interrupt tests), 6 refuses a non-finite input as a plant's solver would
(returns False), 7 raises with printf conversions in the message ('%s %n', 100%). y = u + t + h
otherwise. With EXOCOSIM_TEST_MARKER set, each instantiation appends a line to that file."""
import math
import os
import time

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class ExoTestFaultyPy(Fmi2Slave):
    description = "test FMU failing on purpose (raise, False, NaN, os._exit, slow)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        marker = os.environ.get("EXOCOSIM_TEST_MARKER")
        if marker:
            with open(marker, "a") as f:
                f.write("instantiated\n")
        self.u = 0.0
        self.y = 0.0
        self.at_s = 1e300
        self.spin_s = 0.0
        self.mode = 0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    initial=Fmi2Initial.exact))
        for name in ("at_s", "spin_s"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        self.y = self.u + current_time + step_size
        if self.mode == 6 and not math.isfinite(self.u):
            return False
        if current_time < self.at_s:
            return True
        if self.mode == 1:
            raise RuntimeError(f"raised on purpose at t = {current_time:g} s")
        if self.mode == 7:
            raise ValueError(f"bad value %s %s %s %s %s %n at t = {current_time:g} s (100%)")
        if self.mode == 2:
            return False
        if self.mode == 3:
            self.y = float("nan")
        elif self.mode == 4:
            os._exit(5)
        elif self.mode == 5:
            end = time.perf_counter() + self.spin_s
            while time.perf_counter() < end:
                pass
        return True
