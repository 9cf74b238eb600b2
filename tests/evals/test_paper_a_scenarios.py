"""The paper A scenarios' limits come from the plant: the planner's range of r2 is the wrist
contract's range of motion (plant/contracts/wrist.yaml), and the controller's torque limit,
the plant FMU's and the report's clip_fraction limit are one number (issue 15)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from cosim.api import plan_scenario
from cosim.contract import get_contract

S = Path(__file__).resolve().parents[2] / "scenarios" / "paper_a"
FIGS = sorted(p.stem for p in S.glob("fig*.yaml") if p.stem != "fig3_common")


@pytest.mark.parametrize("name", FIGS)
def test_limits_are_the_plants(name):
    logging.getLogger("cosim").setLevel(logging.ERROR)
    plan = plan_scenario(S / f"{name}.yaml")
    rom = np.radians([[c.rom_min_deg, c.rom_max_deg] for c in get_contract("wrist").coordinates])
    planner = plan.components["planner"].block.params
    np.testing.assert_allclose(planner.r_min_rad, rom[:, 0], rtol=1e-15)
    np.testing.assert_allclose(planner.r_max_rad, rom[:, 1], rtol=1e-15)
    plant = plan.components["plant"].start_values
    set_rom = [[plant[f"rom_{j}_min_rad"], plant[f"rom_{j}_max_rad"]] for j in ("rud", "fe")]
    np.testing.assert_allclose(set_rom, rom, rtol=1e-15)   # the FMU gets the same range
    assert plant["torque_limit_nm"] == plan.components["controller"].block.params.tau_max_nm
    clip = [m for m in plan.scenario.metrics if m.kind == "clip_fraction"]
    assert clip and all(m.limit == plant["torque_limit_nm"] for m in clip)
    assert [m.a for m in clip] == ["controller.tau_cmd"]
