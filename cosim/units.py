"""Units: parsing quantities such as ``"2 Hz"`` and converting between declared port units.

SI inside, conversions only at the edges. A unit is known by its spelling in FMI
``modelDescription.xml`` style (``rad``, ``rad/s``, ``N.m``, ``deg``); each maps to a dimension
and a factor to its SI unit. Two units convert into each other when their dimensions are equal.
An empty unit, or ``"1"``, is dimensionless; a port with no declared unit is ``None`` and is not
checked.
"""

from __future__ import annotations

import math
import re

from .errors import UnitError

_DEG = math.pi / 180.0

# spelling -> (dimension, factor to SI). Aliases share an entry.
_UNITS: dict[str, tuple[str, float]] = {
    "1": ("1", 1.0), "": ("1", 1.0), "-": ("1", 1.0),
    "rad": ("angle", 1.0), "deg": ("angle", _DEG), "°": ("angle", _DEG),
    "rad/s": ("angle/time", 1.0), "deg/s": ("angle/time", _DEG),
    "rpm": ("angle/time", 2 * math.pi / 60.0),
    "rad/s2": ("angle/time2", 1.0), "rad/s^2": ("angle/time2", 1.0),
    "deg/s2": ("angle/time2", _DEG), "deg/s^2": ("angle/time2", _DEG),
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6), "min": ("time", 60.0),
    "Hz": ("frequency", 1.0), "kHz": ("frequency", 1e3), "1/s": ("frequency", 1.0),
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3),
    "m/s": ("velocity", 1.0), "mm/s": ("velocity", 1e-3),
    "m/s2": ("acceleration", 1.0), "m/s^2": ("acceleration", 1.0),
    "kg": ("mass", 1.0), "g": ("mass", 1e-3),
    "kg.m2": ("inertia", 1.0), "kg.m^2": ("inertia", 1.0), "kg*m^2": ("inertia", 1.0),
    "N": ("force", 1.0), "mN": ("force", 1e-3),
    "N.m": ("torque", 1.0), "Nm": ("torque", 1.0), "N*m": ("torque", 1.0),
    "N.mm": ("torque", 1e-3), "mN.m": ("torque", 1e-3),
    "N.m/rad": ("stiffness", 1.0), "N.m/deg": ("stiffness", 1 / _DEG),
    "N.m.s/rad": ("damping", 1.0), "N.m/(rad/s)": ("damping", 1.0),
    "N.m/(rad.s)": ("integral gain", 1.0), "rad.s": ("angle*time", 1.0),
    "V": ("voltage", 1.0), "A": ("current", 1.0), "W": ("power", 1.0), "J": ("energy", 1.0),
    "count": ("count", 1.0),
}

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S.*?)?\s*$")


def factor(src: str | None, dst: str | None, where: str = "") -> float:
    """Multiplier that turns a value in ``src`` into ``dst``.

    ``None`` on either side means "not declared" and converts with factor 1 (nothing to
    check). Raises :class:`UnitError` naming ``where`` when the dimensions differ or a unit is
    unknown.
    """
    if src is None or dst is None or src == dst:
        return 1.0
    at = f" ({where})" if where else ""
    for u in (src, dst):
        if u not in _UNITS:
            raise UnitError(f"unknown unit '{u}'{at}; known units: {', '.join(sorted(_UNITS))}")
    (dim_s, f_s), (dim_d, f_d) = _UNITS[src], _UNITS[dst]
    if dim_s != dim_d:
        raise UnitError(f"cannot convert '{src}' ({dim_s}) to '{dst}' ({dim_d}){at}; "
                        "connect ports of the same quantity, or give the connection an explicit "
                        "'gain' and set 'units: ignore' on it")
    return f_s / f_d


def parse_quantity(value: object, unit: str | None = None, where: str = "") -> object:
    """Turn ``"2 Hz"`` or ``"4 ms"`` into a float in ``unit`` (or SI when ``unit`` is None).

    Numbers, booleans and strings that are not quantities pass through unchanged.
    """
    if not isinstance(value, str):
        return value
    m = _QUANTITY.match(value)
    if m is None or m.group(2) is None:
        if m is not None:
            return float(m.group(1))
        return value
    number, spelled = float(m.group(1)), m.group(2)
    if spelled not in _UNITS:
        # not a quantity after all (e.g. a file name that starts with a digit)
        return value
    if unit is None:
        return number * _UNITS[spelled][1]
    return number * factor(spelled, unit, where)


def seconds(value: object, where: str = "") -> float:
    """A duration such as ``60``, ``"60 s"`` or ``"4 ms"`` in seconds."""
    out = parse_quantity(value, "s", where)
    if not isinstance(out, (int, float)) or isinstance(out, bool):
        at = f" ({where})" if where else ""
        raise UnitError(f"expected a duration such as '4 ms' or 0.004{at}, found {value!r}")
    return float(out)


def si(unit: str) -> tuple[str, float]:
    """The SI spelling of ``unit``'s quantity and the factor to it: ``deg`` -> ``("rad",
    pi/180)``, ``N.mm`` -> ``("N.m", 1e-3)``. Raises UnitError for an unknown unit."""
    if unit not in _UNITS:
        raise UnitError(f"unknown unit '{unit}'; known units: {', '.join(sorted(_UNITS))}")
    dim, f = _UNITS[unit]
    name = next(k for k, (d, g) in _UNITS.items() if d == dim and g == 1.0)
    return name, f
