"""The variables of a native plant FMU, as an :class:`~fmus.signal_spec.FMUSpec` built from the
plant package's own tables, so that the native FMU and the pythonfmu one cannot disagree about
ports, units or parameter names.

* inputs, outputs and the initial-state parameters: the package's fmu_table.py (INPUTS,
  OUTPUTS, STATE_PARAMETERS), read as data (:func:`fmus.plant_table.read_table`);
* parameters: the ``RUNTIME_PARAMETERS`` of the package's native.py, with the values of the
  build's PARAMS instance as start values (the defaults unless the build has parameters) and
  the units of its class (plant.<name>.params); a per-joint tuple field becomes a vector
  ``name[1]..name[k]``;
* solver settings: native.py's ``SETTINGS``; ranges: its ``LIMITS``.

The spec then generates both the C header (``<fmu>_vars.h``) and modelDescription.xml, as for
the signal FMUs (fmus/signal_xml.py).
"""

from __future__ import annotations

import dataclasses
from types import ModuleType
from typing import Any

from cosim.errors import BuildError
from fmus.plant_table import read_table
from fmus.signal_spec import FMUSpec, Var


def _size(size: Any, n: int, where: str) -> int | str | None:
    """A table size as a Var size: None, an int, or the build's channel count."""
    if size is None or isinstance(size, int):
        return size
    if isinstance(size, str):
        return "n"                     # the structural port size: n of this build (N_CH)
    raise BuildError(f"{where}: size {size!r} is neither None, an int nor a structural name")


def _limits(table: ModuleType, name: str) -> dict[str, Any]:
    lim = getattr(table, "LIMITS", {}).get(name)
    if lim is None:
        return {}
    lo, hi, strict = lim
    return {"min": lo, "max": hi, "above_min": strict}


def _parameter(table: ModuleType, params: Any, name: str) -> Var:
    where = f"{table.__name__}.RUNTIME_PARAMETERS"
    fields = {f.name for f in dataclasses.fields(params)}
    if name not in fields:
        raise BuildError(f"{where}: '{name}' is not a field of {type(params).__name__}; fields: "
                         f"{', '.join(sorted(fields))}")
    value = getattr(params, name)
    unit = type(params).unit_of(name)
    desc = f"{type(params).__name__}.{name} (the same parameter as in the pythonfmu plant)"
    if isinstance(value, tuple):
        return Var(name, "Real", "parameter", "fixed", desc + "; element j is joint Jj",
                   start=[float(x) for x in value], unit=unit, size=len(value),
                   **_limits(table, name))
    if isinstance(value, bool) or not isinstance(value, float):
        raise BuildError(f"{where}: '{name}' must be a float field, found {value!r}")
    return Var(name, "Real", "parameter", "fixed", desc, start=float(value), unit=unit,
               **_limits(table, name))


def native_spec(table: ModuleType, params: Any, n: int, note: str = "") -> FMUSpec:
    """The FMUSpec of the native FMU described by ``table`` (a plant package's native.py)
    for the build's PARAMS instance ``params`` and channel count ``n``; ``note`` ends the
    description (which build constants the build has, fmus/native_build.py)."""
    from pathlib import Path

    t = read_table(Path(table.__file__).parent)
    where = str(t["_path"])
    variables: list[Var] = []
    for key, causality in (("INPUTS", "input"), ("OUTPUTS", "output")):
        for name, size, unit, desc in t[key]:
            variables.append(Var(name, "Real", causality, "continuous", desc,
                                 start=0.0 if causality == "input" else None, unit=unit,
                                 size=_size(size, n, f"{where}: {key} {name}")))
    variables += [_parameter(table, params, name) for name in table.RUNTIME_PARAMETERS]
    for name, size, unit, desc, *start in t["STATE_PARAMETERS"]:
        variables.append(Var(name, "Real", "parameter", "fixed", desc,
                             start=float(start[0]) if start else 0.0, unit=unit,
                             size=_size(size, n, f"{where}: STATE_PARAMETERS {name}")))
    for name, type_, default, unit, desc in table.SETTINGS:
        variables.append(Var(name, type_, "parameter", "fixed", desc, start=default, unit=unit,
                             **_limits(table, name)))
    names = [v.name for v in variables]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise BuildError(f"{table.__name__}: variable name(s) {', '.join(dup)} declared twice")
    return FMUSpec(name=table.FMU_NAME, c_file=table.C_MODEL,
                   description=f"{table.DESCRIPTION} {note}".strip(),
                   variables=tuple(variables), variable_step=True, default_step_s=1e-3,
                   default_stop_s=10.0)
