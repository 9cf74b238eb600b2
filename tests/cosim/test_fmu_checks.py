"""Checks from the model description at validate time, before anything runs: FMI 1.0,
Scheduled Execution only, no binary for this platform (the platforms it has named), each a
located error of `exocosim validate` with exit code 2."""

from __future__ import annotations

import re
import zipfile

import fmpy
import pytest

from cosim.cli import main
from cosim.errors import FMUFileError
from cosim.fmu_info import FMUInfo


def rewrite(src, dest, xml=None, rename=None):
    """A copy of the FMU ``src`` with its modelDescription.xml edited by ``xml`` and its
    members renamed by ``rename`` (old prefix -> new prefix)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            name = item.filename
            if name == "modelDescription.xml" and xml is not None:
                data = xml(data.decode()).encode()
            for old, new in (rename or {}).items():
                name = name.replace(old, new)
            zout.writestr(name, data)
    return dest


def validate(tmp_path, fmu, capsys):
    scn = tmp_path / "s.yaml"
    scn.write_text(f"name: s\nduration: 1 s\ncomponents:\n  lab:\n    fmu: {fmu}\n")
    code = main(["validate", str(scn)])
    return code, capsys.readouterr().err


def test_fmi1_is_refused_clearly(tmp_path, capsys):
    fmu = tmp_path / "old.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", '<?xml version="1.0"?><fmiModelDescription '
                    'fmiVersion="1.0" modelName="old" modelIdentifier="old" guid="{x}" '
                    'numberOfContinuousStates="0" numberOfEventIndicators="0">'
                    "<ModelVariables/></fmiModelDescription>")
    code, err = validate(tmp_path, fmu, capsys)
    assert code == 2
    assert re.search(r"s\.yaml:5 \[components\.lab\.fmu\]: .*old\.fmu: an FMI 1\.0 FMU; "
                     r"exocosim runs FMI 2\.0 and 3\.0", err), err


def test_scheduled_execution_only_is_not_called_model_exchange(c_fmu, tmp_path, capsys):
    def se_only(xml):
        xml = re.sub(r"<CoSimulation [^>]*/>", '<ScheduledExecution modelIdentifier="stopper"/>',
                     xml)
        return re.sub(r"<ModelExchange [^>]*/>", "", xml)

    fmu = rewrite(c_fmu("stopper", "3.0"), tmp_path / "se.fmu", xml=se_only)
    code, err = validate(tmp_path, fmu, capsys)
    assert code == 2
    assert "has Scheduled Execution only" in err and "model exchange only" not in err
    assert "[components.lab.fmu]" in err


def test_missing_platform_binary_names_the_platforms_it_has(c_fmu, tmp_path, capsys):
    plat = fmpy.platform_tuple
    fmu = rewrite(c_fmu("bouncer", "3.0"), tmp_path / "win.fmu",
                  rename={f"binaries/{plat}/bouncer.so": "binaries/x86_64-windows/bouncer.dll"})
    code, err = validate(tmp_path, fmu, capsys)
    assert code == 2
    assert f"no binary for this platform ({plat}): binaries/{plat}/bouncer.so is missing" in err
    assert "the FMU has binaries for: x86_64-windows" in err
    assert "It ships C sources" in err
    # inspect still describes it, and says it cannot run here
    assert main(["inspect", str(fmu)]) == 0
    assert "cannot run here" in capsys.readouterr().out


def test_a_zip_without_model_description(tmp_path):
    fmu = tmp_path / "empty.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("readme.txt", "nothing")
    with pytest.raises(FMUFileError, match="not an FMU"):
        FMUInfo.read(fmu)


def test_all_problems_of_a_scenario_at_once(c_fmu, tmp_path, capsys):
    plat = fmpy.platform_tuple
    win = rewrite(c_fmu("bouncer", "3.0"), tmp_path / "win.fmu",
                  rename={f"binaries/{plat}/": "binaries/x86_64-windows/"})
    scn = tmp_path / "s.yaml"
    scn.write_text(f"name: s\nduration: 1 s\ncomponents:\n  a:\n    fmu: {win}\n"
                   f"  b:\n    fmu: {c_fmu('types', '3.0')}\n    parameters:\n"
                   "      p_i8: 1000\n      p_enum: Medium\n")
    assert main(["validate", str(scn)]) == 2
    err = capsys.readouterr().err
    assert "3 problems" in err
    assert "[components.a.fmu]" in err and "[components.b.parameters.p_i8]" in err
    assert "[components.b.parameters.p_enum]" in err


def test_an_fmu_failing_at_initialization_exits_1_not_2(c_fmu, tmp_path, capsys):
    """A valid scenario whose FMU fails while starting (its initial UInt64 output is beyond
    what a float64 signal carries): a component failure (exit 1), not a bad scenario (2)."""
    scn = tmp_path / "s.yaml"
    scn.write_text(f"name: s\nduration: 10 ms\ncomponents:\n  t:\n    fmu: {c_fmu('types', '3.0')}"
                   "\n    parameters: {u_uint64: 1152921504606846976}\n")
    assert main(["run", str(scn), "--out", str(tmp_path / "out"), "--no-progress"]) == 1
    assert "component 't': fmi3GetUInt64 returned Error at t = 0 s" in capsys.readouterr().err
