"""Typed signals: what each FMI type is, how it travels, and which connections are allowed.

Every signal travels through the master's one float64 signal vector; a float64 holds every
value of Float32, Int8..Int32, UInt8..UInt32, Boolean (0/1) and Enumeration exactly, and
Int64/UInt64 up to 2**53 (an FMU output beyond that stops the run with the variable named).
Signals keep their type at the edges: an FMU reads and writes each type with its own call,
and the recorded columns get the dtype of :data:`DTYPE`.

Connection rules (:func:`connection_problem`, also in the README):

* to a Real (Float64, Float32) input: any numeric output (Real, Integer, Enumeration,
  Boolean as 0/1); units are converted, gain and offset apply;
* to an Integer input: an Integer output whose type's range fits the input's (Int8 -> Int32,
  UInt16 -> Int32, not Int32 -> Int8), or a Boolean; no gain, offset or unit factor;
* to a Boolean input: a Boolean output only;
* to an Enumeration input: an Enumeration output of the same items;
* Real -> Integer, Boolean or Enumeration is refused (a rounding rule would be a guess);
  String, Binary and Clock variables are never connected or recorded (they can be set as
  parameters; Clock variables not at all).
"""

from __future__ import annotations

from typing import Any

from . import units

#: FMI type name -> kind
KIND = {"Real": "Real", "Float64": "Real", "Float32": "Real",
        "Integer": "Integer", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
        "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer",
        "UInt64": "Integer", "Enumeration": "Enumeration", "Boolean": "Boolean",
        "String": "String", "Binary": "Binary", "Clock": "Clock"}

#: kinds that are signals (connected, recorded, held in the signal vector)
SIGNAL_KINDS = ("Real", "Integer", "Enumeration", "Boolean")

#: FMI type name -> numpy dtype of the recorded column
DTYPE = {"Real": "float64", "Float64": "float64", "Float32": "float32", "Integer": "int32",
         "Int8": "int8", "UInt8": "uint8", "Int16": "int16", "UInt16": "uint16",
         "Int32": "int32", "UInt32": "uint32", "Int64": "int64", "UInt64": "uint64",
         "Enumeration": "int64", "Boolean": "bool", "Parameter": "float64"}

#: integer type -> (min, max)
RANGE = {"Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
         "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
         "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1), "Integer": (-2**31, 2**31 - 1)}

#: the largest integer magnitude a float64 signal carries exactly
EXACT_INT = 2**53


def parse_start(start: Any, type_: str) -> Any:
    """A start value of the model description (a string, or already parsed) as Python."""
    if start is None:
        return None
    kind = KIND.get(type_, type_)
    if kind == "Real":
        return float(start)
    if kind in ("Integer", "Enumeration"):
        return int(start)
    if kind == "Boolean":
        return start if isinstance(start, bool) else str(start).lower() in ("true", "1")
    return start


def dtype(var: Any) -> str:
    """The recorded dtype of a variable."""
    return DTYPE.get(var.type, "float64")


def connection_problem(src: Any, dst: Any, *, plain: bool) -> str | None:
    """Why ``src -> dst`` cannot be connected, or None. ``plain``: no gain, offset or unit
    factor on the connection."""
    sk, dk = src.kind, dst.kind
    for var, k in ((src, sk), (dst, dk)):
        if k not in SIGNAL_KINDS and k != "Parameter":
            return (f"'{var.name}' is {var.type}; {var.type} variables are not connected "
                    "(only Real, Integer, Enumeration and Boolean signals are)")
    if dk == "Real":
        return None
    if sk == "Real":
        return (f"a Real output ({src.type}) cannot drive the {dst.type} input '{dst.name}': "
                "rounding would be a guess; connect a Real input, or compute the integer in "
                "a block")
    if not plain:
        return (f"the {dst.type} input '{dst.name}' takes values as they are: no gain, offset "
                "or unit conversion on connections to non-Real inputs")
    if dk == "Boolean":
        return None if sk == "Boolean" else (
            f"a {src.type} output cannot drive the Boolean input '{dst.name}'; only Boolean")
    if dk == "Enumeration":
        if sk == "Enumeration" and src.items == dst.items:
            return None
        return (f"the Enumeration input '{dst.name}' takes an Enumeration output with the same "
                f"items ({', '.join(dst.items or {})}); found {src.type}")
    # dk == Integer
    if sk == "Boolean":
        return None
    if sk in ("Integer", "Enumeration"):
        lo, hi = _range(src)
        dlo, dhi = RANGE.get(dst.type, RANGE["Int64"])
        if dlo <= lo and hi <= dhi:
            return None
        return (f"the {src.type} output '{src.name}' (range {lo}..{hi}) does not fit the "
                f"{dst.type} input '{dst.name}' (range {dlo}..{dhi})")
    return f"'{src.name}' ({src.type}) cannot drive the {dst.type} input '{dst.name}'"


def _range(var: Any) -> tuple[int, int]:
    if var.kind == "Enumeration" and var.items:
        return min(var.items.values()), max(var.items.values())
    return RANGE.get(var.type, RANGE["Int64"])


def flatten(value: list) -> list:
    """A nested list (an FMI 3 matrix written row by row) as one row-major list."""
    out: list = []
    for v in value:
        out.extend(flatten(v) if isinstance(v, list) else [v])
    return out


def typed_value(var: Any, value: Any, where: str) -> Any:
    """Raise ValueError unless ``value`` fits ``var``'s type; returns the typed value."""
    kind = var.kind
    if kind == "Real":
        out = units.parse_quantity(value, var.unit, where=where)
        if isinstance(out, bool) or not isinstance(out, (int, float)):
            raise ValueError(f"expected a number{' in ' + var.unit if var.unit else ''}, "
                             f"found {value!r}")
        return float(out)
    if kind == "Enumeration" and isinstance(value, str):
        if value not in (var.items or {}):
            raise ValueError(f"no item {value!r} in the enumeration; items: "
                             f"{', '.join(var.items or {}) or 'none'}")
        return var.items[value]
    if kind in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not float(value).is_integer():
            raise ValueError(f"expected an integer ({var.type}), found {value!r}")
        lo, hi = RANGE.get(var.type, RANGE["Int64"])
        if not lo <= int(value) <= hi:
            raise ValueError(f"{int(value)} does not fit {var.type} ({lo}..{hi})")
        return int(value)
    if kind == "Boolean":
        if not isinstance(value, bool):
            raise ValueError(f"expected true or false, found {value!r}")
        return value
    if kind == "String":
        if not isinstance(value, (str, int, float)) or isinstance(value, bool):
            raise ValueError(f"expected a string, found {value!r}")
        return str(value)
    if kind == "Binary":
        text = str(value)
        try:
            bytes.fromhex(text[2:] if text.startswith("0x") else text)
        except ValueError:
            raise ValueError(f"a Binary value is written as hex digits (0x0a1b...), found "
                             f"{value!r}") from None
        return text
    if kind == "Clock":
        raise ValueError("a Clock cannot be set (clocks need FMI 3 event mode, which exocosim "
                         "does not use)")
    raise ValueError(f"type {var.type} cannot be set")
