"""The TAWE wrist plant of paper A: a closed-chain Exudyn model stepped one communication step
at a time, its reduced analytic model, and its FMU table.

Paper A (Eq. (1)-(2), Asm. 1-2, "Numerical simulations") models TAWE as a constrained
closed-loop multibody system with two degrees of freedom, q = (q_RUD, q_FE). This package
builds such a system in Exudyn and advances it from outside, as an FMU needs it.

Mechanism (a simplified stand-in for TAWE's linkage, chosen so that its reduced model is exact)
------------------------------------------------------------------------------------------------
* Forearm frame F (fixed, right hand, forearm horizontal and pronated): origin at the wrist
  centre on the FE axis, x distal along the forearm, y to the radial (thumb) side, z dorsal.
  A left hand is the mirror image and has the same equations in q.
* Wrist: FE about the forearm-fixed y axis (proximal joint), then RUD about the hand-carried
  z axis, which sits ``axis_offset_m`` distal of the FE axis (the wrist's two axes do not
  intersect in general). Hand frame H: R_H = R_y(q_FE) R_z(q_RUD), origin R_y(q_FE) (d, 0, 0).
  Signs: q_RUD > 0 is radial deviation, q_FE > 0 is flexion.
* Exoskeleton: two motors on the forearm cuff, one on the radial side (crank 1, y = +w) and one
  on the ulnar side (crank 2, y = -w), coaxial with the FE axis. Each drives a crank of length r;
  a rigid coupler with ball joints at both ends joins the crank tip B_i to a point C_i on the hand
  cuff. The coupler is massless in the model (a distance constraint |C_i - B_i| = L_i, which
  closes loop i); its mass is lumped half at each end. Both cranks turning together flex the
  wrist, turning oppositely deviates it. Because the crank axes are coaxial with the FE axis, the
  whole linkage turns rigidly with FE: theta_i(q) = psi_i(q_RUD) + q_FE, so the linkage has no
  singularity over the FE range. The actuator angles theta_i are zero at q = 0.
* Passive wrist: anisotropic 2x2 stiffness and damping about q = 0, soft range-of-motion stops
  (linear spring-damper beyond the limits, Exudyn's CoordinateSpringDamperExt limit-stop law),
  and gravity.

Equation of motion (Eq. (1)-(2)), with u1 = tau_human, the tremor torque and w = tau_dist:

    M(q) qdd = -C(q, qd) qd - h(q, qd) + tau_dist + tau_human + tau_tremor + J_ue(q)^T tau_exo

with J_ue = d theta / d q (Eq. (2)). :mod:`.reduced` gives M, C, h and J_ue in closed

Modules, one job each:

* :mod:`.params` -- :class:`WristParams`, every parameter with its unit and source;
* :mod:`.geometry` -- frames, loop closure (actuator angles), linkage check, link inertias;
* :mod:`.exudyn_model` -- :func:`build_exudyn`, the multibody model with its stops;
* :mod:`.stepper` -- :class:`WristStepper`, :class:`StepperSettings`, :class:`AccelerationJump`;
* :mod:`.reduced` -- :class:`WristModel`: M, C, h, J_ue and the regressor in closed form (the
  one closed form of M; the stepper's AccelerationJump uses it);
* :mod:`.kernels` -- the reduced model's numba kernels;
* :mod:`.fmu_table` -- the ``wrist_plant`` FMU as data, for fmus/python_plant.py.

The package is also copied into the ``wrist_plant`` FMU under another name, so its modules
import each other relatively and nothing of exocosim except, optionally, the error base class
and (for the numba backend) cosim.kernels.
"""

from .errors import WristParameterError, WristSolverError
from .params import WristParams, unit_of
from .reduced import WristModel
from .stepper import AccelerationJump, StepperSettings, WristStepper

__all__ = ["AccelerationJump", "StepperSettings", "WristModel", "WristParameterError",
           "WristParams", "WristSolverError", "WristStepper", "unit_of"]
