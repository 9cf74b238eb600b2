"""The closed-chain wrist in Exudyn: :func:`build_exudyn` and its range-of-motion stops.

Three ObjectKinematicTree objects in minimal coordinates: the hand (FE link, massless, then the
RUD link carrying the hand), and one tree per crank; ODE2 coordinates c = (q_FE, q_RUD,
theta_1, theta_2). Two ObjectConnectorDistance constraints close the loops (index 3, so the
implicit generalized-alpha solver is used; explicit solvers refuse closed loops). Splitting the
trees keeps the marker Jacobians of the loop constraints small (about 3x faster than one tree).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .geometry import (
    LinkInertia,
    coupler_length,
    crank_angles,
    crank_link_inertia,
    crank_pivot,
    crank_rates,
    crank_tip_local,
    hand_attach_local,
    hand_link_inertia,
)
from .params import WristParams

log = logging.getLogger(__name__)

EXUDYN_VERSION_REQUIRED = "1.13"
#: Exudyn ODE2 coordinate order: c = (q_FE, q_RUD, theta_1, theta_2)
EXUDYN_COORDINATES = ("q_FE", "q_RUD", "theta_1", "theta_2")


@dataclass
class ExudynWrist:
    """Handles of the Exudyn items of one wrist system."""

    system_container: Any
    mbs: Any
    hand_tree: int
    crank_trees: tuple[int, int]
    couplers: tuple[int, int]
    coupler_lengths: tuple[float, float]
    #: markers at the CoMs of the hand link and of the two cranks (for energy checks)
    com_markers: tuple[int, int, int]
    link_masses: tuple[float, float, float]


def import_exudyn() -> Any:
    import exudyn  # imported here: the reduced model (plant.wrist.reduced) must not need it

    if not exudyn.__version__.startswith(EXUDYN_VERSION_REQUIRED):
        log.warning("wrist plant: built and tested with exudyn %s.x, found %s",
                    EXUDYN_VERSION_REQUIRED, exudyn.__version__)
    return exudyn


def _tree(exu: Any, mbs: Any, node: int, joints: list, offsets: list, links: list[LinkInertia],
          parents: list[int], gravity: np.ndarray) -> int:
    from exudyn.itemInterface import ObjectKinematicTree

    n = len(joints)
    return mbs.AddObject(ObjectKinematicTree(
        nodeNumber=node, jointTypes=joints, linkParents=parents,
        jointTransformations=exu.Matrix3DList([np.eye(3)] * n),
        jointOffsets=exu.Vector3DList(offsets),
        linkInertiasCOM=exu.Matrix3DList([lk.inertia_com for lk in links]),
        linkCOMs=exu.Vector3DList([lk.com for lk in links]),
        linkMasses=[lk.mass for lk in links], gravity=list(gravity),
        jointForceVector=[0.0] * n))


def build_exudyn(p: WristParams, q0: Sequence[float], qd0: Sequence[float]) -> ExudynWrist:
    """Build and assemble the closed-chain wrist in a new Exudyn SystemContainer, with
    consistent initial coordinates and velocities from the loop closure at (q0, qd0)."""
    exu = import_exudyn()
    from exudyn import itemInterface as ii

    q0, qd0 = np.asarray(q0, dtype=float), np.asarray(qd0, dtype=float)
    theta0 = crank_angles(p, q0)
    thetad0 = crank_rates(p, q0, qd0)
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    g = p.gravity

    hand_node = mbs.AddNode(ii.NodeGenericODE2(
        referenceCoordinates=[0.0, 0.0], initialCoordinates=[q0[1], q0[0]],
        initialCoordinates_t=[qd0[1], qd0[0]], numberOfODE2Coordinates=2))
    massless = LinkInertia(0.0, np.zeros(3), np.zeros((3, 3)))
    hand = hand_link_inertia(p)
    hand_tree = _tree(exu, mbs, hand_node, [exu.JointType.RevoluteY, exu.JointType.RevoluteZ],
                      [[0.0, 0.0, 0.0], [p.axis_offset_m, 0.0, 0.0]], [massless, hand], [-1, 0], g)
    k, d = p.stiffness, p.damping  # (RUD, FE) order; the tree's coordinates are (FE, RUD)
    mbs.SetObjectParameter(hand_tree, "jointPControlVector", [k[1, 1] + k[0, 1], k[0, 0] + k[0, 1]])
    mbs.SetObjectParameter(hand_tree, "jointDControlVector", [d[1, 1] + d[0, 1], d[0, 0] + d[0, 1]])
    mbs.SetObjectParameter(hand_tree, "jointPositionOffsetVector", [0.0, 0.0])
    mbs.SetObjectParameter(hand_tree, "jointVelocityOffsetVector", [0.0, 0.0])
    coord = [mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=hand_node, coordinate=j))
             for j in range(2)]
    if k[0, 1] != 0.0 or d[0, 1] != 0.0:
        # energy -k12/2 (c1 - c0)^2 turns the diagonal PD terms above into the full 2x2 K, D
        mbs.AddObject(ii.ObjectConnectorCoordinateSpringDamper(
            markerNumbers=coord, stiffness=-k[0, 1], damping=-d[0, 1]))
    _add_stops(exu, mbs, p, coord, q0)

    crank = crank_link_inertia(p)
    crank_trees, couplers, lengths, tips = [], [], [], []
    for i in range(2):
        node = mbs.AddNode(ii.NodeGenericODE2(
            referenceCoordinates=[0.0], initialCoordinates=[theta0[i]],
            initialCoordinates_t=[thetad0[i]], numberOfODE2Coordinates=1))
        tree = _tree(exu, mbs, node, [exu.JointType.RevoluteY], [list(crank_pivot(p, i))],
                     [crank], [-1], g)
        tip = mbs.AddMarker(ii.MarkerKinematicTreeRigid(
            objectNumber=tree, linkNumber=0, localPosition=list(crank_tip_local(p))))
        attach = mbs.AddMarker(ii.MarkerKinematicTreeRigid(
            objectNumber=hand_tree, linkNumber=1, localPosition=list(hand_attach_local(p, i))))
        length = coupler_length(p, i)
        couplers.append(mbs.AddObject(ii.ObjectConnectorDistance(
            markerNumbers=[tip, attach], distance=length)))
        crank_trees.append(tree)
        lengths.append(length)
        tips.append(mbs.AddMarker(ii.MarkerKinematicTreeRigid(
            objectNumber=tree, linkNumber=0, localPosition=list(crank.com))))
    hand_com = mbs.AddMarker(ii.MarkerKinematicTreeRigid(
        objectNumber=hand_tree, linkNumber=1, localPosition=list(hand.com)))
    mbs.Assemble()
    return ExudynWrist(sc, mbs, hand_tree, tuple(crank_trees), tuple(couplers), tuple(lengths),
                       (hand_com, tips[0], tips[1]), (hand.mass, crank.mass, crank.mass))


def _add_stops(exu: Any, mbs: Any, p: WristParams, coord: list[int], q0: np.ndarray) -> None:
    """Soft ROM stops on FE (tree coordinate 0) and RUD (1): Exudyn's limit-stop law
    f = k_s (q - limit) + d_s qd beyond a limit, in CoordinateSpringDamperExt."""
    if p.stop_stiffness_nm_per_rad == 0.0 and p.stop_damping_nms_per_rad == 0.0:
        return
    from exudyn import itemInterface as ii

    ground = mbs.AddNode(ii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    m_ground = mbs.AddMarker(ii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    limits = ((p.rom_fe_min_rad, p.rom_fe_max_rad, q0[1]), (p.rom_rud_min_rad, p.rom_rud_max_rad,
                                                            q0[0]))
    for j, (lo, hi, start) in enumerate(limits):
        state = start - hi if start > hi else (start - lo if start < lo else 0.0)
        data = mbs.AddNode(ii.NodeGenericData(initialCoordinates=[0.0, 0.0, state],
                                              numberOfDataCoordinates=3))
        mbs.AddObject(ii.ObjectConnectorCoordinateSpringDamperExt(
            markerNumbers=[m_ground, coord[j]], nodeNumber=data, useLimitStops=True,
            limitStopsLower=lo, limitStopsUpper=hi,
            limitStopsStiffness=p.stop_stiffness_nm_per_rad,
            limitStopsDamping=p.stop_damping_nms_per_rad))

