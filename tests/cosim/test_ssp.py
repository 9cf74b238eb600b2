"""SSP export and import (cosim/ssp_export.py, cosim/ssp_import.py): the archive is valid SSP
1.0 and readable by another tool's reader, importing it gives the same signals bit for bit,
what SSP cannot hold is refused with every offender named, and a broken SSP is reported with
file and line."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from cosim.api import plan_scenario, simulate
from cosim.cli import main
from cosim.errors import ScenarioError
from cosim.metrics import evaluate
from cosim.ssp_export import SSD_NAME, SSPError, export_ssp

ROOT = Path(__file__).resolve().parents[2]
SIGNALS = ROOT / "scenarios" / "examples" / "signal_fmus.yaml"


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EXOCOSIM_CACHE", str(tmp_path / "cache"))


@pytest.fixture
def ssp(tmp_path) -> Path:
    out = tmp_path / "signals.ssp"
    export_ssp(plan_scenario(SIGNALS), out)
    return out


def _rewrite(ssp: Path, out: Path, edit) -> Path:  # noqa: ANN001 - str -> str
    with zipfile.ZipFile(ssp) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == SSD_NAME:
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return out


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_export_then_import_gives_identical_signals(tmp_path, algorithm):
    over = [f"master.algorithm={algorithm}"]
    out = tmp_path / "s.ssp"
    rep = export_ssp(plan_scenario(SIGNALS, over), out)
    assert rep.components == ["human", "sensor", "tremor", "sensor2"]
    assert rep.fmus == ["resources/human.fmu", "resources/sensor_filter.fmu",
                        "resources/tremor.fmu"]                   # one file per FMU
    ours, back = simulate(SIGNALS, over).signals, simulate(out).signals
    assert list(back.columns) == list(ours.columns)
    np.testing.assert_array_equal(back.to_numpy(), ours.to_numpy())
    assert back.attrs["units"] == ours.attrs["units"]
    plan = plan_scenario(out)
    assert plan.algorithm == algorithm and plan.scenario.name == "signal_fmus"
    assert evaluate(back, plan.scenario.metrics).equals(
        evaluate(ours, plan_scenario(SIGNALS).scenario.metrics))


def test_the_ssd_is_valid_ssp_and_other_readers_read_it(ssp):
    """Valid against the SSP 1.0 schema (fmpy's XSDs); fmpy's own SSD reader finds the
    components, connectors, connections and the parameter set. (fmpy 0.3 looks for the linear
    transformation as ssd:LinearTransformation, where the schema puts ssc:LinearTransformation,
    as libcosim reads it; it is checked here on the XML.)"""
    from fmpy.ssp.ssd import read_ssd

    doc = read_ssd(str(ssp), validate=True)
    comps = {c.name: c for c in doc.system.elements}
    assert list(comps) == ["human", "sensor", "tremor", "sensor2"]
    assert {c.name: c.kind for c in comps["sensor"].connectors} == {
        "u[1]": "input", "u[2]": "input", "y[1]": "output", "y[2]": "output",
        "dy[1]": "output", "dy[2]": "output"}
    assert len(doc.system.connections) == 8
    values = {p.name: p.value for p in comps["sensor"].parameterBindings[0].parameterValues[0]
              .parameters}
    assert float(values["cutoff_hz"]) == 5.0 and int(values["noise"]) == 1
    assert float(values["step_s"]) == 0.001          # what the plan gives the FMU
    with zipfile.ZipFile(ssp) as z:
        root = etree.fromstring(z.read(SSD_NAME))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    scaled = {(c.get("startConnector"), c.get("endElement")):
              (c.get("suppressUnitConversion"), c.find("ssc:LinearTransformation", ns).attrib)
              for c in root.iterfind(".//ssd:Connection", ns)
              if c.find("ssc:LinearTransformation", ns) is not None}
    assert scaled == {("tau[1]", "human"): ("true", {"factor": "0.5", "offset": "0.0"}),
                      ("tau[2]", "human"): ("true", {"factor": "0.5", "offset": "0.0"}),
                      ("tau[1]", "sensor2"): ("true", {"factor": "2.0", "offset": "0.0"}),
                      ("tau[2]", "sensor2"): ("true", {"factor": "2.0", "offset": "0.0"})}
    units = {u.get("name"): dict(u.find("ssc:BaseUnit", ns).attrib)
             for u in root.iterfind("ssd:Units/ssc:Unit", ns)}
    assert units["rad/s"] == {"rad": "1", "s": "-1"}
    assert units["N.m"] == {"kg": "1", "m": "2", "s": "-2"}


def test_cli_run_and_include_of_an_ssp(ssp, tmp_path, capsys):
    assert main(["export-ssp", str(SIGNALS), str(tmp_path / "cli.ssp")]) == 0
    assert "4 FMU components (human, sensor, tremor, sensor2), 8 connections" in \
        capsys.readouterr().out
    assert main(["run", str(ssp), "--out", str(tmp_path / "runs"), "--no-progress"]) == 0
    assert "results:" in capsys.readouterr().out
    shorter = tmp_path / "shorter.yaml"
    shorter.write_text(f"include: {ssp}\nname: from_ssp\nduration: 0.5 s\n")
    part, whole = simulate(shorter).signals, simulate(SIGNALS).signals
    assert part.index[-1] == 0.5
    np.testing.assert_array_equal(part.to_numpy(), whole.loc[:0.5].to_numpy())


def test_blocks_maps_and_sums_are_refused(tmp_path, test_fmus, capsys):
    fig3 = ROOT / "scenarios" / "paper_a" / "fig3_svr.yaml"
    with pytest.raises(SSPError) as err:
        export_ssp(plan_scenario(fig3), tmp_path / "x.ssp")
    text = str(err.value)
    for name, cls in (("planner", "planners.svr.SVRPlanner"),
                      ("controller", "controllers.adaptive.ModelBasedPD"),
                      ("human_u1", "controllers.adaptive.ModelBasedPD")):
        assert f"'{name}' is a block ({cls}), not an FMU" in text
    assert "'plant'" not in text and "'human'" not in text        # those are FMUs
    assert not (tmp_path / "x.ssp").exists()
    assert main(["export-ssp", str(fig3), str(tmp_path / "x.ssp")]) == 2
    assert "Pack blocks as FMUs" in capsys.readouterr().err
    src, gain = str(test_fmus["source"]), str(test_fmus["gain"])
    mapped = {"name": "m", "duration": 0.01, "components": {
        "s": {"fmu": src}, "g": {"fmu": gain, "map": {"x": "u"}},
        "h": {"fmu": gain}},
        "connections": ["s.y -> g.x", "s.y -> h.u", {"from": "s.ramp", "to": "h.u",
                                                    "sum": True}]}
    with pytest.raises(SSPError, match=r"'g' is seen through a map: .*; 'h' has inputs "
                                       r"that sum several sources"):
        export_ssp(plan_scenario(mapped), tmp_path / "m.ssp")


@pytest.mark.parametrize("edit, expected", [
    (lambda s: s.replace('name="u[1]" kind="input"', 'name="u[9]" kind="input"', 1),
     r"\[components.sensor.connectors.u\[9\]\]: connector 'u\[9\]' is not a variable of the "
     r"FMU sensor_filter.fmu"),
    (lambda s: s.replace('name="y[1]" kind="output"', 'name="y[1]" kind="input"', 1),
     r"connector 'y\[1\]' is kind 'input', the FMU's variable has causality 'output'"),
    (lambda s: s.replace('<ssc:Real unit="rad"/>', '<ssc:Real unit="deg"/>', 1),
     r"connector 'q\[1\]' declares unit 'deg', the FMU's variable is in 'rad'"),
    (lambda s: s.replace('endConnector="u[1]"', 'endConnector="v[1]"', 1),
     r"\[connections.0\]: component 'sensor' has no variable 'v\[1\]'"),
    (lambda s: s.replace('name="cutoff_hz"', 'name="cutof_hz"', 1),
     r"\[components.sensor.parameters.cutof_hz\]: component 'sensor' has no variable "
     r"'cutof_hz'; did you mean cutoff_hz"),
    (lambda s: re.sub(r'stopTime="[^"]*"', "", s),
     r"\[duration\]: the SSP gives no ssd:DefaultExperiment stopTime"),
    (lambda s: s.replace("<ssd:Elements>", '<ssd:Elements><ssd:System name="inner"/>', 1),
     r"'inner' is an ssd:System; exocosim reads flat systems"),
    (lambda s: s.replace("<ssd:Connectors>", "<ssd:Bogus/><ssd:Connectors>", 1),
     r"not valid SSP 1.0: Element '\{http://ssp-standard.org/SSP1/SystemStructureDescription"
     r"\}Bogus'"),
])
def test_a_broken_ssp_is_reported_with_file_and_line(ssp, tmp_path, edit, expected):
    bad = _rewrite(ssp, tmp_path / "bad.ssp", edit)
    with pytest.raises(ScenarioError, match=re.escape(f"{bad}[{SSD_NAME}]:") + r"\d+"):
        plan_scenario(bad)
    with pytest.raises(ScenarioError, match=expected):
        plan_scenario(bad)


def test_not_an_ssp(tmp_path):
    fake = tmp_path / "fake.ssp"
    fake.write_text("hello")
    with pytest.raises(ScenarioError, match="not an SSP archive"):
        plan_scenario(fake)
    empty = tmp_path / "empty.ssp"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "no ssd")
    with pytest.raises(ScenarioError, match=f"no {SSD_NAME} in the archive"):
        plan_scenario(empty)
