"""The arm as a serial kinematic chain: joints, link inertias, forward kinematics.

One description serves the Exudyn model (plant/sea_arm/exudyn_model.py builds an
ObjectKinematicTree from it) and the reduced model (plant/sea_arm/model.py), so the two cannot
disagree about geometry or inertia.

Convention (Exudyn's ObjectKinematicTree): the frame of link i is its parent's frame, moved by
``offset`` (in parent coordinates), turned by the constant ``transform``, then turned by q_i
about the local ``axis`` (x, y or z):

    R_i = R_parent T_i Rot_axis(q_i),    o_i = o_parent + R_parent offset_i.

Locked joints (J0 when ``j0_locked``, and every joint of J1..J5 not in ``active_joints``) are
held at 0: their links are merged into the parent link and their offset and transform are
folded into the next joint, so the chain has only the free coordinates.

The full chain (PAPER_B.md Sec. 3; S = glenohumeral centre, x anterior, y lateral, z up):

=====  ============================  ==================================  ==================
joint  axis (transform)              offset (parent frame)               link carries
=====  ============================  ==================================  ==================
J0     x                             base at (0, -0.15, 0), medial       girdle bracket at S
J1     x                             (0, +0.15, 0): back to S            exo J1 link
J2     y, T = Rot_z(pi): about -y_S  0                                   exo upper-arm link
J3     z (q3 > 0: ext. rotation)     0                                   human upper arm
J4     y (the upper arm's -y_S)      (0, 0, -L_upper_arm)                exo forearm link
J5     z (q5 > 0: supination)        0                                   human forearm+hand
=====  ============================  ==================================  ==================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import SeaArmParams

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Link:
    """Inertia of one link in its own frame: mass, CoM, inertia about the CoM."""

    mass: float
    com: np.ndarray
    inertia_com: np.ndarray

    @staticmethod
    def combine(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> Link:
        """One rigid body from (mass, CoM, inertia about that CoM) parts in one frame."""
        m = sum(p[0] for p in parts)
        if m == 0.0:
            return Link(0.0, np.zeros(3), sum((p[2] for p in parts), np.zeros((3, 3))))
        c = sum(p[0] * p[1] for p in parts) / m
        inertia = np.zeros((3, 3))
        for mi, ci, ii in parts:
            d = ci - c
            inertia += ii + mi * (d @ d * np.eye(3) - np.outer(d, d))   # parallel axes
        return Link(m, c, inertia)


@dataclass(frozen=True)
class Joint:
    number: int           # 0..5 (J0..J5)
    axis: str             # "x", "y" or "z" in the transformed frame
    transform: np.ndarray
    offset: np.ndarray
    link: Link


@dataclass(frozen=True)
class Chain:
    """The free joints in chain order (= the coordinates of the reduced and Exudyn models)."""

    joints: tuple[Joint, ...]
    base_offset: np.ndarray
    gravity: np.ndarray
    #: coordinate index of each active joint, in port order
    active_index: tuple[int, ...]
    #: coordinate index of J0, or None when it is locked
    j0_index: int | None

    @property
    def n_coordinates(self) -> int:
        return len(self.joints)


def rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    if axis == "x":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rod(mass: float, com: float, inertia_long: float = 0.0) -> tuple:
    """A slender rod along -z from the joint, CoM at ``com``, length 2 com: m L^2 / 12."""
    i_t = mass * (2.0 * com) ** 2 / 12.0
    return (mass, np.array([0.0, 0.0, -com]), np.diag([i_t, i_t, inertia_long]))


def _segment(mass: float, com: float, sag: float, trans: float, long: float) -> tuple:
    """A de Leva segment along -z: principal moments about x (sagittal axis), y, z (long)."""
    return (mass, np.array([0.0, 0.0, -com]), np.diag([sag, trans, long]))


def full_chain(p: SeaArmParams) -> list[tuple[int, str, np.ndarray, np.ndarray, list[tuple]]]:
    """All six joints J0..J5 as (number, axis, transform, offset, link parts), none locked."""
    eye, flip = np.eye(3), rot("z", np.pi)
    return [
        (0, "x", eye, np.array([0.0, -p.j0_pivot_medial_m, 0.0]),
         [(p.exo_girdle_mass_kg, np.array([0.0, p.j0_pivot_medial_m, 0.0]), np.zeros((3, 3)))]),
        (1, "x", eye, np.array([0.0, p.j0_pivot_medial_m, 0.0]),
         [_rod(p.exo_j1_link_mass_kg, p.exo_j1_link_com_m)]),
        (2, "y", flip, np.zeros(3),
         [_rod(p.exo_upper_arm_link_mass_kg, p.exo_upper_arm_link_com_m)]),
        (3, "z", eye, np.zeros(3),
         [_segment(p.upper_arm_mass_kg, p.upper_arm_com_m, p.upper_arm_inertia_sag_kgm2,
                   p.upper_arm_inertia_trans_kgm2, p.upper_arm_inertia_long_kgm2)]),
        (4, "y", eye, np.array([0.0, 0.0, -p.upper_arm_length_m]),
         [_rod(p.exo_forearm_link_mass_kg, p.exo_forearm_link_com_m)]),
        (5, "z", eye, np.zeros(3),
         [_segment(p.forearm_mass_kg, p.forearm_com_m, p.forearm_inertia_sag_kgm2,
                   p.forearm_inertia_trans_kgm2, p.forearm_inertia_long_kgm2)]),
    ]


def build_chain(p: SeaArmParams) -> Chain:
    """The free joints of ``p``: locked links merged into their parents (see the module)."""
    free = set(p.active_joints) | (set() if p.j0_locked else {0})
    joints: list[Joint] = []
    pending_t, pending_o = np.eye(3), np.zeros(3)   # folded frames of locked joints since
    base = None                                     # the last free one (in its frame)
    parts: list[tuple] = []                         # bodies of the current free link
    for number, axis, transform, offset, link_parts in full_chain(p):
        o = pending_o + pending_t @ offset
        t = pending_t @ transform
        if number in free:
            if joints:
                joints[-1] = _with_link(joints[-1], parts)
            elif parts:
                pass                                # bodies before the first free joint: ground
            if base is None:
                base, o = o, np.zeros(3)
            joints.append(Joint(number, axis, t, o, Link(0.0, np.zeros(3), np.zeros((3, 3)))))
            parts = [_moved(part, np.zeros(3), np.eye(3)) for part in link_parts]
            pending_t, pending_o = np.eye(3), np.zeros(3)
        else:
            parts += [_moved(part, o, t) for part in link_parts]
            pending_t, pending_o = t, o
    joints[-1] = _with_link(joints[-1], parts)
    index = {j.number: i for i, j in enumerate(joints)}
    return Chain(tuple(joints), base, np.array([0.0, 0.0, -p.gravity_mps2]),
                 tuple(index[j] for j in p.active_joints), index.get(0))


def _moved(part: tuple, offset: np.ndarray, transform: np.ndarray) -> tuple:
    m, c, inertia = part
    return (m, offset + transform @ c, transform @ inertia @ transform.T)


def _with_link(joint: Joint, parts: list[tuple]) -> Joint:
    return Joint(joint.number, joint.axis, joint.transform, joint.offset, Link.combine(parts))


def kinematics(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World rotations R (n, 3, 3), joint origins o (n, 3) and joint axes z (n, 3) at q."""
    n = chain.n_coordinates
    R = np.empty((n, 3, 3))
    o = np.empty((n, 3))
    z = np.empty((n, 3))
    r_par, o_par = np.eye(3), chain.base_offset
    for i, jt in enumerate(chain.joints):
        o[i] = o_par + r_par @ jt.offset
        rt = r_par @ jt.transform
        z[i] = rt[:, _AXES[jt.axis]]
        R[i] = rt @ rot(jt.axis, q[i])
        r_par, o_par = R[i], o[i]
    return R, o, z


def com_positions(chain: Chain, q: np.ndarray) -> np.ndarray:
    """World CoM of every link (n, 3)."""
    R, o, _ = kinematics(chain, q)
    return np.array([o[i] + R[i] @ jt.link.com for i, jt in enumerate(chain.joints)])
