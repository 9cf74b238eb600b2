"""Every physical and design parameter of the wrist plant (:class:`WristParams`), SI units in
the names, and the unit of each (:func:`unit_of`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import geometry
from .errors import WristParameterError

_DEG = math.pi / 180.0

#: de Leva (1996, J Biomech 29:1223), male hand: length from the wrist joint centre to the 3rd
#: metacarpale 86.2 mm, CoM at 79.0 % of it, radii of gyration 62.8 % (sagittal axis, i.e. RUD),
#: 51.3 % (transverse axis, i.e. FE), 40.1 % (longitudinal).
_HAND_LEN = 0.0862


def _gyration(m: float, pct: float) -> float:
    return m * (pct * _HAND_LEN) ** 2


@dataclass(frozen=True)
class WristParams:
    """Every physical and design parameter of the wrist plant, SI units in the names.

    Defaults and their sources (``assumed`` marks design values of this stand-in linkage):
    """

    # -- hand (de Leva 1996, male; 0.61 % of a 75 kg body mass) ----------------------------
    hand_mass_kg: float = 0.46
    #: CoM distance from the RUD axis along the hand's long axis: 0.79 * 86.2 mm (de Leva 1996)
    hand_com_m: float = 0.79 * _HAND_LEN
    #: principal moments about the hand CoM in hand axes x (long), y (FE axis), z (RUD axis);
    #: about the wrist they are 3.1e-3 (FE) and 3.5e-3 (RUD) kg.m2, within the 1-3.5e-3 of the issue
    hand_inertia_xx_kgm2: float = _gyration(0.46, 0.401)
    hand_inertia_yy_kgm2: float = _gyration(0.46, 0.513)
    hand_inertia_zz_kgm2: float = _gyration(0.46, 0.628)
    #: RUD axis distal of the FE axis; 0 = intersecting axes (set a few mm to study the offset)
    axis_offset_m: float = 0.0
    # -- gravity in forearm axes: forearm horizontal, palm down (gravity flexes the wrist) ------
    gravity_x_mps2: float = 0.0
    gravity_y_mps2: float = 0.0
    gravity_z_mps2: float = -9.81
    # -- passive wrist (Formica et al. 2012 J Neurophysiol; Charles & Hogan 2011 J Biomech):
    #    about 1 N.m/rad in FE, about twice that in RUD, weak coupling, damping ~0.03 N.m.s/rad
    stiffness_rud_nm_per_rad: float = 2.0
    stiffness_fe_nm_per_rad: float = 1.0
    stiffness_coupling_nm_per_rad: float = 0.1  # assumed (small off-diagonal term)
    damping_rud_nms_per_rad: float = 0.03
    damping_fe_nms_per_rad: float = 0.03
    damping_coupling_nms_per_rad: float = 0.0
    # -- range of motion (AAOS normal values: flexion 80, extension 70, radial 20, ulnar 30 deg)
    rom_rud_min_rad: float = -30.0 * _DEG   # ulnar deviation
    rom_rud_max_rad: float = 20.0 * _DEG    # radial deviation
    rom_fe_min_rad: float = -70.0 * _DEG    # extension
    rom_fe_max_rad: float = 80.0 * _DEG     # flexion
    #: soft stops beyond the range (assumed): 20 N.m/rad holds 2 N.m within about 6 degrees
    stop_stiffness_nm_per_rad: float = 20.0
    stop_damping_nms_per_rad: float = 0.2
    # -- exoskeleton linkage (assumed design, chosen for a transmission angle >= 37 degrees over
    #    the whole range of motion plus 10 degrees, see check_linkage) -----------------------
    crank_pivot_lateral_m: float = 0.045    # motors at +-45 mm beside the wrist centre
    crank_length_m: float = 0.045
    crank_neutral_angle_rad: float = -0.70  # crank direction at q = 0, from dorsal toward distal
    hand_attach_distal_m: float = 0.045     # coupler ball joints on the hand cuff (hand frame)
    hand_attach_lateral_m: float = 0.050
    hand_attach_dorsal_m: float = 0.040
    # -- exoskeleton masses ("tens of grams", assumed) --------------------------------------
    crank_mass_kg: float = 0.020            # aluminium crank, slender rod
    rotor_inertia_kgm2: float = 5.0e-6      # motor and gear reflected to the crank axis
    coupler_mass_kg: float = 0.012          # lumped half at each ball joint
    hand_cuff_mass_kg: float = 0.040        # point mass on the dorsum
    hand_cuff_x_m: float = 0.040
    hand_cuff_z_m: float = 0.025
    # -- actuators: TAWE gives "light-power augmentation" (assumed 1 N.m per motor) ----------
    torque_limit_nm: float = 1.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise WristParameterError(
                    f"WristParams.{f.name}: expected a number in {unit_of(f.name)}, "
                    f"found {v!r} ({type(v).__name__})")
            v = float(v)
            if not math.isfinite(v):
                raise WristParameterError(f"WristParams.{f.name}: must be finite, found {v}")
            object.__setattr__(self, f.name, v)
        self._check_ranges()
        geometry.check_linkage(self)
        geometry.crank_link_inertia(self)

    def _check_ranges(self) -> None:
        positive = ("hand_mass_kg", "hand_inertia_xx_kgm2", "hand_inertia_yy_kgm2",
                    "hand_inertia_zz_kgm2", "crank_pivot_lateral_m", "crank_length_m",
                    "hand_attach_distal_m", "torque_limit_nm")
        nonneg = ("crank_mass_kg", "rotor_inertia_kgm2", "coupler_mass_kg", "hand_cuff_mass_kg",
                  "stop_stiffness_nm_per_rad", "stop_damping_nms_per_rad")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise WristParameterError(
                    f"WristParams.{name}: must be > 0 {unit_of(name)}, found {getattr(self, name)}")
        for name in nonneg:
            if not getattr(self, name) >= 0.0:
                raise WristParameterError(
                    f"WristParams.{name}: must be >= 0 {unit_of(name)}, "
                    f"found {getattr(self, name)}")
        i = sorted((self.hand_inertia_xx_kgm2, self.hand_inertia_yy_kgm2,
                    self.hand_inertia_zz_kgm2))
        if i[0] + i[1] < i[2] * (1 - 1e-12):
            raise WristParameterError(
                "WristParams.hand_inertia_*_kgm2: principal moments violate the triangle "
                f"inequality (found {i}); no rigid body has them")
        for kind, unit in (("stiffness", "nm_per_rad"), ("damping", "nms_per_rad")):
            a = getattr(self, f"{kind}_rud_{unit}")
            b = getattr(self, f"{kind}_fe_{unit}")
            c = getattr(self, f"{kind}_coupling_{unit}")
            if a < 0 or b < 0 or a * b - c * c < -1e-15:
                raise WristParameterError(
                    f"WristParams.{kind}: the matrix [[{a}, {c}], [{c}, {b}]] (RUD, FE) must be "
                    "positive semi-definite (diagonal >= 0 and rud*fe >= coupling^2)")
        for axis in ("rud", "fe"):
            lo, hi = getattr(self, f"rom_{axis}_min_rad"), getattr(self, f"rom_{axis}_max_rad")
            if not lo < hi:
                raise WristParameterError(
                    f"WristParams.rom_{axis}_min_rad ({lo}) must be < rom_{axis}_max_rad ({hi})")

    # -- convenience -------------------------------------------------------------------------
    @staticmethod
    def unit_of(name: str) -> str:
        """Unit of a field (:func:`unit_of`); the FMU builder reads it."""
        return unit_of(name)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "WristParams") -> WristParams:
        """Build from a mapping (YAML, FMU parameters); unknown names are errors."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise WristParameterError(
                f"{where}: unknown parameter(s) {', '.join(unknown)}; known: "
                f"{', '.join(sorted(known))}")
        return cls(**dict(values))

    def replace(self, **changes: Any) -> WristParams:
        return self.from_mapping({**self.as_dict(), **changes})

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @property
    def gravity(self) -> np.ndarray:
        return np.array([self.gravity_x_mps2, self.gravity_y_mps2, self.gravity_z_mps2])

    @property
    def stiffness(self) -> np.ndarray:
        """K in q = (RUD, FE) order, N.m/rad."""
        c = self.stiffness_coupling_nm_per_rad
        return np.array([[self.stiffness_rud_nm_per_rad, c], [c, self.stiffness_fe_nm_per_rad]])

    @property
    def damping(self) -> np.ndarray:
        """D in q = (RUD, FE) order, N.m.s/rad."""
        c = self.damping_coupling_nms_per_rad
        return np.array([[self.damping_rud_nms_per_rad, c], [c, self.damping_fe_nms_per_rad]])

    @property
    def rom_lower(self) -> np.ndarray:
        return np.array([self.rom_rud_min_rad, self.rom_fe_min_rad])

    @property
    def rom_upper(self) -> np.ndarray:
        return np.array([self.rom_rud_max_rad, self.rom_fe_max_rad])



#: unit of a parameter from its name's suffix (FMI modelDescription spelling, cosim.units)
_SUFFIX_UNITS = (("_nms_per_rad", "N.m.s/rad"), ("_nm_per_rad", "N.m/rad"), ("_kgm2", "kg.m2"),
                 ("_mps2", "m/s2"), ("_nm", "N.m"), ("_kg", "kg"), ("_rad", "rad"), ("_m", "m"),
                 ("_s", "s"))


def unit_of(name: str) -> str:
    """Unit of a WristParams field, from the suffix of its name (``hand_mass_kg`` -> ``kg``)."""
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    raise KeyError(f"no unit suffix in parameter name '{name}'")

