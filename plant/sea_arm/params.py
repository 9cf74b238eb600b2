"""Every parameter of the SEA cable-driven arm of paper B, SI units in the names.

Paper B (seed 003_015bb0d14928e11e.txt, Sec. II and V) gives the joint list (passive J0, active
J1-J5), Table II (cable friction of J1, J2, J4) and nothing else of the arm. Every other value
is the reading of ../shared/PAPER_B.md Sec. 3 (marked ``assumed`` where it is a design value of
this stand-in arm, with the source where it comes from a table).

The parameters are flat scalars so that they map one to one onto FMU parameters; per-joint
values carry the joint in the prefix (``j4_sea_stiffness_nm_per_rad``). Which joints are active
(``active_joints``) is structural: it decides the size of the ports and of the reduced model.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

try:  # inside the FMU this package runs without the exocosim package
    from cosim.errors import ExocosimError
except ImportError:  # pragma: no cover - exercised only inside the FMU
    class ExocosimError(Exception):  # type: ignore[no-redef]
        """Stand-in root error when the package runs inside the FMU without exocosim."""

_DEG = math.pi / 180.0

#: the actuated joints of the arm, in chain order (J0 is the passive shoulder girdle)
ACTIVE_CANDIDATES = (1, 2, 3, 4, 5)
JOINT_NAMES = {0: "shoulder girdle elevation (passive)", 1: "shoulder abduction",
               2: "shoulder flexion", 3: "humeral rotation", 4: "elbow flexion",
               5: "forearm pronation"}


class SeaArmParameterError(ExocosimError, ValueError):
    """A SEA arm parameter is out of range, unknown, or inconsistent."""


class SeaArmSolverError(ExocosimError, RuntimeError):
    """The Exudyn solver failed to advance the SEA arm."""


# de Leva (1996, J Biomech 29:1223), male, body mass 73 kg (PAPER_B.md Sec. 3)
_UPPER_ARM_LEN = 0.2817
_FOREARM_LEN = 0.2689
_HAND_LEN = 0.0862


def _per_joint(values: Mapping[int, float], default: float = 0.0) -> tuple[float, ...]:
    """A per-joint field: one value for each of J1..J5 (index j - 1)."""
    return tuple(float(values.get(j, default)) for j in ACTIVE_CANDIDATES)


#: per-joint fields: a 5-tuple, element j - 1 for joint Jj (FMU parameters name[1]..name[5])
PER_JOINT_FIELDS = ("sea_stiffness_nm_per_rad", "sea_damping_nms_per_rad", "rotor_inertia_kgm2",
                    "torque_limit_nm", "friction_coulomb_nm", "friction_viscous_nms_per_rad",
                    "friction_quadratic_nms2_per_rad2", "stop_lower_rad", "stop_upper_rad")


@dataclass(frozen=True)
class SeaArmParams:
    """The arm: human segments, exoskeleton links, SEAs, friction, stops and gravity.

    Frames (PAPER_B.md Sec. 3): S at the glenohumeral centre, x anterior, y lateral (right arm),
    z up, gravity along -z. At q = 0 the arm hangs down with the elbow straight. J1 turns about
    S x (q1 > 0 lifts the arm laterally), J2 about the -y axis carried by J1 (q2 > 0 lifts it
    forward), J3 about the upper arm's long axis, J4 about the upper arm's -y axis at the elbow
    (q4 > 0 flexes), J5 about the forearm's long axis.
    """

    # -- structure ---------------------------------------------------------------------------
    #: actuated joints, a subset of 1..5 in chain order; the others are locked at 0.
    #: Paper B's experiments use J1, J2, J4 (n = 3). Structural: sizes the ports.
    active_joints: tuple[int, ...] = (1, 2, 4)
    #: J0 (passive girdle elevation) locked. Default locked: Eq. (1) of paper B, and so the
    #: reduced model the controllers use, has only the n actuated coordinates; an unlocked J0
    #: is unmodelled dynamics for them (a robustness study), not the paper's setting.
    j0_locked: bool = True
    # -- human segments (de Leva 1996, male 73 kg; PAPER_B.md Sec. 3) -----------------------
    upper_arm_length_m: float = _UPPER_ARM_LEN
    upper_arm_mass_kg: float = 1.978                   # 2.71 % of 73 kg
    upper_arm_com_m: float = 0.5772 * _UPPER_ARM_LEN   # from the shoulder
    #: principal moments about the CoM: sagittal (about x), transverse (about y), longitudinal
    upper_arm_inertia_sag_kgm2: float = 1.978 * (0.285 * _UPPER_ARM_LEN) ** 2
    upper_arm_inertia_trans_kgm2: float = 1.978 * (0.269 * _UPPER_ARM_LEN) ** 2
    upper_arm_inertia_long_kgm2: float = 1.978 * (0.158 * _UPPER_ARM_LEN) ** 2
    #: forearm and hand as one body with the wrist fixed (1.183 + 0.445 kg)
    forearm_mass_kg: float = 1.628
    forearm_com_m: float = 0.1815                      # from the elbow
    forearm_inertia_sag_kgm2: float = 0.0226
    forearm_inertia_trans_kgm2: float = 0.0217
    forearm_inertia_long_kgm2: float = 0.0018
    # -- exoskeleton links (assumed: motors on the base, so the moving links are light; slender
    #    rods along the limb, inertia m L^2 / 12 about the transverse axes) ----------------------
    exo_j1_link_mass_kg: float = 0.8
    exo_j1_link_com_m: float = 0.08
    exo_upper_arm_link_mass_kg: float = 1.5
    exo_upper_arm_link_com_m: float = 0.14
    exo_forearm_link_mass_kg: float = 0.8
    exo_forearm_link_com_m: float = 0.12
    #: the girdle link moved by J0 (shoulder bracket), a point mass at the glenohumeral centre
    exo_girdle_mass_kg: float = 0.5
    # -- passive J0 (assumed): spring preloaded to balance gravity at 0, damper, range +-10 deg
    j0_pivot_medial_m: float = 0.15
    j0_stiffness_nm_per_rad: float = 100.0
    j0_damping_nms_per_rad: float = 5.0
    j0_stop_rad: float = 10.0 * _DEG
    # -- joints J1..J5, element j - 1 for joint Jj ---------------------------------------
    #: SEA (assumed, PAPER_B.md Sec. 3): K = 1000 N.m/rad (rehabilitation SEAs span ~100-2000),
    #: spring damping 0.5 N.m.s/rad, rotor B = AK80 rotor 6.07e-5 kg.m2 x 64^2 = 0.249 kg.m2
    #: (cable ratio 1), |u| <= 48 N.m (AK80-64 rated torque, PAPER_B.md: "not verified")
    sea_stiffness_nm_per_rad: tuple[float, ...] = _per_joint({}, 1000.0)
    sea_damping_nms_per_rad: tuple[float, ...] = _per_joint({}, 0.5)
    rotor_inertia_kgm2: tuple[float, ...] = _per_joint({}, 0.25)
    torque_limit_nm: tuple[float, ...] = _per_joint({}, 48.0)
    #: cable friction, Table II under the odd reading of PAPER_B.md Sec. 1 (14), always opposing
    #: motion: tau_f = -(a sgn(qd) + b qd + c qd |qd|). J3 and J5 are not in Table II: none.
    friction_coulomb_nm: tuple[float, ...] = _per_joint({1: 4.014, 2: 2.251, 4: 6.136})
    friction_viscous_nms_per_rad: tuple[float, ...] = _per_joint({1: -1.012, 2: 0.848,
                                                                  4: -18.632})
    friction_quadratic_nms2_per_rad2: tuple[float, ...] = _per_joint({1: 0.311, 2: -1.118,
                                                                      4: 16.428})
    #: mechanical stops a few degrees beyond the anatomical range (AAOS; assumed)
    stop_lower_rad: tuple[float, ...] = _per_joint({1: -15 * _DEG, 2: -35 * _DEG, 3: -65 * _DEG,
                                                    4: -5 * _DEG, 5: -85 * _DEG})
    stop_upper_rad: tuple[float, ...] = _per_joint({1: 125 * _DEG, 2: 155 * _DEG, 3: 65 * _DEG,
                                                    4: 145 * _DEG, 5: 85 * _DEG})
    # -- shared ------------------------------------------------------------------------------
    #: velocity scale of the regularized sign, sgn(v) ~ tanh(v / v_s) (PAPER_B.md Sec. 3)
    friction_sign_velocity_rad_s: float = 0.005
    #: soft stops beyond the mechanical limits: linear spring-damper (Exudyn's limit-stop law)
    stop_stiffness_nm_per_rad: float = 2000.0
    stop_damping_nms_per_rad: float = 20.0
    gravity_mps2: float = 9.81

    def __post_init__(self) -> None:
        act = self.active_joints
        if isinstance(act, (int, np.integer)) and not isinstance(act, bool):
            act = str(int(act)) if act else ""  # 124: the digits are the joints (FMU)
        if isinstance(act, str):
            text = act.replace(" ", "")
            act = tuple(int(c) for c in (text.split(",") if "," in text else text) if c)
        try:
            act = tuple(int(j) for j in act)
        except (TypeError, ValueError):
            raise SeaArmParameterError(
                f"SeaArmParams.active_joints: expected joint numbers from 1..5, found "
                f"{self.active_joints!r}") from None
        if not act:
            raise SeaArmParameterError("SeaArmParams.active_joints: empty; at least one of "
                                       "the joints 1..5 must be active")
        bad = [j for j in act if j not in ACTIVE_CANDIDATES]
        if bad or list(act) != sorted(set(act)):
            raise SeaArmParameterError(
                f"SeaArmParams.active_joints: {list(act)} is not an increasing list of distinct "
                f"joints from 1..5 (unknown: {bad or 'none'})")
        object.__setattr__(self, "active_joints", act)
        if not isinstance(self.j0_locked, (bool, int)) or self.j0_locked not in (0, 1):
            raise SeaArmParameterError(
                f"SeaArmParams.j0_locked: must be True or False, found {self.j0_locked!r}")
        object.__setattr__(self, "j0_locked", bool(self.j0_locked))
        for f in dataclasses.fields(self):
            if f.name in ("active_joints", "j0_locked"):
                continue
            v = getattr(self, f.name)
            if f.name in PER_JOINT_FIELDS:
                vals = tuple(self._number(f"{f.name}[{i + 1}]", x) for i, x in
                             enumerate(_sequence(f.name, v)))
                object.__setattr__(self, f.name, vals)
            else:
                object.__setattr__(self, f.name, self._number(f.name, v))
        self._check_ranges()

    @staticmethod
    def _number(name: str, v: Any) -> float:
        base = name.split("[", 1)[0]
        if isinstance(v, bool) or isinstance(v, str):
            raise SeaArmParameterError(
                f"SeaArmParams.{name}: expected a number in {unit_of(base)}, found {v!r}")
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise SeaArmParameterError(
                f"SeaArmParams.{name}: expected a number in {unit_of(base)}, found {v!r}") from None
        if not math.isfinite(v):
            raise SeaArmParameterError(f"SeaArmParams.{name}: must be finite, found {v}")
        return v

    def _check_ranges(self) -> None:
        def need(name: str, value: float, ok: bool, what: str) -> None:
            if not ok:
                unit = unit_of(name.split("[", 1)[0])
                raise SeaArmParameterError(
                    f"SeaArmParams.{name}: must be {what} {unit}, found {value}")

        for j in ACTIVE_CANDIDATES:
            for name, strict in (("sea_stiffness_nm_per_rad", True), ("rotor_inertia_kgm2", True),
                                 ("torque_limit_nm", True), ("sea_damping_nms_per_rad", False)):
                v = self.joint(j, name)
                need(f"{name}[{j}]", v, v > 0.0 if strict else v >= 0.0,
                     "> 0" if strict else ">= 0")
            lo, hi = self.joint(j, "stop_lower_rad"), self.joint(j, "stop_upper_rad")
            if not (lo <= 0.0 <= hi and lo < hi):
                raise SeaArmParameterError(
                    f"SeaArmParams.stop_lower_rad[{j}] = {lo} rad and stop_upper_rad[{j}] = "
                    f"{hi} rad: the range must be non-empty and contain the rest pose q = 0")
        for f in dataclasses.fields(self):
            n = f.name
            if n in PER_JOINT_FIELDS or n in ("active_joints", "j0_locked"):
                continue
            v = getattr(self, n)
            if n.endswith("_length_m") or n == "friction_sign_velocity_rad_s":
                need(n, v, v > 0.0, "> 0")
            elif not n.startswith("friction"):
                need(n, v, v >= 0.0, ">= 0")
        for body in ("upper_arm", "forearm"):
            i = sorted(getattr(self, f"{body}_inertia_{a}_kgm2") for a in ("sag", "trans", "long"))
            if i[0] + i[1] < i[2] * (1 - 1e-12):
                raise SeaArmParameterError(
                    f"SeaArmParams.{body}_inertia_*_kgm2: principal moments {i} violate the "
                    "triangle inequality; no rigid body has them")

    # -- access ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of actuated joints (the size of every port)."""
        return len(self.active_joints)

    def joint(self, j: int, name: str) -> float:
        """Per-joint field ``name`` of joint Jj, e.g. ``joint(4, "sea_stiffness_nm_per_rad")``."""
        return getattr(self, name)[j - 1]

    def per_active(self, name: str) -> list[float]:
        """The per-joint field ``name`` of every active joint, in port order."""
        return [self.joint(j, name) for j in self.active_joints]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "SeaArmParams") -> SeaArmParams:
        """Build from a mapping (YAML, FMU parameters); unknown names are errors. Per-joint
        fields come whole (``friction_coulomb_nm: [..5 values..]``) or per joint
        (``friction_coulomb_nm[4]: 6.1``, as :meth:`as_dict` writes them)."""
        known = {f.name for f in dataclasses.fields(cls)}
        fields: dict[str, Any] = {}
        per: dict[str, list[Any]] = {}
        unknown = []
        for key, v in values.items():
            base, bracket, idx = key.partition("[")
            if bracket and base in PER_JOINT_FIELDS and idx[:-1].isdigit() \
                    and idx.endswith("]") and 1 <= int(idx[:-1]) <= len(ACTIVE_CANDIDATES):
                per.setdefault(base, list(getattr(cls, base)))[int(idx[:-1]) - 1] = v
            elif key in known:
                fields[key] = v
            else:
                unknown.append(key)
        if unknown:
            import difflib

            names = sorted(known | {f"{b}[{j}]" for b in PER_JOINT_FIELDS
                                    for j in ACTIVE_CANDIDATES})
            hints = [f"{u} (did you mean {', '.join(c)}?)" if (c := difflib.get_close_matches(
                u, names, 2)) else u for u in sorted(unknown)]
            raise SeaArmParameterError(f"{where}: unknown parameter(s) {', '.join(hints)}")
        for base, vals in per.items():
            if base in fields:
                raise SeaArmParameterError(f"{where}: {base} is given whole and per joint")
            fields[base] = tuple(vals)
        return cls(**fields)

    def replace(self, **changes: Any) -> SeaArmParams:
        return self.from_mapping({**self.as_dict(), **changes})

    def as_dict(self) -> dict[str, Any]:
        """Every field as a flat scalar, as FMU parameters are: ``active_joints`` as the
        integer of its digits (124 = J1, J2, J4), per-joint fields as ``name[j]`` (j = 1..5)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "active_joints":
                out[f.name] = int("".join(map(str, v)))
            elif f.name in PER_JOINT_FIELDS:
                out.update({f"{f.name}[{j}]": x for j, x in zip(ACTIVE_CANDIDATES, v)})
            else:
                out[f.name] = v
        return out

    @staticmethod
    def unit_of(name: str) -> str | None:
        """Unit of a field (``name`` or ``name[j]``); None when dimensionless."""
        unit = unit_of(name.split("[", 1)[0])
        return None if unit == "1" else unit


#: unit of a parameter from its name's suffix (FMI modelDescription spelling, cosim.units)
_SUFFIX_UNITS = (("_nms2_per_rad2", "N.m.s2/rad2"), ("_nms_per_rad", "N.m.s/rad"),
                 ("_nm_per_rad", "N.m/rad"), ("_kgm2", "kg.m2"), ("_mps2", "m/s2"),
                 ("_rad_s", "rad/s"), ("_nm", "N.m"), ("_kg", "kg"), ("_rad", "rad"),
                 ("_m", "m"), ("_s", "s"))


def unit_of(name: str) -> str:
    """Unit of a SeaArmParams field from its name ('1' when it has none)."""
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return "1"


def _sequence(name: str, v: Any) -> tuple:
    try:
        vals = tuple(v)
    except TypeError:
        raise SeaArmParameterError(
            f"SeaArmParams.{name}: expected 5 values (joints J1..J5), found {v!r}") from None
    if len(vals) != len(ACTIVE_CANDIDATES):
        raise SeaArmParameterError(
            f"SeaArmParams.{name}: expected 5 values (joints J1..J5), found {len(vals)}")
    return vals
