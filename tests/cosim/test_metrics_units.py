"""Metrics of two signals in different units (cosim/metrics.py): b is converted into a's unit,
another quantity is refused; figures plot one unit per panel (cosim/report.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cosim.errors import ScenarioError
from cosim.metrics import evaluate
from cosim.report import _in_unit
from cosim.scenario import MetricSpec


@pytest.fixture
def frame() -> pd.DataFrame:
    t = np.arange(0.0, 10.0, 0.001)                       # three periods of 0.3 Hz
    r1 = 0.3 * np.sin(2 * np.pi * 0.3 * t)                   # rad
    q = r1 - 0.318 * np.cos(2 * np.pi * 0.3 * t) * np.sqrt(2)  # rad, RMSE(q - r1) = 0.318
    df = pd.DataFrame({"plant.q": np.degrees(q), "human.r1": r1, "human.tau": 0.1 * r1,
                       "other.x": r1}, index=pd.Index(t, name="t"))
    df.attrs["units"] = {"plant.q": "deg", "human.r1": "rad", "human.tau": "N.m",
                         "other.x": None}
    return df


def test_rmse_of_a_deg_signal_against_a_rad_signal(frame):
    """The issue's case: q recorded in deg, r1 in rad; the truth is 0.318 rad = 18.2 deg."""
    table = evaluate(frame, [MetricSpec(kind="rmse", a="plant.q", b="human.r1"),
                             MetricSpec(kind="rmse", a="human.r1", b="plant.q")])
    assert table["value"][0] == pytest.approx(np.degrees(0.318), rel=1e-3)
    assert table["unit"][0] == "deg"
    assert table["value"][1] == pytest.approx(0.318, rel=1e-3)
    assert table["unit"][1] == "rad"
    lag = evaluate(frame, [MetricSpec(kind="lag", a="plant.q", b="human.r1")])
    assert lag["unit"][0] == "s"


def test_other_quantities_are_refused_undeclared_pass(frame):
    with pytest.raises(ScenarioError, match=r"metric 'e' compares 'plant.q' \(deg\) with "
                                            r"'human.tau' \(N.m\): cannot convert 'N.m' "
                                            r"\(torque\) to 'deg' \(angle\)"):
        evaluate(frame, [MetricSpec(name="e", kind="rmse", a="plant.q", b="human.tau")])
    table = evaluate(frame, [MetricSpec(kind="rmse", a="other.x", b="human.r1")])
    assert table["value"][0] == 0.0                 # no unit declared: taken as it is


def test_a_panel_plots_in_its_first_unit():
    assert _in_unit("deg", "rad", "q")[:2] == (pytest.approx(np.pi / 180), "q")
    assert _in_unit("N.m", "rad", "tau") == (1.0, "tau [N.m]", "N.m")
    assert _in_unit(None, "rad", "x") == (1.0, "x", None)
