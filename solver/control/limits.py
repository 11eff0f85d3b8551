"""Joint limits as variable bounds of the QP (never as rows: rows cost piqp
3-8x more iterations).

First order (velocity-resolved control): the next position may close at most
a fraction ``limit_gain`` of the distance to each position limit per tick,

    lb = max(-v_max, gamma_l (q_min - q) / dt),   ub = min(v_max, gamma_l (q_max - q) / dt).

Second order (acceleration- and torque-resolved): no faster than the robot
can still brake before the limit. From the next velocity v, braking at a
(semi-implicit Euler) covers v^2 / 2a + v dt / 2, so
v <= -a dt / 2 + sqrt(a^2 dt^2 / 4 + 2 a d) with d the distance left, at 90 %
of a_max to keep some authority for the task while braking. The velocity
bounds then become acceleration bounds ``|qddot| <= a_max`` with
``qdot + qddot dt`` inside them. In torque-resolved control the braking
deceleration of each joint is also no more than its drive can give at this
state (``a_brake``, from the mass matrix and the bias forces: see
:mod:`.modes.torque`).
"""

from __future__ import annotations

import numpy as np

from ..compile.task import CompiledTask


def _index(idx: np.ndarray):
    """A slice for contiguous increasing indices (indexing gives views), else the index array."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class JointLimits:
    def __init__(self, task: CompiledTask):
        ctl = task.spec.control
        self.task = task
        self.dt = task.dt
        self.v_max = task.v_max
        self.a_max = ctl.acceleration_limit
        self._limit_factor = ctl.limit_gain / ctl.dt
        nv = task.nv
        lim = task.q_index >= 0
        self._lim_v = np.nonzero(lim)[0]
        self._lim_q = task.q_index[lim]
        self._all_limited = bool(lim.all()) and np.array_equal(task.q_index, np.arange(nv)) and task.model.nq == nv
        self._neg_vmax = -task.v_max
        self._f_qlo = self._limit_factor * task.q_lower
        self._f_qhi = self._limit_factor * task.q_upper
        # the general first-order path (a free-flyer or a continuous joint among limited ones): the
        # limited coordinates' constant bounds gathered once, index arrays as slices where contiguous
        self._q_lower_v = task.q_lower[self._lim_v]
        self._q_upper_v = task.q_upper[self._lim_v]
        self._lim_v_ix = _index(self._lim_v)
        self._lim_q_ix = _index(self._lim_q)

    def compiled(self) -> tuple:
        """What the compiled first-order bounds need, as the two paths of :meth:`velocity_bounds`
        compute them: ``("all", limit_gain / dt, v_max, (limit_gain / dt) q_min, (limit_gain / dt)
        q_max)`` when every coordinate is a limited 1-DOF joint (nq = nv), else ``("some", limit_gain /
        dt, v_max, the limited velocity coordinates, their q indices, their q_min, q_max)``."""
        if self._all_limited:
            return "all", self._limit_factor, self.v_max, self._f_qlo, self._f_qhi
        return "some", self._limit_factor, self.v_max, self._lim_v, self._lim_q, self._q_lower_v, self._q_upper_v

    def velocity_bounds(self, q: np.ndarray, *, braking: bool = False,
                        a_brake: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """[rad/s, m/s] bounds on the next joint velocity at q (``braking``: second order, braking at
        0.9 a_max, or at ``a_brake`` [rad/s^2, per velocity coordinate] where that is less)."""
        task = self.task
        if self._all_limited and not braking:
            # every coordinate a limited 1-DOF joint, q and v indices alike: 5 array operations
            fq = self._limit_factor * q  # nq == nv here: q[:nv] is all of q (no view to make)
            lb = np.maximum(self._neg_vmax, self._f_qlo - fq)
            ub = np.minimum(self.v_max, self._f_qhi - fq)
            if np.count_nonzero(lb > ub):  # (count_nonzero: a third of .any()'s cost)
                np.minimum(lb, self.v_max, out=lb)
                np.maximum(ub, self._neg_vmax, out=ub)
            return lb, ub
        if not braking:  # the same numbers as below, in fewer numpy calls
            v = self._lim_v_ix
            qi = q[self._lim_q_ix]
            lo = self._q_lower_v - qi
            lo *= self._limit_factor
            hi = self._q_upper_v - qi
            hi *= self._limit_factor
            lb, ub = -self.v_max, self.v_max.copy()
            lbv, ubv = lb[v], ub[v]
            if isinstance(v, slice):  # views: in place
                np.maximum(lbv, lo, out=lbv)
                np.minimum(ubv, hi, out=ubv)
            else:
                lb[v] = np.maximum(lbv, lo)
                ub[v] = np.minimum(ubv, hi)
            if np.count_nonzero(lb > ub):  # (count_nonzero: a third of .any()'s cost)
                np.minimum(lb, self.v_max, out=lb)
                np.maximum(ub, -self.v_max, out=ub)
            return lb, ub
        lb, ub = -self.v_max, self.v_max.copy()
        v = self._lim_v
        qi = q[self._lim_q]
        d_lo = task.q_lower[v] - qi
        d_hi = task.q_upper[v] - qi
        if braking:
            a, dt = 0.9 * self.a_max, self.dt
            if a_brake is not None:
                a = np.minimum(a, a_brake[v])
            half = 0.5 * a * dt
            lo = np.maximum(self._limit_factor * d_lo, half - np.sqrt(half * half + 2 * a * np.maximum(-d_lo, 0.0)))
            hi = np.minimum(self._limit_factor * d_hi, -half + np.sqrt(half * half + 2 * a * np.maximum(d_hi, 0.0)))
        else:
            lo, hi = self._limit_factor * d_lo, self._limit_factor * d_hi
        lb = lb.copy()
        lb[v] = np.maximum(lb[v], lo)
        ub[v] = np.minimum(ub[v], hi)
        if np.count_nonzero(lb > ub):
            # Beyond a limit by more than v_max dt already: move back at v_max.
            np.minimum(lb, self.v_max, out=lb)
            np.maximum(ub, -self.v_max, out=ub)
        return lb, ub

    def acceleration_bounds(self, q: np.ndarray, qdot: np.ndarray,
                            a_brake: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """[rad/s^2, m/s^2] |qddot| <= a_max, and qdot + qddot dt within the braking velocity bounds."""
        lbv, ubv = self.velocity_bounds(q, braking=True, a_brake=a_brake)
        dt, a = self.dt, self.a_max
        lb = np.clip((lbv - qdot) / dt, -a, a)
        ub = np.clip((ubv - qdot) / dt, -a, a)
        return lb, ub
