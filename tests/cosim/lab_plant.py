"""Build the test's "lab wrist" FMU (fmu_src/exo_test_lab_wrist.py) and write its units into
modelDescription.xml, which pythonfmu 0.7 cannot."""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

SRC = Path(__file__).parent / "fmu_src" / "exo_test_lab_wrist.py"

#: variable -> unit, and each unit's SI definition (FMI 2.0.4 section 2.2.2)
UNITS = {"ulnar_deg": "deg", "flexion_deg": "deg", "ulnar0_deg": "deg", "flexion0_deg": "deg",
         "ulnar_rate": "deg/s", "flexion_rate": "deg/s", "torque_ulnar": "N.m",
         "torque_fe": "N.m"}
_BASE = {"deg": ({"rad": "1"}, math.pi / 180), "deg/s": ({"rad": "1", "s": "-1"}, math.pi / 180),
         "N.m": ({"kg": "1", "m": "2", "s": "-2"}, 1.0)}


def with_units(xml: bytes) -> bytes:
    root = ET.fromstring(xml)
    defs = ET.Element("UnitDefinitions")
    for name, (exps, factor) in _BASE.items():
        ET.SubElement(ET.SubElement(defs, "Unit", name=name), "BaseUnit",
                      {**exps, "factor": repr(factor)})
    root.insert(list(root).index(root.find("CoSimulation")) + 1, defs)
    for sv in root.iter("ScalarVariable"):
        if sv.get("name") in UNITS:
            sv.find("Real").set("unit", UNITS[sv.get("name")])
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build(dest: Path) -> Path:
    from pythonfmu import FmuBuilder

    raw = Path(FmuBuilder.build_FMU(SRC, dest=dest / "raw"))
    out = dest / "lab_wrist.fmu"
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = with_units(data)
            zout.writestr(item, data)
    shutil.rmtree(dest / "raw")
    return out
