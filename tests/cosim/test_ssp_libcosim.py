"""The SSP we export runs in another co-simulation master, libcosim (libcosimpy, an optional
test dependency), and gives our signals under Jacobi.

libcosim's fixed-step algorithm steps every FMU from the values transferred at the end of the
previous step, which is our Jacobi. It takes the step from the SSD's osp:FixedStepAlgorithm
annotation, the parameter set as initial values and the connections' linear transformations.
Its time is an integer count of nanoseconds, ours k * h in floating point: closed-form
signals of time differ by about 1e-16, and the sensor's finite-difference derivative
amplifies that to about 4e-14."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.api import plan_scenario, simulate
from cosim.ssp_export import export_ssp

pytest.importorskip("libcosimpy", reason="libcosimpy (pip install libcosimpy) runs the SSP")

SIGNALS = Path(__file__).resolve().parents[2] / "scenarios" / "examples" / "signal_fmus.yaml"


def run_libcosim(ssp: Path, step_s: float, n_steps: int, columns: list[str]) -> np.ndarray:
    """Values of ``columns`` (component.variable) after each of ``n_steps`` steps."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp), step_size=round(step_s * 1e9))
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    refs = {}
    for slave in ex.slave_infos():
        names = {v.name.decode(): v.reference for v in ex.slave_variables(slave.index)}
        refs[slave.name.decode()] = (slave.index, names)
    targets = [(refs[c][0], refs[c][1][v]) for c, v in (col.split(".", 1) for col in columns)]
    rows = np.empty((n_steps, len(columns)))
    for k in range(n_steps):
        assert ex.step(), f"libcosim failed at step {k}"
        rows[k] = [observer.last_real_values(i, [r])[0] for i, r in targets]
    return rows


def test_the_exported_ssp_runs_in_libcosim_with_our_jacobi_signals(tmp_path):
    plan = plan_scenario(SIGNALS)
    assert plan.algorithm == "jacobi"
    ssp = tmp_path / "signals.ssp"
    export_ssp(plan, ssp)
    ours = simulate(plan).signals
    theirs = run_libcosim(ssp, plan.h, plan.n_ticks, list(ours.columns))
    mine = ours.to_numpy()[1:]                   # row k + 1: after step k
    np.testing.assert_allclose(theirs, mine, rtol=0, atol=1e-12)
    assert np.ptp(mine, axis=0).min() > 1e-3         # every signal moves: not a trivial match
