"""Bounds on the SVR planner's motion and its fallback far from the window (issue 15): the
post-step of :meth:`planners.svr.SVRMotionPlanner.step` when ``limits`` are given (both
backends: it acts on the step's outputs and the state Eq. (21) produced)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MotionLimits:
    """Bounds on the planned motion (issue 15: a motion planner must never command beyond the
    joint's range). ``r_min``, ``r_max`` (rad, per coordinate) bound r2; ``rd_max`` (rad/s) and
    ``rdd_max`` (rad/s^2) bound |r2_dot| and |gamma|; None = unbounded. ``kernel_floor`` > 0:
    the fallback. The SVR term has full weight while the largest kernel value of psi
    (Eq. (40)) is at least (1 + floor) / 2, none below the floor (the newest input lies outside
    what the window knows), linearly between; what it loses goes to the impedance term
    ``fallback_C_p xi`` (None: C_p xi), so far from the window r2 follows q."""

    r_min: tuple[float, ...] | None = None
    r_max: tuple[float, ...] | None = None
    rd_max: float | tuple[float, ...] | None = None
    rdd_max: float | tuple[float, ...] | None = None
    kernel_floor: float = 0.0
    #: the impedance gain of the fallback (times I); None: C_p
    fallback_C_p: float | None = None

    @property
    def active(self) -> bool:
        return (self.r_min is not None or self.rd_max is not None or self.rdd_max is not None
                or self.kernel_floor > 0.0)

    def arrays(self, n_q: int) -> tuple[np.ndarray | None, ...]:
        """r_min, r_max, rd_max, rdd_max as (n_q,) arrays (None where unbounded)."""
        def arr(v):
            return None if v is None else np.broadcast_to(np.asarray(v, float), (n_q,))
        return arr(self.r_min), arr(self.r_max), arr(self.rd_max), arr(self.rdd_max)


def apply_limits(pl, cur: int, xi: np.ndarray) -> None:  # noqa: ANN001 - an SVRMotionPlanner
    """The planned motion inside the joint's range and rates (:class:`MotionLimits`), and
    the fallback: the further the newest input from every support input, the less the SVR
    term counts: with w = clip(2 (psi_max - floor) / (1 - floor), 0, 1),
    gamma = w (SVR + C_p xi) + (1 - w) C_fb xi (the SVR term, and its bias b, are an
    extrapolation far from the window: after the update stopped, Figs. 6-7, b alone drove
    r2 to 6 rad). Then Eq. (21) again and the bounds on r2_(j+1), r2_dot_(j+1)."""
    nq, floor = pl.n_q, pl.limits.kernel_floor
    st, nxt = pl._bufs[cur], pl._next[1 - cur]
    gamma = pl._g_of[cur]
    svr_term = floor > 0.0 and pl.svr_enabled and pl.svr.n_active == pl.W
    w = 1.0
    if svr_term:                       # weight of the SVR term: 0 below the floor,
        psi = pl.psi_max                # 1 from (1 + floor) / 2 on, linear between
        w = min(max(2.0 * (psi - floor) / (1.0 - floor), 0.0), 1.0)
    pl.fallback = 1.0 - w
    changed = w < 1.0
    if changed:
        fb = pl._cpxi
        if pl.limits.fallback_C_p is None:
            pl.C_p.dot(xi, fb)
        else:
            np.multiply(pl.limits.fallback_C_p, xi, out=fb)
        gamma *= w
        gamma += (1.0 - w) * fb         # w (SVR + C_p xi) + (1 - w) C_fb xi
        pl.n_fallback += int(w < 0.5)
    clipped = pl._rdd_max is not None and bool(np.any(np.abs(gamma) > pl._rdd_max))
    if clipped:
        np.clip(gamma, -pl._rdd_max, pl._rdd_max, out=gamma)
    if changed or clipped:
        pl._A.dot(st, nxt)              # Eq. (21) with the new gamma
    r, rd = nxt[:nq], nxt[nq:]
    if pl._rd_max is not None and np.any(np.abs(rd) > pl._rd_max):
        np.clip(rd, -pl._rd_max, pl._rd_max, out=rd)
        clipped = True
    if pl._r_lo is not None:
        lo, hi = r <= pl._r_lo, r >= pl._r_hi
        push = (lo & (rd < 0.0)) | (hi & (rd > 0.0))    # at a bound, moving out
        if push.any() or np.any(r < pl._r_lo) or np.any(r > pl._r_hi):
            np.clip(r, pl._r_lo, pl._r_hi, out=r)
            rd[push] = 0.0
            clipped = True
    pl.limited = clipped
    pl.n_limited += int(clipped)
