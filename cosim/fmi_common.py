"""What the two FMI call tables (:mod:`cosim.fmi2`, :mod:`cosim.fmi3`) share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TypeCall:
    """The setter and getter of one FMI type and the C type of its values."""

    set: str
    get: str
    ctype: Any
