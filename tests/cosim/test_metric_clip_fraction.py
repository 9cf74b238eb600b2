"""The clip_fraction metric (issue 15: saturation made visible): the fraction of samples with
|a| > limit, from a scenario's metrics list, and its located errors."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cosim import metrics
from cosim.errors import ScenarioError
from cosim.scenario import MetricSpec


def test_fraction_of_a_sine_above_a_limit_is_its_closed_form():
    """|A sin| > L for the fraction 1 - (2 / pi) arcsin(L / A) of a period."""
    t = np.arange(200_000) / 200_000
    a = 2.0 * np.sin(2 * np.pi * 5 * t)
    for L in (0.5, 1.0, 1.9):
        expected = 1.0 - 2.0 / np.pi * np.arcsin(L / 2.0)
        assert metrics.clip_fraction(a, L) == pytest.approx(expected, abs=1e-4)
    assert metrics.clip_fraction(a, 2.0) == 0.0                 # the limit itself is no clip


def test_evaluate_per_element_with_units():
    df = pd.DataFrame({"c.tau_cmd[1]": [0.0, 1.5, -2.0, 0.5], "c.tau_cmd[2]": [0.0] * 4},
                      index=[0.0, 0.1, 0.2, 0.3])
    spec = MetricSpec(kind="clip_fraction", a="c.tau_cmd", limit=1.0)
    out = metrics.evaluate(df, [spec])
    assert out["value"].tolist() == [0.5, 0.0] and out["unit"].tolist() == ["1", "1"]


def test_limit_is_required_by_clip_fraction_and_only_by_it():
    with pytest.raises(ValueError, match="'limit' is needed by kind clip_fraction"):
        MetricSpec(kind="clip_fraction", a="c.tau_cmd")
    with pytest.raises(ValueError, match="'limit' is needed by kind clip_fraction, and only"):
        MetricSpec(kind="rms", a="c.tau_cmd", limit=1.0)
    with pytest.raises(ValueError, match="greater than 0"):
        MetricSpec(kind="clip_fraction", a="c.tau_cmd", limit=0.0)
    assert issubclass(ScenarioError, ValueError)
