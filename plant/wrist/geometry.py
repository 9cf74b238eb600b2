"""Geometry of the wrist mechanism in closed form (its definition): frames, the loop closure
that gives the actuator angles, the linkage check, and the links' inertial properties.

Frames and the mechanism are described in the package docstring (:mod:`plant.wrist`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import WristParameterError

if TYPE_CHECKING:
    from .params import WristParams

_DEG = math.pi / 180.0


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


#: side of crank i: +1 radial (crank 1), -1 ulnar (crank 2)
SIDES = (1.0, -1.0)


def crank_pivot(p: WristParams, i: int) -> np.ndarray:
    """Pivot A_i of crank i in forearm axes (on the FE axis)."""
    return np.array([0.0, SIDES[i] * p.crank_pivot_lateral_m, 0.0])


def crank_tip_local(p: WristParams) -> np.ndarray:
    """Crank tip b in crank axes (theta = 0): length r in the x-z plane at the neutral angle."""
    a = p.crank_neutral_angle_rad
    return p.crank_length_m * np.array([math.sin(a), 0.0, math.cos(a)])


def hand_attach_local(p: WristParams, i: int) -> np.ndarray:
    """Ball joint C_i of coupler i on the hand cuff, in hand axes."""
    return np.array([p.hand_attach_distal_m, SIDES[i] * p.hand_attach_lateral_m,
                     p.hand_attach_dorsal_m])


def hand_pose(p: WristParams, q: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R_H and origin o_H of the hand frame for q = (RUD, FE)."""
    ry = rot_y(q[1])
    return ry @ rot_z(q[0]), ry @ np.array([p.axis_offset_m, 0.0, 0.0])


def coupler_length(p: WristParams, i: int) -> float:
    """L_i, fixed so that theta_i = 0 at q = 0."""
    c0 = np.array([p.axis_offset_m, 0.0, 0.0]) + hand_attach_local(p, i)
    return float(np.linalg.norm(c0 - crank_pivot(p, i) - crank_tip_local(p)))


def _closure_terms(p: WristParams, q: Sequence[float], i: int) -> tuple[float, float, float]:
    """beta, k / rho and rho for loop i: the crank angle phi = theta + theta0 solves
    rho cos(phi - beta) = k with e = C_i - A_i, k = (|e|^2 + r^2 - L^2) / (2 r)."""
    rh, oh = hand_pose(p, q)
    e = oh + rh @ hand_attach_local(p, i) - crank_pivot(p, i)
    r, big_l = p.crank_length_m, coupler_length(p, i)
    rho = math.hypot(e[0], e[2])
    k = (float(e @ e) + r * r - big_l * big_l) / (2.0 * r)
    return math.atan2(e[0], e[2]), k / rho, rho


def _branch(p: WristParams, i: int) -> float:
    """Assembly mode of loop i: the sign of acos that gives theta = 0 at q = 0."""
    beta, c, _ = _closure_terms(p, (0.0, 0.0), i)
    return 1.0 if p.crank_neutral_angle_rad - beta >= 0.0 else -1.0


def crank_angles(p: WristParams, q: Sequence[float]) -> np.ndarray:
    """Actuator angles theta (2,) that close both loops at q = (RUD, FE), in closed form."""
    out = np.empty(2)
    for i in range(2):
        beta, c, _ = _closure_terms(p, q, i)
        if abs(c) > 1.0:
            raise WristParameterError(
                f"loop {i + 1} cannot close at q = ({q[0]:.4g}, {q[1]:.4g}) rad: the hand "
                f"attachment is out of the crank's reach (|cos| = {abs(c):.4g} > 1)")
        out[i] = beta + _branch(p, i) * math.acos(c) - p.crank_neutral_angle_rad
    return out



LINKAGE_MARGIN_RAD = 10.0 * _DEG
#: smallest accepted transmission quality 1 - |cos| (0.02 is about 11 degrees from alignment)
LINKAGE_MIN_QUALITY = 0.02


def check_linkage(p: WristParams) -> float:
    """Worst transmission quality 1 - |cos| over the RUD range plus margin; raises if the loops
    do not close there. FE does not matter: the linkage turns rigidly with FE."""
    worst, at = 1.0, 0.0
    lo, hi = p.rom_rud_min_rad - LINKAGE_MARGIN_RAD, p.rom_rud_max_rad + LINKAGE_MARGIN_RAD
    for rud in np.linspace(lo, hi, 61):
        for i in range(2):
            quality = 1.0 - abs(_closure_terms(p, (rud, 0.0), i)[1])
            if quality < worst:
                worst, at = quality, rud
    if worst < LINKAGE_MIN_QUALITY:
        raise WristParameterError(
            f"WristParams: the exoskeleton linkage is singular or cannot close at RUD = "
            f"{at:.3f} rad (within the RUD range of motion plus {LINKAGE_MARGIN_RAD:.3f} rad): "
            f"transmission quality 1-|cos| = {worst:.3g} < {LINKAGE_MIN_QUALITY}. Change "
            "crank_length_m, crank_neutral_angle_rad, crank_pivot_lateral_m or hand_attach_*")
    return worst



@dataclass(frozen=True)
class LinkInertia:
    """Mass, CoM (link axes) and inertia tensor about the CoM (link axes) of one link."""

    mass: float
    com: np.ndarray
    inertia_com: np.ndarray

    def about_origin(self) -> np.ndarray:
        """Inertia tensor about the link origin (parallel-axis theorem)."""
        c = self.com
        return self.inertia_com + self.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


def _combine(parts: Sequence[tuple[float, np.ndarray, np.ndarray]]) -> LinkInertia:
    """Sum of (mass, position, inertia about own CoM) parts, as one rigid link."""
    m = sum(pm for pm, _, _ in parts)
    com = sum(pm * r for pm, r, _ in parts) / m
    inertia = np.zeros((3, 3))
    for pm, r, i_own in parts:
        d = r - com
        inertia += i_own + pm * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return LinkInertia(float(m), com, inertia)


def hand_link_inertia(p: WristParams) -> LinkInertia:
    """The RUD link: hand (de Leva), hand cuff (point mass), half of each coupler at C_i."""
    zero = np.zeros((3, 3))
    parts = [(p.hand_mass_kg, np.array([p.hand_com_m, 0.0, 0.0]),
              np.diag([p.hand_inertia_xx_kgm2, p.hand_inertia_yy_kgm2, p.hand_inertia_zz_kgm2]))]
    if p.hand_cuff_mass_kg > 0:
        parts.append((p.hand_cuff_mass_kg, np.array([p.hand_cuff_x_m, 0.0, p.hand_cuff_z_m]), zero))
    if p.coupler_mass_kg > 0:
        parts += [(0.5 * p.coupler_mass_kg, hand_attach_local(p, i), zero) for i in range(2)]
    return _combine(parts)


def crank_link_inertia(p: WristParams) -> LinkInertia:
    """A crank: slender rod from the pivot to the tip, reflected rotor inertia about the axis
    (y), half of the coupler at the tip. Both cranks are equal (mirror images in y = 0)."""
    b = crank_tip_local(p)
    n = b / np.linalg.norm(b)
    rod = p.crank_mass_kg * p.crank_length_m ** 2 / 12.0 * (np.eye(3) - np.outer(n, n))
    rotor = np.diag([0.0, p.rotor_inertia_kgm2, 0.0])
    parts = [(m, r, i) for m, r, i in ((p.crank_mass_kg, 0.5 * b, rod),
                                        (0.5 * p.coupler_mass_kg, b, np.zeros((3, 3))))
             if m > 0.0]
    if parts:
        link = _combine(parts)
        link = LinkInertia(link.mass, link.com, link.inertia_com + rotor)
    else:
        link = LinkInertia(0.0, np.zeros(3), rotor)
    if link.about_origin()[1, 1] <= 0.0:
        raise WristParameterError(
            "WristParams: a crank has no inertia about its axis (crank_mass_kg, "
            "rotor_inertia_kgm2 and coupler_mass_kg are all 0); the actuator angle would have "
            "no dynamics. Give one of them a positive value")
    return link



def crank_rates(p: WristParams, q: np.ndarray, qd: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """theta_dot = J_ue qd with J_ue by central differences of the closed-form loop closure
    (used for consistent initial velocities only; the reduced model has J_ue analytically)."""
    jac = np.empty((2, 2))
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = eps
        jac[:, j] = (crank_angles(p, q + dq) - crank_angles(p, q - dq)) / (2 * eps)
    return jac @ qd


