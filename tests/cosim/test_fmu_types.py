"""Every FMI type through the master: each read and written with its own call, recorded with
its dtype, connected by the documented rules, set by events; compared with fmpy.simulate_fmu
and with the closed forms the test FMU computes (fmu_src/c/types.c)."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

import exocosim
from cosim.errors import ScenarioError
from cosim.fmu import FMUComponent, FMUInfo

VERSIONS = ["2.0", "3.0"]
INTS3 = {"int8": ("Int8", 5), "uint8": ("UInt8", 250), "int16": ("Int16", -300),
         "uint16": ("UInt16", 40000), "int32": ("Int32", -7), "uint32": ("UInt32", 4000000000),
         "int64": ("Int64", -(2**40)), "uint64": ("UInt64", 2**52)}


def inputs(version):
    """Start values of the inputs, one per type (FMI 2 has Real, Integer, Boolean, Enum)."""
    if version == "2.0":
        return {"u_f64": 1.25, "u_int32": -7, "u_bool": True, "u_enum": 3}
    return {"u_f64": 1.25, "u_f32": 0.375, "u_bool": True, "u_enum": 3,
            **{f"u_{k}": v for k, (_, v) in INTS3.items()}}


def expected(version):
    """types.c with the default parameters (p_f64 0.5, p_f32 0.25, p_i8 3, p_u64 7, p_i32 2,
    p_bool false, p_str "abc", p_bin 0a0b0c)."""
    out = {"y_f64": 1.75, "y_int32": -14, "y_bool": True, "y_enum": 1, "y_strlen": 3}
    if version == "3.0":
        out.update({"y_f32": 1.0, "y_int8": 8, "y_uint8": 251, "y_int16": -301,
                    "y_uint16": 80000 % 2**16, "y_uint32": 4000000003, "y_int64": -(2**40) - 5,
                    "y_uint64": 2**52 + 7, "y_binsum": 33})
    return out


def run_types(path, params, duration=0.01, **extra):
    return exocosim.simulate({"name": "t", "duration": duration, "components": {
        "t": {"fmu": str(path), "parameters": params}}, **extra}, progress=False)


@pytest.mark.parametrize("version", VERSIONS)
def test_every_type_recorded_with_its_dtype_and_value(c_fmu, version):
    res = run_types(c_fmu("types", version), inputs(version))
    assert res.complete, res.error
    df = res.signals
    want = expected(version)
    for name, value in want.items():
        col = df[f"t.{name}"]
        assert (col == value).all(), (name, col.iloc[0], value)
    dtypes = {"y_f64": "float64", "y_int32": "int32", "y_bool": "bool", "y_enum": "int64",
              "y_f32": "float32", "y_int8": "int8", "y_uint8": "uint8", "y_int16": "int16",
              "y_uint16": "uint16", "y_uint32": "uint32", "y_int64": "int64",
              "y_uint64": "uint64"}
    for name in want:
        if name in dtypes:
            assert str(df[f"t.{name}"].dtype) == dtypes[name], name
    # y_count counts doSteps: the FMU was stepped once per tick, outputs after each step
    np.testing.assert_array_equal(df["t.y_count"].to_numpy(), np.arange(len(df)))
    # String outputs are no signals: never recorded
    assert "t.y_str" not in df.columns


@pytest.mark.parametrize("version", VERSIONS)
def test_outputs_match_fmpy_simulate_fmu(c_fmu, version):
    path = c_fmu("types", version)
    res = run_types(path, inputs(version), duration=0.005)
    ref = simulate_fmu(str(path), stop_time=0.005, output_interval=0.001,
                       start_values=inputs(version), output=list(expected(version)))
    for name in expected(version):
        np.testing.assert_array_equal(res.signals[f"t.{name}"].to_numpy(),
                                      ref[name].astype(res.signals[f"t.{name}"].dtype), name)


def test_parquet_keeps_the_dtypes(c_fmu, tmp_path):
    from cosim.api import run
    from cosim.results import load

    out = run({"name": "t", "duration": 0.003, "components": {
        "t": {"fmu": str(c_fmu("types", "3.0")), "parameters": inputs("3.0")}}},
        out=tmp_path, progress=False, report=False)
    df = load(out.folder)
    assert str(df["t.y_uint64"].dtype) == "uint64" and df["t.y_uint64"].iloc[-1] == 2**52 + 7
    assert str(df["t.y_bool"].dtype) == "bool" and str(df["t.y_int8"].dtype) == "int8"


def test_string_binary_enum_parameters_are_set_with_their_calls(c_fmu):
    res = run_types(c_fmu("types", "3.0"), {**inputs("3.0"), "p_str": "hello world",
                                            "p_bin": "0x01ff", "u_enum": "Slow"})
    last = res.signals.iloc[-1]
    assert last["t.y_strlen"] == 11 and last["t.y_binsum"] == 256
    assert last["t.y_enum"] == 3  # Slow (2) -> 3
    info = FMUInfo.read(c_fmu("types", "3.0"))
    with FMUComponent("t", info) as comp:
        comp.instantiate()
        comp.set_value("p_str", "xyz")
        comp.set_value("p_bin", b"\x05\x06")
        comp.connect_inputs([])
        comp.initialize()
        assert comp.get_value("y_str") == "xyz"
        assert comp.get_value("p_bin") == b"\x05\x06"
        assert comp.get_value("y_binsum") == 11


@pytest.mark.parametrize("version", VERSIONS)
def test_typed_outputs_connect_and_events_set_typed_inputs(c_fmu, version):
    path = str(c_fmu("types", version))
    cons = ["a.y_int32 -> b.u_int32", "a.y_bool -> b.u_bool", "a.y_enum -> b.u_enum",
            "a.y_int32 -> b.u_f64"]  # Integer -> Real is allowed
    if version == "3.0":
        cons += ["a.y_int8 -> b.u_int16", "a.y_uint16 -> b.u_uint32", "a.y_f32 -> b.u_f32"]
    res = exocosim.simulate({
        "name": "c", "duration": 0.01, "components": {
            "a": {"fmu": path, "parameters": inputs(version)}, "b": {"fmu": path}},
        "connections": cons,
        "events": [{"at": 0.005, "set": {"a.u_int32": 9, "a.u_bool": False}}]},
        progress=False)
    assert res.complete, res.error
    df = res.signals
    before, after = df.loc[0.004], df.loc[0.006]
    assert before["a.y_int32"] == -14 and after["a.y_int32"] == 18  # event: 9 * p_i32
    assert before["b.y_int32"] == -28 and after["b.y_int32"] == 36   # a.y_int32 * 2
    assert before["b.y_f64"] == -13.5 and after["b.y_f64"] == 18.5   # a.y_int32 + 0.5
    assert before["a.y_bool"] and not after["a.y_bool"]
    assert before["b.y_bool"] and not after["b.y_bool"]              # xor with p_bool = false
    assert (df["b.y_enum"].iloc[1:] == 2).all()                      # 3 -> 1 -> 2
    if version == "3.0":
        assert (df["b.y_int16"].iloc[1:] == 7).all()                 # (5 + 3) - 1
        assert (df["b.y_uint32"].iloc[1:] == (80000 % 2**16) + 3).all()
        assert (df["b.y_f32"].iloc[1:] == np.float32(2.25)).all()    # 2 * 1.0 + 0.25


@pytest.mark.parametrize("con, message", [
    ("a.y_f64 -> b.u_int32", "a Real output \\(Float64\\) cannot drive the Int32 input"),
    ("a.y_int32 -> b.u_bool", "cannot drive the Boolean input 'u_bool'; only Boolean"),
    ("a.y_int32 -> b.u_int8", "range -2147483648..2147483647\\) does not fit the Int8 input"),
    ("a.y_int32 -> b.u_enum", "the Enumeration input 'u_enum' takes an Enumeration output"),
    ("a.y_str -> b.u_f64", "'a.y_str' is String; only Real, Integer, Enumeration and Boolean"),
    ("a.y_f64 -> b.tick", "'b.tick' is Clock"),
])
def test_incompatible_connections_are_refused(c_fmu, con, message):
    path = str(c_fmu("types", "3.0"))
    with pytest.raises(ScenarioError, match=message):
        exocosim.simulate({"name": "c", "duration": 0.01, "components": {
            "a": {"fmu": path}, "b": {"fmu": path}}, "connections": [con]})


def test_gain_on_an_integer_connection_is_refused(c_fmu):
    path = str(c_fmu("types", "3.0"))
    with pytest.raises(ScenarioError, match="takes values as they are: no gain"):
        exocosim.simulate({"name": "c", "duration": 0.01, "components": {
            "a": {"fmu": path}, "b": {"fmu": path}},
            "connections": [{"from": "a.y_int32", "to": "b.u_int32", "gain": 2}]})


@pytest.mark.parametrize("params, message", [
    ({"p_i8": 200}, "200 does not fit Int8 \\(-128..127\\)"),
    ({"p_i8": 101}, "'p_i8' = 101 is outside the range declared by the FMU: min = -100"),
    ({"p_f64": "20 m"}, "'p_f64' = 20.0 is outside the range declared by the FMU"),
    ({"u_enum": "Medium"}, "no item 'Medium' in the enumeration; items: Off, Slow, Fast"),
    ({"u_enum": 7}, "'u_enum' = 7 is outside the range declared by the FMU: min = 1"),
    ({"p_bin": "xyz"}, "a Binary value is written as hex digits"),
    ({"tick": 1}, "a Clock cannot be set"),
    ({"u_int32": 1.5}, "expected an integer \\(Int32\\), found 1.5"),
])
def test_values_checked_against_type_and_declared_range(c_fmu, params, message):
    with pytest.raises(ScenarioError, match=message):
        run_types(c_fmu("types", "3.0"), params)


def test_event_on_a_fixed_parameter_and_out_of_range_event(c_fmu):
    path = c_fmu("types", "3.0")
    with pytest.raises(ScenarioError, match="'t.p_i32' is a fixed parameter") as info:
        run_types(path, {}, events=[{"at": 0.005, "set": {"t.p_i32": 3}},
                                    {"at": 0.005, "set": {"t.p_i8": 120}}])
    assert "outside the range declared by the FMU" in str(info.value)  # reported together


def test_int64_beyond_2_53_is_refused_with_the_variable_named(c_fmu):
    from cosim.errors import FMUError

    with pytest.raises(FMUError, match=r"fmi3GetUInt64 .*'y_uint64' = 1152921504606846983 is "
                       r"beyond 2\*\*53"):
        run_types(c_fmu("types", "3.0"), {"u_uint64": 2**60})
