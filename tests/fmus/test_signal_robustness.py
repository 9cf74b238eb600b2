"""The signal FMUs never crash: every parameter given bad values either initializes or fails
with a message naming it; calls out of order are refused with a message; several instances
of one FMU do not share state."""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmus.signal_spec import SPECS

BAD_REALS = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e300]
BAD_INTS = [-1, 0, 17, 2**31 - 1, -(2**31)]
STEP = {"sensor_filter": 1e-3, "tremor": 1e-3, "human": 4e-3}


def _parameters(name: str) -> list[tuple[str, str]]:
    out = []
    for v in SPECS[name].variables:
        if v.causality == "parameter" and v.type in ("Real", "Integer"):
            out.append((v.names(2)[0], v.type))
    return out


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("name", sorted(SPECS))
def test_bad_values_never_crash(signal_fmu, open_fmu, name, version):
    path = signal_fmu(name, version)
    d = open_fmu(path)
    variables = fmpy.read_model_description(str(path)).modelVariables
    outputs = [v.name for v in variables if v.causality == "output"]
    # moderate nonzero inputs, so that a filter or law built from a bad value shows in y
    inputs = {v.name: 0.1 * (i + 1) for i, v in enumerate(variables) if v.causality == "input"}
    for param, type_ in _parameters(name):
        for value in BAD_REALS if type_ == "Real" else BAD_INTS:
            d.reset()
            d.messages.clear()
            try:
                d.setup({param: value})
            except FMICallException:
                # failed: the message names the parameter (n: the structural one)
                assert param.split("[")[0] in d.log_text(), (param, value, d.log_text())
                continue
            try:
                for k in range(3):
                    d.set(inputs)
                    d.step(k * STEP[name], STEP[name])
            except FMICallException:
                assert d.messages, (param, value)  # a refused step says why
                continue
            # accepted: the outputs are numbers, not NaN or inf
            values = d.get(outputs)
            assert len(values) == len(outputs)
            bad = [n for n, x in zip(outputs, values) if not np.isfinite(x)]
            assert not bad, f"{name}: {param} = {value} gives non-finite {', '.join(bad)}"


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_calls_out_of_order_are_refused(signal_fmu, open_fmu, version):
    d = open_fmu(signal_fmu("human", version))
    with pytest.raises(FMICallException):
        d.step(0.0, 1e-3)  # before initialization
    assert "called in state Instantiated" in d.log_text()
    d.setup({})
    with pytest.raises(FMICallException):
        d.fmu.exitInitializationMode()
    assert "called in state StepMode" in d.log_text()
    with pytest.raises(FMICallException):
        d.step(0.0, -1e-3)
    assert "step size -0.001" in d.log_text()
    d.reset()
    d.setup({})
    d.fmu.terminate()
    with pytest.raises(FMICallException):
        d.step(0.0, 1e-3)
    with pytest.raises(FMICallException):
        d.set({"q[1]": 0.1})
    assert "reset the instance first" in d.log_text()
    d.reset()
    d.setup({})
    d.step(0.0, 1e-3)


PARAMS = {"sensor_filter": {"noise": 1, "noise_std": 0.01}, "tremor": {}, "human": {}}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_instances_do_not_share_state(signal_fmu, open_fmu, run_fmu, name):
    path = signal_fmu(name, "3.0")
    outputs = [v.name for v in fmpy.read_model_description(str(path)).modelVariables
               if v.causality == "output"]
    steps, h = 300, STEP[name]
    inputs = {v: np.linspace(0.0, 0.3, steps) for v in
              [f"{s.name}[{c}]" for s in SPECS[name].variables if s.causality == "input"
               for c in (1, 2)]}
    alone = {}
    for seed in (1, 2):
        d = open_fmu(path, name=f"alone{seed}")
        d.setup({**PARAMS[name], "seed": seed})
        alone[seed] = run_fmu(d, inputs, outputs, h, steps)
    pair = {seed: open_fmu(path, name=f"pair{seed}") for seed in (1, 2)}
    for seed, d in pair.items():
        d.setup({**PARAMS[name], "seed": seed})
    got = {seed: np.empty_like(alone[seed]) for seed in pair}
    for k in range(steps):
        for seed, d in pair.items():
            d.set({n: v[k] for n, v in inputs.items()})
            d.step(k * h, h)
            got[seed][k] = d.get(outputs)
    for seed in pair:
        assert np.array_equal(got[seed], alone[seed])
    assert not np.array_equal(alone[1], alone[2])
