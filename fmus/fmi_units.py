"""SI base-unit exponents of a unit written in modelDescription.xml style (``N.m.s/rad``,
``kg.m2``, ``m/s2``, ``N.m/(rad.s)``), for FMI 2.0 ``UnitDefinitions`` (FMI 2.0.4, 2.2.2:
``BaseUnit`` exponents of kg, m, s, A, K, mol, cd and rad).

Plant FMUs declare SI units only (SI inside); a prefixed or non-SI unit (``mm``, ``deg``)
is an error here, not a silent factor.
"""

from __future__ import annotations

import re

from cosim.errors import BuildError

#: SI base units and the derived units with special names, as base-unit exponents
_NAMED: dict[str, dict[str, int]] = {
    "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "K": {"K": 1},
    "mol": {"mol": 1}, "cd": {"cd": 1}, "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3}, "Pa": {"kg": 1, "m": -1, "s": -2}, "Hz": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
}
_FACTOR = re.compile(r"^([A-Za-z]+)\^?(-?\d+)?$")


def _side(text: str, sign: int, unit: str, out: dict[str, int]) -> None:
    text = text.strip()
    if text.startswith("(") and text.endswith(")"):
        text = text[1:-1]
    if text in ("", "1"):
        return
    for factor in re.split(r"[.*]", text):
        m = _FACTOR.match(factor.strip())
        if m is None or m.group(1) not in _NAMED:
            raise BuildError(f"unit '{unit}': '{factor}' is not an SI unit this build knows "
                             f"({', '.join(_NAMED)}, with exponents such as m2 or s-1)")
        power = sign * int(m.group(2) or 1)
        for base, exp in _NAMED[m.group(1)].items():
            out[base] = out.get(base, 0) + power * exp


def base_units(unit: str) -> dict[str, int]:
    """Exponents of the SI base units in ``unit`` (zeros dropped); ``"1"`` or ``""`` is {}."""
    num, slash, den = unit.partition("/")
    if "/" in den:
        raise BuildError(f"unit '{unit}': at most one '/' (write N.m/(rad.s), not N.m/rad/s)")
    out: dict[str, int] = {}
    _side(num, 1, unit, out)
    if slash:
        _side(den, -1, unit, out)
    return {k: v for k, v in out.items() if v != 0}
