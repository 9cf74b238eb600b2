"""Swapping a lab's plant into paper A's Fig. 3 scenario in a few lines (issue 12, part 2).

The lab's wrist (fmu_src/exo_test_lab_wrist.py) has our dynamics behind other names, degrees,
ulnar deviation positive and one generalized torque per axis. Mapped onto the wrist contract
it must check like ours and track like ours."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cosim.api import plan_scenario, simulate
from cosim.cli import main
from cosim.contract import check_plant
from cosim.metrics import evaluate

FIG3 = Path(__file__).resolve().parents[2] / "scenarios" / "paper_a" / "fig3_svr.yaml"
LAB_MAP = {"q": ["-ulnar_deg", "flexion_deg"], "qd": ["-ulnar_rate", "flexion_rate"],
           "tau_human": ["-torque_ulnar", "torque_fe"]}

#: the whole swap: an include and ten lines
SWAP = """include: {fig3}
name: fig3_svr_lab_plant
components:
  plant:
    fmu: {fmu}
    parameters: null                 # ours (torque limit, range of motion); the lab's has its own
    contract: wrist
    map: {{q: [-ulnar_deg, flexion_deg], qd: [-ulnar_rate, flexion_rate],
          tau_human: [-torque_ulnar, torque_fe]}}
remove_connections: [controller.tau -> plant.tau_exo]
add_connections: [controller.u2 -> plant.tau_human]
"""


def _moves(report) -> list[str]:
    return [re.search(r"moves (q\[\d\]) by ([-+.\de]+) rad", x).groups() for x in report.ok
            if "moves" in x]


def test_check_plant_maps_vectors_onto_scalars(lab_wrist, capsys):
    """Through the map the lab's wrist answers the probe as ours does (same dynamics: the same
    motion in rad, so the deg -> rad factor and the flipped ulnar sign are right); its only
    misfit is the missing actuator input."""
    from fmus import registry

    rep = check_plant(lab_wrist, "wrist", {**LAB_MAP, "tau_tremor": LAB_MAP["tau_human"],
                                           "tau_dist": LAB_MAP["tau_human"]})
    ours = check_plant(registry.builtin_path("wrist_plant"), "wrist")
    assert _moves(rep) == _moves(ours) and len(_moves(rep)) == 2
    assert sum("matches d/dt" in x for x in rep.ok) == 2
    assert [p.split(" (")[0] for p in rep.problems] == ["input 'tau_exo'"]
    args = ["check-plant", str(lab_wrist)] + [
        a for k, v in LAB_MAP.items() for a in ("--map", f"{k}={','.join(v)}")]
    assert main(args) == 1                          # tau_exo, tau_tremor and tau_dist missing
    out = capsys.readouterr().out
    assert "output 'q' = [-ulnar_deg, flexion_deg][2] rad (converted from deg" in out
    assert main(args + ["--map", "tau_humn=torque_fe"]) == 2
    assert "'tau_humn' is not a port of contract 'wrist'; did you mean tau_human?" in \
        capsys.readouterr().err


@pytest.mark.slow
def test_the_lab_plant_swapped_into_fig3_tracks_as_ours(lab_wrist, tmp_path):
    """fig3_svr.yaml with the lab's plant: an include and at most 10 lines; connections,
    records, metrics and figures that name the contract's ports run unchanged, and the
    tracking matches the built-in plant's (the exoskeleton's u2 = J_ue^T u_e enters as a
    generalized torque summed into tau_human instead of through the actuators)."""
    swap = tmp_path / "swap.yaml"
    swap.write_text(SWAP.format(fig3=FIG3, fmu=lab_wrist))
    assert len(swap.read_text().splitlines()) - 1 <= 10
    over = ["duration=8s"]                          # its metrics start at 5 s
    ours_plan, lab_plan = plan_scenario(FIG3, over), plan_scenario(swap, over)
    assert lab_plan.scenario.record == ours_plan.scenario.record
    ours, lab = simulate(ours_plan).signals, simulate(lab_plan).signals
    assert lab.attrs["units"]["plant.q[1]"] == "rad"
    for col in ("plant.q[1]", "plant.q[2]", "planner.r[1]", "planner.r[2]"):
        err = np.max(np.abs(lab[col] - ours[col]))
        assert err < 1e-4 * np.max(np.abs(ours[col])) + 2e-5, (col, err)
    metric = [m for m in ours_plan.scenario.metrics if m.name == "RMSE(q - r1)"]
    a, b = evaluate(ours, metric)["value"], evaluate(lab, metric)["value"]
    np.testing.assert_allclose(b, a, rtol=0.02)
    assert np.all(b < 1e-3)                         # it tracks r1 within a milliradian
