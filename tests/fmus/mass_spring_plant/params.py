"""Parameters of the mass-spring-damper (SI units in the names)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

_UNITS = {"mass_kg": "kg", "stiffness_n_per_m": "N/m", "damping_ns_per_m": "N.s/m",
          "force_limit_n": "N", "n_masses": None}


@dataclass(frozen=True)
class MassSpringParams:
    mass_kg: float = 0.5
    stiffness_n_per_m: float = 20.0
    damping_ns_per_m: float = 0.3
    force_limit_n: float = 10.0
    #: structural: the number of independent mass-spring-dampers (port size)
    n_masses: int = 1

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "n_masses":
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    raise ValueError(f"MassSpringParams.n_masses: must be an int >= 1, found {v!r}")
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"MassSpringParams.{f.name}: expected a finite number, "
                                 f"found {v!r}")
            object.__setattr__(self, f.name, float(v))
        if not self.mass_kg > 0:
            raise ValueError(f"MassSpringParams.mass_kg: must be > 0 kg, found {self.mass_kg}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "MassSpringParams"
                     ) -> MassSpringParams:
        unknown = sorted(set(values) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"{where}: unknown parameter(s) {', '.join(unknown)}")
        return cls(**dict(values))

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @staticmethod
    def unit_of(name: str) -> str | None:
        return _UNITS[name]
