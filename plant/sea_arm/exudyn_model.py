"""The Exudyn model of the SEA arm: Eq. (1)-(2) of paper B as a multibody system.

* Links: one ObjectKinematicTree over the free joints of plant/sea_arm/chain.py (minimal
  coordinates, the arm's and the exoskeleton's links, gravity inside the tree).
* SEAs: the rotors' angles theta are the coordinates of a second node; one ObjectGenericODE2
  over both nodes holds the rotor inertias B, the series springs K and their damping d_s
  (constant matrices, exact Jacobian) and the applied inputs as its force vector, so a step
  costs one parameter call for all inputs:

      [M(q)  0] [qdd    ]   [K + d_s d/dt   -K - d_s d/dt] [q    ]   [tau_e + tau_dist]
      [0     B] [thetadd] + [-K - d_s d/dt   K + d_s d/dt] [theta] = [u               ]

* Friction and stops: per active joint a CoordinateSpringDamper from the ground to q_i whose
  force is an Exudyn *symbolic* user function (evaluated in C++, about 1 us), with Exudyn's
  numerical Jacobian inside the implicit solver. That Jacobian is what keeps the stiff
  regularized friction stable at 1 ms: J4's Coulomb level over v_s is 6.136 / 0.005 =
  1227 N.m.s/rad, against link inertias of 0.05-0.6 kg.m2, so an explicit update would need
  h < 2 M / 1227, i.e. below 0.1 ms (PAPER_B.md Sec. 3).

      f_i(q, qd) = a tanh(qd / v_s) + b qd + c qd |qd|                  Eq. (14), Table II
                 + k_s (q - hi) + d_s,stop qd   if q > hi   (and likewise below lo)

  The connector acts against f, so friction opposes motion under the odd reading of Table II;
  where the fit would push along the motion (J2 above 1.85 rad/s, outside the 1.5 rad/s it
  was fitted on, PAPER_B.md Sec. 2) the plant's friction is zero instead.
* J0 (when unlocked): the same connector with f = k0 q0 - f0 + d0 qd0 + its stops, the
  preload f0 chosen so that the spring holds the girdle against gravity at the rest pose.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from .chain import Chain
from .model import SeaArmModel

log = logging.getLogger(__name__)

EXUDYN_VERSION_REQUIRED = "1.13"


@dataclass
class ExudynArm:
    """Handles of the Exudyn items of one arm."""

    system_container: Any
    mbs: Any
    tree: int
    link_node: int
    rotor_node: int
    sea: int
    n_q: int
    n: int
    #: the friction-and-stop connector of each active joint (None where it has no law)
    joint_forces: list[int | None]


def import_exudyn() -> Any:
    import exudyn  # here: the reduced model (plant.sea_arm.model) must not need it

    if not exudyn.__version__.startswith(EXUDYN_VERSION_REQUIRED):
        log.warning("SEA arm plant: built and tested with exudyn %s.x, found %s",
                    EXUDYN_VERSION_REQUIRED, exudyn.__version__)
    return exudyn


def build_exudyn(model: SeaArmModel, q0: np.ndarray, qd0: np.ndarray, theta0: np.ndarray,
                 thetad0: np.ndarray, *, friction: bool = True, stops: bool = True) -> ExudynArm:
    """The arm in a new SystemContainer, assembled, in the state (q0, qd0, theta0, thetad0)
    (q0, qd0 over all free coordinates, theta over the active joints)."""
    exu = import_exudyn()
    from exudyn import itemInterface as ii

    p, chain = model.params, model.chain
    n_q, n = chain.n_coordinates, p.n
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    link_node = mbs.AddNode(ii.NodeGenericODE2(
        referenceCoordinates=[0.0] * n_q, initialCoordinates=list(map(float, q0)),
        initialCoordinates_t=list(map(float, qd0)), numberOfODE2Coordinates=n_q))
    tree = _tree(exu, ii, mbs, link_node, chain)
    rotor_node = mbs.AddNode(ii.NodeGenericODE2(
        referenceCoordinates=[0.0] * n, initialCoordinates=list(map(float, theta0)),
        initialCoordinates_t=list(map(float, thetad0)), numberOfODE2Coordinates=n))
    sea = _sea(exu, ii, mbs, link_node, rotor_node, model)
    ground = mbs.AddNode(ii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    m_ground = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    v_s = p.friction_sign_velocity_rad_s
    joint_forces: list[int | None] = []
    for i, j in zip(chain.active_index, p.active_joints):
        law = _joint_law(p, j, friction, stops)
        joint_forces.append(None if law is None else
                            _coordinate_force(exu, ii, mbs, m_ground, link_node, i, law, v_s))
    if chain.j0_index is not None:
        # preload f0: the spring holds the girdle against gravity at the rest pose
        law = (0.0, 0.0, 0.0, p.j0_stiffness_nm_per_rad, model.j0_preload_nm,
               p.j0_damping_nms_per_rad, -p.j0_stop_rad, p.j0_stop_rad,
               p.stop_stiffness_nm_per_rad if stops else 0.0,
               p.stop_damping_nms_per_rad if stops else 0.0)
        _coordinate_force(exu, ii, mbs, m_ground, link_node, chain.j0_index, law, v_s)
    mbs.Assemble()
    return ExudynArm(sc, mbs, tree, link_node, rotor_node, sea, n_q, n, joint_forces)


def _tree(exu: Any, ii: Any, mbs: Any, node: int, chain: Chain) -> int:
    types = {"x": exu.JointType.RevoluteX, "y": exu.JointType.RevoluteY,
             "z": exu.JointType.RevoluteZ}
    js = chain.joints
    return mbs.AddObject(ii.ObjectKinematicTree(
        nodeNumber=node, jointTypes=[types[j.axis] for j in js],
        linkParents=list(range(-1, len(js) - 1)),
        jointTransformations=exu.Matrix3DList([j.transform for j in js]),
        jointOffsets=exu.Vector3DList([j.offset for j in js]),
        linkInertiasCOM=exu.Matrix3DList([j.link.inertia_com for j in js]),
        linkCOMs=exu.Vector3DList([j.link.com for j in js]),
        linkMasses=[j.link.mass for j in js], baseOffset=list(chain.base_offset),
        gravity=list(chain.gravity), jointForceVector=[0.0] * len(js)))


def _sea(exu: Any, ii: Any, mbs: Any, link_node: int, rotor_node: int,
         model: SeaArmModel) -> int:
    """Rotors, series springs and their damping as one linear ODE2 object (see the module)."""
    n_q, n = model.n_q, model.n
    d_s = np.array(model.params.per_active("sea_damping_nms_per_rad"))
    size = n_q + n
    mass, stiff, damp = (np.zeros((size, size)) for _ in range(3))
    for r, i in enumerate(model.active_index):
        ri = n_q + r
        mass[ri, ri] = model.B[r]
        for mat, v in ((stiff, model.K[r]), (damp, d_s[r])):
            mat[i, i] += v
            mat[ri, ri] += v
            mat[i, ri] -= v
            mat[ri, i] -= v
    return mbs.AddObject(ii.ObjectGenericODE2(
        nodeNumbers=[link_node, rotor_node], massMatrix=exu.MatrixContainer(mass),
        stiffnessMatrix=exu.MatrixContainer(stiff), dampingMatrix=exu.MatrixContainer(damp),
        forceVector=[0.0] * size))


def _joint_law(p: Any, j: int, friction: bool, stops: bool) -> tuple | None:
    """(a, b, c, k, f0, d, lo, hi, k_stop, d_stop) of active joint j, or None if zero."""
    a, b, c = (p.joint(j, f) if friction else 0.0 for f in (
        "friction_coulomb_nm", "friction_viscous_nms_per_rad",
        "friction_quadratic_nms2_per_rad2"))
    k_s = p.stop_stiffness_nm_per_rad if stops else 0.0
    d_s = p.stop_damping_nms_per_rad if stops else 0.0
    if a == b == c == k_s == d_s == 0.0:
        return None
    return (a, b, c, 0.0, 0.0, 0.0, p.joint(j, "stop_lower_rad"), p.joint(j, "stop_upper_rad"),
            k_s, d_s)


def _coordinate_force(exu: Any, ii: Any, mbs: Any, m_ground: int, node: int, coord: int,
                      law: tuple, v_s: float) -> int:
    """A CoordinateSpringDamper ground -> q_coord with the symbolic force law (see module)."""
    from exudyn.utilities import CreateSymbolicUserFunction

    es = exu.symbolic
    a, b, c, k, f0, d, lo, hi, k_s, d_s = (float(x) for x in law)
    v_s = float(v_s)

    def force(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):
        u, v = displacement, velocity
        friction = a * es.tanh(v / v_s) + b * v + c * v * es.abs(v)
        # never along the motion: Table II's J2 fit turns negative above 1.85 rad/s
        friction = es.IfThenElse(friction * v < 0.0, es.Real(0.0), friction)
        f = friction + k * u - f0 + d * v
        zero = es.Real(0.0)
        upper = es.IfThenElse(u > hi, k_s * (u - hi) + d_s * v, zero)
        lower = es.IfThenElse(u < lo, k_s * (u - lo) + d_s * v, zero)
        return f + upper + lower

    marker = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=node, coordinate=coord))
    item = mbs.AddObject(ii.ObjectConnectorCoordinateSpringDamper(
        markerNumbers=[m_ground, marker]))
    mbs.SetObjectParameter(item, "springForceUserFunction",
                           CreateSymbolicUserFunction(mbs, force, "springForceUserFunction",
                                                      item))
    return item
