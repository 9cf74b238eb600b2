"""Runs an FMI 2.0 co-simulation FMU in fmus/c/fmi2_drive.c, a plain-C importer with no Python
in the process: the proof that a C FMU needs nothing of Python, and its cost per step without
Python's call overhead."""

from __future__ import annotations

import subprocess
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.errors import BuildError
from fmus.signal_build import C_DIR, INCLUDE_DIR, find_compiler


@dataclass
class DriveResult:
    """The printed output rows (t, outputs...) and the CPU time per step of the loop."""

    rows: np.ndarray
    cpu_us_per_step: float


def compile_drive(folder: Path | str) -> Path:
    """fmi2_drive compiled into ``folder``."""
    exe = Path(folder) / "fmi2_drive"
    cmd = [*find_compiler(), "-std=c99", "-O2", f"-I{INCLUDE_DIR}", "-o", str(exe),
           str(C_DIR / "fmi2_drive.c"), "-ldl"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"compiling fmi2_drive failed:\n{res.stderr.strip()}")
    return exe


def drive(exe: Path, fmu: Path | str, inputs: Sequence[str], outputs: Sequence[str],
          h: float, steps: int, rows: np.ndarray | None = None,
          parameters: Mapping[str, float] | None = None, every: int = 0) -> DriveResult:
    """Unzip ``fmu`` next to it, run ``steps`` steps of ``h`` in fmi2_drive with the input
    ``rows`` (steps x len(inputs); the last row repeats), Real ``parameters`` by name, and
    return what it printed (every ``every`` steps, or the last step only)."""
    from fmpy import read_model_description

    fmu = Path(fmu)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = fmu.parent / f"{fmu.stem}-drive"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    lib = next((folder / "binaries").glob(f"*/{md.coSimulation.modelIdentifier}.so"))
    ins = ",".join(str(vr[n]) for n in inputs) or "-"
    outs = ",".join(str(vr[n]) for n in outputs) or "-"
    params = [f"{vr[k]}={float(v)!r}" for k, v in (parameters or {}).items()]
    text = "" if rows is None else "\n".join(" ".join(repr(float(x)) for x in r) for r in rows)
    res = subprocess.run([str(exe), str(lib), md.guid, repr(float(h)), str(steps), ins, outs,
                          str(every), *params], input=text, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"fmi2_drive failed on {fmu.name}:\n{res.stderr.strip()}")
    lines = res.stdout.strip().splitlines()
    cpu = float(lines[-1].split()[1])
    data = np.array([[float(x) for x in line.split()] for line in lines[:-1]])
    return DriveResult(data, cpu)
