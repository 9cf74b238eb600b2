"""Jacobi against closed forms: block chains, connections with unit factors, gains and
offsets (the gathered path, not the in-place one), FMUs and blocks mixed, a slower block.

Every component stepped at tick k writes the row k + 1 of the record (time (k + 1) h). Under
Jacobi it reads what the signals were at the end of tick k - 1, i.e. the row k: each hop of a
chain adds one tick, f(t) = g(x(t - h)). Under Gauss-Seidel a component later in the order
reads the same tick's values: no delay. The closed forms below are written per row from that
rule alone, independent of the master's buffers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import exocosim
from cosim.api import plan_scenario

H = 1e-3
N = 60
DEG = 180.0 / math.pi
K1, G1, O1 = 1.5, 2.0, 0.25      # g1: gain block in deg; rad -> deg connection, gain, offset
K2, G2, O2 = -3.0, 0.5, -0.125   # g2: gain block in rad; deg -> rad connection, gain, offset


def scenario(components, connections, algorithm, record, duration=N * H):
    return {"name": "jacobi", "duration": duration, "step": H, "components": components,
            "connections": connections, "master": {"algorithm": algorithm}, "record": record}


def block_chain(blocks_file, algorithm):
    return scenario(
        {"src": {"block": f"{blocks_file}:RadSource"},
         "g1": {"block": f"{blocks_file}:DegGain", "parameters": {"k": K1}},
         "g2": {"block": f"{blocks_file}:RadGain", "parameters": {"k": K2}}},
        [{"from": "src.y", "to": "g1.u", "gain": G1, "offset": O1},
         {"from": "g1.y", "to": "g2.u", "gain": G2, "offset": O2}],
        algorithm, ["src.y", "g1.y", "g2.y"])


def hop(x: np.ndarray, k: float, scale: float, offset: float, delay: int) -> np.ndarray:
    """Rows of y = k (scale x + offset): row r comes from the step at tick r - 1, which read
    row r - delay of x (Jacobi: delay 1, Gauss-Seidel: 0); row 0 is the start value 0."""
    y = np.zeros_like(x)
    for r in range(1, len(x)):
        y[r] = k * (scale * x[r - delay] + offset)
    return y


@pytest.mark.parametrize("algorithm,delay", [("jacobi", 1), ("gauss-seidel", 0)])
def test_block_chain_with_gains_offsets_and_units(blocks_file, algorithm, delay):
    plan = plan_scenario(block_chain(blocks_file, algorithm))
    assert set(plan.delays.values()) == {delay}
    df = exocosim.simulate(plan).signals
    t = df.index.to_numpy()
    # the source writes y = [t_k, 2 t_k] at tick k, i.e. row r holds t_{r-1} (0 at row 0)
    src = np.maximum(np.arange(len(t)) - 1, 0) * H
    np.testing.assert_array_equal(df["src.y[1]"], src)
    for i, m in ((1, 1.0), (2, 2.0)):
        g1 = hop(m * src, K1, G1 * DEG, O1, delay)
        g2 = hop(g1, K2, G2 / DEG, O2, delay)
        np.testing.assert_allclose(df[f"g1.y[{i}]"], g1, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(df[f"g2.y[{i}]"], g2, rtol=1e-13, atol=1e-15)
    if delay:
        # the same, as the closed form in t: each hop reads its input at t - h
        g1 = np.where(t >= H, K1 * (G1 * DEG * np.maximum(t - 2 * H, 0) + O1), 0.0)
        np.testing.assert_allclose(df["g1.y[1]"], g1, rtol=1e-13)
        g2_late = K2 * (G2 / DEG * K1 * (G1 * DEG * (t - 3 * H) + O1) + O2)
        np.testing.assert_allclose(df["g2.y[1]"].to_numpy()[3:], g2_late[3:], rtol=1e-13)


def test_jacobi_and_gauss_seidel_differ_by_one_row_per_hop(blocks_file):
    jac = exocosim.simulate(block_chain(blocks_file, "jacobi")).signals
    gs = exocosim.simulate(block_chain(blocks_file, "gauss-seidel")).signals
    # the source has no inputs: identical; g1 is one row late, g2 two (once their inputs have
    # left the start values)
    np.testing.assert_array_equal(jac["src.y[2]"], gs["src.y[2]"])
    np.testing.assert_allclose(jac["g1.y[2]"].to_numpy()[3:], gs["g1.y[2]"].to_numpy()[2:-1],
                               rtol=1e-14)
    np.testing.assert_allclose(jac["g2.y[2]"].to_numpy()[5:], gs["g2.y[2]"].to_numpy()[3:-2],
                               rtol=1e-14)


def test_jacobi_fmus_and_blocks_mixed_through_gathered_inputs(test_fmus, blocks_file):
    # src FMU -> gain FMU with gain and offset (its inputs are gathered, not read in place)
    # -> RadGain block (the FMU's y has no unit: factor 1)
    k, g, o = 2.0, -0.5, 0.75
    df = exocosim.simulate(scenario(
        {"src": {"fmu": str(test_fmus["source"])},
         "g": {"fmu": str(test_fmus["gain"]), "parameters": {"k": k}},
         "b": {"block": f"{blocks_file}:RadGain", "parameters": {"k": K2}}},
        [{"from": "src.y", "to": "g.u", "gain": g, "offset": o},
         {"from": "src.y", "to": "b.u[1]"}, {"from": "g.y", "to": "b.u[2]", "offset": O2}],
        "jacobi", ["src.y", "g.y", "b.y"])).signals
    t = df.index.to_numpy()
    # the source FMU's y after its step at tick r - 1 is t_r: row r holds r h
    np.testing.assert_allclose(df["src.y"], t, rtol=1e-15, atol=1e-18)
    gy = hop(t, k, g, o, 1)
    np.testing.assert_allclose(df["g.y"], gy, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(df["b.y[1]"], hop(t, K2, 1.0, 0.0, 1), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(df["b.y[2]"], hop(gy, K2, 1.0, O2, 1), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("algorithm,delay", [("jacobi", 1), ("gauss-seidel", 0)])
def test_slow_block_under_jacobi_reads_the_previous_tick(blocks_file, algorithm, delay):
    # g1 every 4 ticks: stepped at k = 0, 4, 8, ... from row k - delay + 1 of the source,
    # then held
    df = exocosim.simulate(scenario(
        {"src": {"block": f"{blocks_file}:RadSource"},
         "g1": {"block": f"{blocks_file}:DegGain", "period": "4 ms", "parameters": {"k": K1}}},
        [{"from": "src.y", "to": "g1.u", "gain": G1, "offset": O1}],
        algorithm, ["g1.y"])).signals
    t = df.index.to_numpy()
    src = np.maximum(np.arange(len(t)) - 1, 0) * H
    rows = np.arange(1, len(t))
    tick = 4 * ((rows - 1) // 4)          # the step that row r holds
    expected = np.concatenate([[0.0], K1 * (G1 * DEG * src[tick + 1 - delay] + O1)])
    np.testing.assert_allclose(df["g1.y[1]"], expected, rtol=1e-13, atol=1e-15)


def test_jacobi_plan_lists_one_tick_per_connection(blocks_file):
    plan = plan_scenario(block_chain(blocks_file, "jacobi"))
    text = plan.describe()
    assert "algorithm = jacobi" in text
    for label in ("src.y[1] -> g1.u[1]", "g1.y[2] -> g2.u[2]"):
        assert plan.delays[label] == 1
        line = next(x for x in text.splitlines() if label in x)
        assert line.split()[-1] == "1"
