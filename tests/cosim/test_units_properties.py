"""Unit conversions, for every unit in the table: the factor against a physical definition
written here (independently of cosim.units), round trips and chains for any value
(hypothesis), quantities parsed from text, and located errors across dimensions."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cosim import units
from cosim.errors import UnitError

DEG = math.pi / 180.0

#: every spelling the table knows -> (what it measures, its value in SI units), from the
#: definitions: 1 deg = pi/180 rad, 1 rpm = 2 pi rad / 60 s, 1 N.mm = 1e-3 N.m, ...
DEFINITIONS: dict[str, tuple[str, float]] = {
    "1": ("dimensionless", 1.0), "": ("dimensionless", 1.0), "-": ("dimensionless", 1.0),
    "rad": ("angle", 1.0), "deg": ("angle", DEG), "°": ("angle", DEG),
    "rad/s": ("angular velocity", 1.0), "deg/s": ("angular velocity", DEG),
    "rpm": ("angular velocity", 2 * math.pi / 60),
    "rad/s2": ("angular acceleration", 1.0), "rad/s^2": ("angular acceleration", 1.0),
    "deg/s2": ("angular acceleration", DEG), "deg/s^2": ("angular acceleration", DEG),
    "s": ("time", 1.0), "ms": ("time", 0.001), "us": ("time", 0.000001), "min": ("time", 60.0),
    "Hz": ("frequency", 1.0), "kHz": ("frequency", 1000.0), "1/s": ("frequency", 1.0),
    "m": ("length", 1.0), "cm": ("length", 0.01), "mm": ("length", 0.001),
    "m/s": ("velocity", 1.0), "mm/s": ("velocity", 0.001),
    "m/s2": ("acceleration", 1.0), "m/s^2": ("acceleration", 1.0),
    "kg": ("mass", 1.0), "g": ("mass", 0.001),
    "kg.m2": ("inertia", 1.0), "kg.m^2": ("inertia", 1.0), "kg*m^2": ("inertia", 1.0),
    "N": ("force", 1.0), "mN": ("force", 0.001),
    "N.m": ("torque", 1.0), "Nm": ("torque", 1.0), "N*m": ("torque", 1.0),
    "N.mm": ("torque", 0.001), "mN.m": ("torque", 0.001),
    "N.m/rad": ("stiffness", 1.0), "N.m/deg": ("stiffness", 1.0 / DEG),
    "N.m.s/rad": ("damping", 1.0), "N.m/(rad/s)": ("damping", 1.0),
    "N.m/(rad.s)": ("integral gain", 1.0), "rad.s": ("angle time", 1.0),
    "V": ("voltage", 1.0), "A": ("current", 1.0), "W": ("power", 1.0), "J": ("energy", 1.0),
    "count": ("count", 1.0),
}
UNITS = sorted(DEFINITIONS)
SAME = [(a, b) for a, b in itertools.product(UNITS, UNITS)
        if DEFINITIONS[a][0] == DEFINITIONS[b][0]]
OTHER = [(a, b) for a, b in itertools.product(UNITS, UNITS)
         if DEFINITIONS[a][0] != DEFINITIONS[b][0]]
values = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False)


def test_every_unit_of_the_table_has_a_definition_here():
    assert set(units._UNITS) == set(DEFINITIONS)


@pytest.mark.parametrize("src,dst", SAME)
def test_factor_matches_the_definitions(src, dst):
    expected = DEFINITIONS[src][1] / DEFINITIONS[dst][1]
    assert units.factor(src, dst) == pytest.approx(expected, rel=4e-16)


@given(x=values, pair=st.sampled_from(SAME))
def test_round_trip_for_any_value(x, pair):
    src, dst = pair
    there = x * units.factor(src, dst)
    assert there * units.factor(dst, src) == pytest.approx(x, rel=1e-15, abs=1e-300)


@given(x=values, triple=st.sampled_from(
    [(a, b, c) for a, b in SAME for c in UNITS if DEFINITIONS[c][0] == DEFINITIONS[a][0]]))
def test_a_chain_of_conversions_is_the_direct_one(x, triple):
    a, b, c = triple
    chained = x * units.factor(a, b) * units.factor(b, c)
    assert chained == pytest.approx(x * units.factor(a, c), rel=1e-15, abs=1e-300)


@given(x=values, pair=st.sampled_from(SAME))
def test_quantities_parse_in_any_unit(x, pair):
    src, dst = pair
    if src in ("", "-"):  # "3 -" or "3 " is not how a quantity is written
        return
    text = f"{x!r} {src}"
    expected = x * DEFINITIONS[src][1] / DEFINITIONS[dst][1]
    assert units.parse_quantity(text, dst) == pytest.approx(expected, rel=1e-15, abs=1e-300)
    # no target unit: SI
    assert units.parse_quantity(text) == pytest.approx(x * DEFINITIONS[src][1], rel=1e-15,
                                                       abs=1e-300)


@pytest.mark.parametrize("unit", [u for u in UNITS if u not in ("", "-")])
def test_every_unit_parses_to_si(unit):
    # each unit once, also those alone in their dimension (no other unit converts to them)
    assert units.parse_quantity(f"2.5 {unit}") == pytest.approx(2.5 * DEFINITIONS[unit][1],
                                                                rel=1e-15)
    # without a space too, unless the unit starts with a digit ("4e-31/s" is ambiguous)
    text = f"-4e-3{unit}" if not unit[0].isdigit() else f"-4e-3 {unit}"
    assert units.parse_quantity(text, unit) == pytest.approx(-4e-3, rel=1e-15)


@pytest.mark.parametrize("src,dst", OTHER[:: max(1, len(OTHER) // 150)])
def test_different_quantities_do_not_convert(src, dst):
    with pytest.raises(UnitError) as err:
        units.factor(src, dst, where="a.y -> b.u")
    text = str(err.value)
    assert f"cannot convert '{src}'" in text and f"to '{dst}'" in text and "(a.y -> b.u)" in text


def test_unknown_unit_lists_the_known_ones():
    with pytest.raises(UnitError, match=r"unknown unit 'furlong' \(plant.q\); known units: .*rad"):
        units.factor("furlong", "m", where="plant.q")


def test_undeclared_units_pass_and_durations_parse():
    assert units.factor(None, "deg") == 1.0 and units.factor("rad", None) == 1.0
    assert units.seconds("4 ms") == pytest.approx(0.004, rel=1e-15)
    assert units.seconds("2 min") == 120.0 and units.seconds(60) == 60.0
    assert units.parse_quantity("7 furlongs") == "7 furlongs"  # not a quantity: unchanged
    with pytest.raises(UnitError, match=r"expected a duration such as '4 ms' or 0.004 "
                                        r"\(duration\) \(units s, ms, us, min\), found '2 Hz'"):
        units.seconds("2 Hz", where="duration")
    with pytest.raises(UnitError, match=r"expected a duration such as '4 ms' or 0.004 "
                                        r"\(duration\) \(units s, ms, us, min\), found 'soon'"):
        units.seconds("soon", where="duration")
    with pytest.raises(UnitError, match=r"or 0.004 \(units s, ms, us, min\), found 'soon'"):
        units.seconds("soon")
    # a bare number in text is a number
    assert units.parse_quantity("3.5") == 3.5 and units.parse_quantity("1e-3", "s") == 1e-3
