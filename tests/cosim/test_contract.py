"""The plant contracts (plant/contracts/*.yaml), the doc generated from them, and the check
that says plainly what does not fit."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cosim import contract_docs
from cosim.cli import main
from cosim.contract import CONTRACT_DIR, check_plant, contracts, get_contract, load_contract
from cosim.errors import ScenarioError
from fmus import python_plant


def test_non_contract_plant_is_listed(test_fmus, capsys):
    rep = check_plant(test_fmus["oscillator"], "wrist")
    assert not rep.passed
    missing = [p for p in rep.problems if "is missing" in p]
    assert len(missing) == 6  # tau_exo, tau_human, tau_tremor, tau_dist, q, qd
    rep = check_plant(test_fmus["oscillator"], "wrist", {"q": "x", "qd": "v", "tau_human": "f"})
    assert any("'x' has 1 elements, the contract needs 2" in p for p in rep.problems)
    assert main(["check-plant", str(test_fmus["oscillator"])]) == 1
    assert "does NOT fit" in capsys.readouterr().out


def test_our_wrist_plant_fits_its_contract():
    from fmus import registry

    rep = check_plant(registry.builtin_path("wrist_plant"), "wrist")
    assert rep.passed, rep.render()
    assert sum("positive, as the contract says" in x for x in rep.ok) == 2


def test_our_arm_plant_fits_its_contract():
    """The built-in SEA arm (plant/sea_arm, packed by fmus/python_plant.py) fits `arm`."""
    from fmus import registry

    rep = check_plant(registry.builtin_path("sea_arm_plant"), "arm")
    assert rep.passed, rep.render()
    assert sum("positive, as the contract says" in x for x in rep.ok) == 3


# -- the contracts as data ----------------------------------------------------------------
def test_the_arm_contract_is_paper_bs_plant():
    """The arm contract as issue 8 states it: n = 3 active joints (J1, J2, J4), the ports,
    their units and causality, the ranges of motion and the probe on tau_e."""
    c = get_contract("arm")
    assert c.sizes == {"n": 3}
    expected = {"u": ("input", "N.m"), "tau_e": ("input", "N.m"), "tau_dist": ("input", "N.m"),
                "q": ("output", "rad"), "qd": ("output", "rad/s"), "theta": ("output", "rad"),
                "thetad": ("output", "rad/s"), "tau_o": ("output", "N.m")}
    assert {p.name: (p.causality, p.unit) for p in c.ports} == expected
    assert all(p.size == "n" and p.required for p in c.ports)
    assert [(q.name, q.rom_min_deg, q.rom_max_deg) for q in c.coordinates] == [
        ("J1", -10.0, 120.0), ("J2", -30.0, 150.0), ("J4", 0.0, 140.0)]
    assert all(q.rom_source.startswith("A ") for q in c.coordinates)
    assert (c.probe.input, c.probe.position, c.probe.velocity) == ("tau_e", "q", "qd")
    assert c.builtin == "sea_arm_plant"


def test_the_wrist_contract_matches_the_wrist_plants_table():
    """The wrist contract's ports are the built-in wrist FMU's (plant/wrist/fmu_table.py)."""
    table = python_plant.read_table(Path(python_plant.PLANT_ROOT, "wrist"))
    ports = {name: (size, unit) for name, size, unit, _ in (*table["INPUTS"],
                                                            *table["OUTPUTS"])}
    c = get_contract("wrist")
    assert {p.name: (p.size, p.unit) for p in c.ports} == ports
    assert table["FMU_NAME"] == c.builtin
    assert [s.name for s in c.state_parameters] == [s[0] for s in table["STATE_PARAMETERS"]]


def test_a_bad_contract_file_names_the_file_and_the_field(tmp_path):
    text = (CONTRACT_DIR / "arm.yaml").read_text()
    bad = tmp_path / "arm.yaml"
    bad.write_text(text.replace("causality: input", "causality: inlet", 1))
    with pytest.raises(ScenarioError, match=r"arm.yaml: ports.0.causality: Input should be "
                                            r"'input' or 'output'"):
        load_contract(bad)
    bad.write_text(text.replace("probe:\n  input: tau_e", "probe:\n  input: tau_h"))
    with pytest.raises(ScenarioError, match=r"probe.input: 'tau_h' is not a port"):
        load_contract(bad)
    bad.write_text(text.replace("rom_max_deg: 140.0", "rom_max_deg: -5.0"))
    with pytest.raises(ScenarioError, match=r"q\[3\]: rom_min_deg \(0.0\) must be < "
                                            r"rom_max_deg \(-5.0\)"):
        load_contract(bad)
    bad.write_text(text + "colour: blue\n")
    with pytest.raises(ScenarioError, match=r"colour: Extra inputs are not permitted"):
        load_contract(bad)


def test_the_doc_is_generated_from_the_data():
    text = contract_docs.DOC.read_text()
    assert contract_docs.update(text) == text, "run python -m cosim.contract_docs"
    assert contract_docs.main(["--check"]) == 0
    # the check sees a change of the data: a unit changed in the arm contract
    known = dict(contracts())
    arm = known["arm"]
    ports = tuple(p.model_copy(update={"unit": "N.mm"}) if p.name == "tau_o" else p
                  for p in arm.ports)
    known["arm"] = arm.model_copy(update={"ports": ports})
    changed = contract_docs.update(text, known)
    assert changed != text and "| `tau_o` | output | n (default 3) | N.mm |" in changed
    for c in contracts().values():                  # every port and range is on the page
        assert all(f"| `{p.name}` |" in text for p in c.ports)
        assert all(f"{q.rom_min_deg:g} to {q.rom_max_deg:g}" in text for q in c.coordinates)


@pytest.fixture(scope="module")
def mass_springs(tmp_path_factory) -> dict[int, Path]:
    """The builder's test plant (tests/fmus/mass_spring_plant) made rotary (its table's units
    changed to rad and N.m, the equations are the same) with 1 and 3 inertias."""
    folder = tmp_path_factory.mktemp("arm_like")
    package = folder / "rotary_spring_plant"
    shutil.copytree(Path(__file__).parents[1] / "fmus" / "mass_spring_plant", package,
                    ignore=shutil.ignore_patterns("__pycache__"))
    table = (package / "fmu_table.py").read_text()
    for old, new in (('"N", "applied', '"N.m", "applied'), ('"m", "pos', '"rad", "pos'),
                     ('"m/s", "vel', '"rad/s", "vel'), ('"N", "spring', '"N.m", "spring'),
                     ('"m", "initial', '"rad", "initial'), ('"m/s", "initial',
                                                            '"rad/s", "initial')):
        assert old in table
        table = table.replace(old, new)
    (package / "fmu_table.py").write_text(table)
    out = {}
    for n in (1, 3):
        out[n] = folder / f"rotary{n}.fmu"
        python_plant.build(package, out[n], n_masses=n)
    return out


ARM_MAP = {"u": "f", "tau_e": "f", "tau_dist": "f", "q": "x", "qd": "v", "theta": "x",
           "thetad": "v", "tau_o": "f_spring", "q0": "x0", "qd0": "v0"}


def test_check_plant_with_the_arm_contract(mass_springs, capsys):
    """Three independent inertias mapped onto the arm's ports fit the contract: sizes, units,
    the sign of the probe on tau_e and the velocity; one mass fits only with --size n=1."""
    rep = check_plant(mass_springs[3], "arm", ARM_MAP)
    assert rep.passed, rep.render()
    assert sum("positive, as the contract says" in x for x in rep.ok) == 3
    assert sum("matches d/dt" in x for x in rep.ok) == 3
    rep = check_plant(mass_springs[1], "arm", ARM_MAP)
    assert "'x' has 1 elements, the contract needs 3" in rep.problems
    assert check_plant(mass_springs[1], "arm", ARM_MAP, sizes={"n": 1}).passed
    args = ["check-plant", str(mass_springs[1]), "--contract", "arm", "--size", "n=1"]
    args += [a for k, v in ARM_MAP.items() for a in ("--map", f"{k}={v}")]
    notes = check_plant(mass_springs[1], "arm", ARM_MAP, sizes={"n": 1}).notes
    assert notes == ["u, tau_e, tau_dist all drive 'f': they add",
                     "the probe's start q0[2], q0[3] is not in the FMU (map the contract's "
                     "state parameters): those elements start at its defaults"]
    assert main(args) == 0
    assert "contract 'arm': fits" in capsys.readouterr().out
    assert main(["check-plant", str(mass_springs[3]), "--contract", "leg"]) == 2
    assert "no contract 'leg'; contracts: arm, wrist" in capsys.readouterr().err
