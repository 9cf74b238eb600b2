"""The clock, for any base step, period, length and event tick (hypothesis): a component's
time is its integer tick times h, never an accumulated float; it steps exactly every
``period`` ticks; an event lands on its tick; and over 10^6 ticks nothing drifts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import exocosim

#: base steps a lab would use, several of them not exact in binary
STEPS = [1e-3, 5e-4, 2e-3, 1e-4, 4e-3, 0.01, 1.0 / 3000.0, 0.0007]
fixture_ok = settings(max_examples=40, deadline=None,
                      suppress_health_check=[HealthCheck.function_scoped_fixture])


def counter(blocks_file: str, h: float, period: int, n: int, events=()) -> dict:
    return {"name": "clock", "duration": n * h, "step": h,
            "components": {"c": {"block": f"{blocks_file}:Counter", "period": period * h}},
            "record": ["c.n", "c.t"], "events": list(events)}


@fixture_ok
@given(h=st.sampled_from(STEPS), period=st.integers(1, 37), n=st.integers(1, 3000))
def test_time_is_tick_times_h_for_any_step_and_period(blocks_file, h, period, n):
    df = exocosim.simulate(counter(blocks_file, h, period, n)).signals
    k = np.arange(n)              # the tick each row after the first closes
    step_tick = (k // period) * period
    # the record's time axis and the block's own t: an integer times h, exactly
    assert np.array_equal(df.index.to_numpy(), np.arange(n + 1) * h)
    assert np.array_equal(df["c.t"].to_numpy()[1:], step_tick * h)
    # n + 1 rows, the last at n h
    assert len(df) == n + 1 and df.index[-1] == n * h
    # it stepped exactly once every period ticks
    assert np.array_equal(df["c.n"].to_numpy()[1:], k // period + 1)


@fixture_ok
@given(h=st.sampled_from(STEPS), period=st.integers(1, 9), n=st.integers(2, 2000),
       data=st.data())
def test_an_event_lands_on_its_tick(blocks_file, h, period, n, data):
    tick = data.draw(st.integers(0, n - 1), label="event tick")
    df = exocosim.simulate(counter(blocks_file, h, period, n,
                                   [{"at": tick * h, "set": {"c.enabled": False}}])).signals
    # steps at ticks 0, period, 2 period, ... count only before the event's tick
    assert df["c.n"].iloc[-1] == -(-tick // period)


@pytest.mark.slow
def test_no_drift_over_a_million_ticks(blocks_file):
    n, h = 1_000_000, 1e-3
    df = exocosim.simulate(counter(blocks_file, h, 1, n)).signals
    t = df["c.t"].to_numpy()[1:]
    assert np.array_equal(t, np.arange(n) * h)
    assert df.index[-1] == 1000.0
    # what an accumulated clock would have given instead: off by far more than an ulp
    assert abs(np.cumsum(np.full(n, h))[-1] - n * h) > 1e-10
