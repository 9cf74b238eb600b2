"""The pythonfmu slave base class shared by every Python plant FMU (built by
fmus/python_plant.py, whose docstring describes the plant-package interface it serves).

This module is copied into each plant FMU under a name unique to the build, and runs there
without exocosim: it imports only pythonfmu and the standard library. The generated slave
script derives a class from :class:`PlantSlave` and sets :attr:`PlantSlave.TABLE`, the plant's
fmu_table resolved by the build into literals:

    fmu_name, package            the FMU's name and the unique name of the copied package
    params, settings, stepper    "module:Class" in the package (settings may be None)
    inputs, outputs              [[variable name, description], ...] in port order
    parameters                   [[name, type, start, description], ...]; type is "Real",
                                 "Integer" or "Boolean"; the PARAMS fields
    state                        [[port, [variable names], [starts], description], ...]
    settings_fields              [[name, type, start, description], ...]
    structural                   {name: int}, passed to PARAMS.from_mapping with the others

Value references follow the order inputs, outputs, parameters, state, settings, so the inputs
and the outputs are contiguous: a master's batched ``fmi2SetReal`` of all inputs and
``fmi2GetReal`` of all outputs in order take a fast path (one slice each, no per-variable
Python call). Outputs are read from the stepper lazily, at the first get after a step.

Error handling (the FMI boundary): a failure in exitInitializationMode is logged and re-raised
(pythonfmu reports Error/Fatal); a failed step, non-finite inputs or a doStep that does not
start where the plant is are logged with the time and return Discard (pythonfmu 0.7 turns an
exception in do_step into Fatal, so none escapes); setting an output, or a parameter after
initialization, raises with the variable named.
"""

from __future__ import annotations

import importlib
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real

_INPUT, _OUTPUT, _PARAMETER = 0, 1, 2
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_CONVERT = {"Real": float, "Integer": int, "Boolean": bool}
_CAUSALITY = {_INPUT: Fmi2Causality.input, _OUTPUT: Fmi2Causality.output,
              _PARAMETER: Fmi2Causality.parameter}


def load(package: str, ref: str) -> type:
    """The class named by ``"module:Class"`` in ``package``."""
    module, _, name = ref.partition(":")
    return getattr(importlib.import_module(f"{package}.{module}"), name)


class PlantSlave(Fmi2Slave):
    """A plant stepper behind FMI 2.0 co-simulation, driven by :attr:`TABLE`."""

    #: the resolved fmu_table (module docstring); set by the generated subclass
    TABLE: dict = {}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        t = self.TABLE
        self.author, self.license = "exocosim", "BSD-3-Clause"
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=0.001)
        self._name = t["fmu_name"]
        self._params_cls = load(t["package"], t["params"])
        self._settings_cls = load(t["package"], t["settings"]) if t["settings"] else None
        self._stepper_cls = load(t["package"], t["stepper"])
        self._stepper = None
        self._outputs_stale = False        # outputs in _v lag the stepper (after a step)
        self._preview_stale = True         # outputs in _v lag the parameters (before init)
        self._v: list = []                 # value of every variable, indexed by value reference
        self._kind: list[int] = []
        self._types: dict[str, str] = {}
        for name, desc in t["inputs"]:
            self._add("Real", name, _INPUT, 0.0, desc, variability=Fmi2Variability.continuous)
        for name, desc in t["outputs"]:
            self._add("Real", name, _OUTPUT, 0.0, desc, variability=Fmi2Variability.continuous,
                      initial=Fmi2Initial.exact)
        self._param_vrs = [self._add(typ, name, _PARAMETER, start, desc)
                           for name, typ, start, desc in t["parameters"]]
        self._state_vrs = [(port, [self._add("Real", n, _PARAMETER, x, desc)
                                   for n, x in zip(names, starts)])
                           for port, names, starts, desc in t["state"]]
        self._setting_vrs = [self._add(typ, name, _PARAMETER, start, desc)
                             for name, typ, start, desc in t["settings_fields"]]
        self._n_in, self._n_out = len(t["inputs"]), len(t["outputs"])
        self._out0 = self._n_in
        self._out1 = self._n_in + self._n_out
        self._real = frozenset(vr for vr, var in self.vars.items() if isinstance(var, Real))
        self._in_vrs = list(range(self._n_in))           # the batched calls of a master
        self._out_vrs = list(range(self._out0, self._out1))

    def _add(self, typ: str, name: str, role: int, start: object, description: str,
             **attrs: object) -> int:
        vr = len(self._v)
        self._v.append(start)
        self._kind.append(role)
        self._types[name] = typ
        if role == _PARAMETER:
            attrs.setdefault("variability", Fmi2Variability.fixed)
        var = _TYPES[typ](name, causality=_CAUSALITY[role], description=description or None,
                          getter=lambda vr=vr: self._get(vr),
                          setter=lambda x, vr=vr: self._set(vr, x), **attrs)
        self.register_variable(var)
        if var.value_reference != vr:
            raise RuntimeError(f"{self._name}: value reference {var.value_reference} of '{name}' "
                               f"is not its index {vr}")
        return vr

    # -- values ------------------------------------------------------------------------------
    def _get(self, vr: int) -> object:
        if self._stepper is None:
            if self._preview_stale:
                self._preview_outputs()
        elif self._outputs_stale:
            self._read_outputs()
        return self._v[vr]

    def _set(self, vr: int, value: object) -> None:
        kind = self._kind[vr]
        if kind == _OUTPUT:
            raise ValueError(f"{self._name}: '{self.vars[vr].name}' is an output; it cannot be "
                             "set")
        if kind == _PARAMETER and self._stepper is not None:
            raise ValueError(f"{self._name}: parameter '{self.vars[vr].name}' is fixed; set it "
                             "before the end of initialization mode")
        self._v[vr] = value
        if kind == _PARAMETER:
            self._preview_stale = True

    def get_real(self, vrs):
        """Batched fast path for all outputs in order; otherwise one value per reference,
        with pythonfmu's type check."""
        if vrs == self._out_vrs and self._stepper is not None:
            return self._read_outputs() if self._outputs_stale else self._v[self._out0:self._out1]
        if not self._real.issuperset(vrs):
            return super().get_real(vrs)
        get = self._get
        return [float(get(vr)) for vr in vrs]

    def set_real(self, vrs, values):
        """Batched fast path for all inputs in order; otherwise one value per reference."""
        n_in = self._n_in
        if vrs == self._in_vrs:
            self._v[0:n_in] = values
            return
        v, kind = self._v, self._kind
        for vr, x in zip(vrs, values):
            if 0 <= vr < n_in:
                v[vr] = x
            elif vr in self._real and kind[vr] != _INPUT:
                self._set(vr, x)
            else:
                super().set_real([vr], [x])     # raises pythonfmu's type error

    # -- lifecycle ---------------------------------------------------------------------------
    def _params(self):
        t, v = self.TABLE, self._v
        values = {name: v[vr] for (name, *_), vr in zip(t["parameters"], self._param_vrs)}
        return self._params_cls.from_mapping({**values, **t["structural"]}, where=self._name)

    def _start(self) -> dict[str, list[float]]:
        v = self._v
        return {port: [float(v[vr]) for vr in vrs] for port, vrs in self._state_vrs}

    def _settings(self):
        if self._settings_cls is None:
            return None
        v = self.TABLE["settings_fields"]
        return self._settings_cls(**{name: _CONVERT[typ](self._v[vr])
                                     for (name, typ, *_), vr in zip(v, self._setting_vrs)})

    def _preview_outputs(self) -> None:
        """Outputs before the stepper exists (the plant's preview of its initial state)."""
        self._preview_stale = False
        try:
            out = self._stepper_cls.preview_outputs(self._params(), self._start())
        except ValueError:
            return                          # reported at exit_initialization_mode
        self._v[self._out0:self._out1] = [float(x) for x in out]

    def exit_initialization_mode(self):
        try:
            self._stepper = self._stepper_cls.from_fmu(self._params(), self._settings(),
                                                       self._start())
        except Exception as exc:   # FMI boundary: report any failure through the FMU logger
            self.log(f"{self._name}: cannot initialise: {exc}", Fmi2Status.error)
            raise
        self._outputs_stale = True

    def do_step(self, current_time, step_size):
        s = self._stepper
        if s is None:
            self.log(f"{self._name}: doStep before exitInitializationMode", Fmi2Status.error)
            return False
        t_now = s.time
        if abs(current_time - t_now) > 1e-9 * max(1.0, abs(t_now)):
            self.log(f"{self._name}: doStep at t = {current_time!r} s but the plant is at "
                     f"t = {t_now!r} s (steps must follow each other)", Fmi2Status.error)
            return False
        u = self._v[0:self._n_in]
        if not math.isfinite(sum(u)):
            bad = {self.vars[vr].name: x for vr, x in enumerate(u) if not math.isfinite(x)}
            self.log(f"{self._name}: inputs at t = {current_time:.9g} s are not finite: {bad}",
                     Fmi2Status.error)
            return False
        try:
            s.set_inputs(u)
            s.advance_to(current_time + step_size)
        except Exception as exc:   # FMI boundary: an exception here would make the FMU fatal
            self.log(f"{self._name}: step at t = {current_time:.9g} s failed: {exc}",
                     Fmi2Status.error)
            return False
        self._outputs_stale = True              # read when asked for (get_real)
        return True

    def _read_outputs(self) -> list:
        """The outputs from the stepper, stored in _v and returned in output order."""
        out = self._stepper.outputs()
        self._v[self._out0:self._out1] = out
        self._outputs_stale = False
        return out

    def terminate(self):
        if self._stepper is not None:
            self._stepper.close()
