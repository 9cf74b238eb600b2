"""Builds the FMUs that fail on purpose (``fmu_src/faulty.c``) for the fault tests: a C FMI 2.0
co-simulation FMU compiled here, plus broken copies (a corrupt binary, binaries only for
another platform)."""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid
import zipfile
from pathlib import Path

SRC = Path(__file__).parent / "fmu_src" / "faulty.c"
INCLUDE = Path(__file__).resolve().parents[2] / "fmus" / "c" / "include"

#: the mode parameter of faulty.c
MODES = {"none": 0, "error": 1, "nan": 2, "segfault": 3, "hang": 4, "abort": 5, "exit": 6,
         "inf": 7, "discard": 8, "spin": 9}

_VARS = [  # name, vr, type, causality, variability, initial, start
    ("u", 0, "Real", "input", "continuous", None, "0"),
    ("y", 1, "Real", "output", "continuous", "exact", "0"),
    ("at_s", 2, "Real", "parameter", "tunable", "exact", "1e300"),
    ("mode", 3, "Integer", "parameter", "tunable", "exact", "0"),
    ("spin_s", 4, "Real", "parameter", "tunable", "exact", "0"),
    ("count", 5, "Real", "output", "discrete", "exact", "0"),
]


def _xml(guid: str) -> str:
    rows = []
    for name, vr, typ, caus, var, init, start in _VARS:
        attr = f' initial="{init}"' if init else ""
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" '
                    f'causality="{caus}" variability="{var}"{attr}>\n'
                    f'      <{typ} start="{start}"/>\n    </ScalarVariable>')
    outputs = "".join(f'      <Unknown index="{i + 1}"/>\n' for i, v in enumerate(_VARS)
                      if v[3] == "output")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="faulty" guid="{guid}"
    generationTool="exocosim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="faulty" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outputs}    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def build(dest: Path) -> dict[str, Path]:
    """``{"faulty": ..., "corrupt": ..., "foreign": ...}``: the working FMU, one whose binary is
    not a shared library, one with a binary for win64 only."""
    import fmpy

    dest.mkdir(parents=True, exist_ok=True)
    work = dest / "faulty_build"
    lib = work / "binaries" / fmpy.platform / "faulty.so"
    lib.parent.mkdir(parents=True, exist_ok=True)
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    subprocess.run([cc, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O1", "-fPIC", "-shared",
                    f"-I{INCLUDE}", str(SRC), "-o", str(lib), "-lm"], check=True)
    xml = _xml("{" + str(uuid.uuid4()) + "}")
    out = {}
    for kind in ("faulty", "corrupt", "foreign"):
        path = dest / f"{kind}.fmu"
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("modelDescription.xml", xml)
            if kind == "faulty":
                z.write(lib, f"binaries/{fmpy.platform}/faulty.so")
            elif kind == "corrupt":
                z.writestr(f"binaries/{fmpy.platform}/faulty.so", b"\x7fELF not really" * 64)
            else:
                z.writestr("binaries/win64/faulty.dll", b"MZ" + b"\0" * 64)
        out[kind] = path
    return out
