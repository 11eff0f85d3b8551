"""Torque-resolved control (paper IV.C, eqs. 21-23): the acceleration QP of
:mod:`.acceleration` with the torque limits as hard rows of every level,

    -tau_max - h <= M qddot <= tau_max - h,     tau = M qddot + h,

(M the joint-space inertia, h = C qdot + g from Pinocchio), and the robot
simulated by forward dynamics, ``qddot = pin.aba(q, qdot, tau)``. Fixed-base
robots only: there is no contact model for a floating base.

What the drives can do bounds the motion, not only the torque:

- Braking before a position limit uses, per joint, the deceleration its
  drive can give at this state on its own, ``(tau_max_i - |h_i|) / M_ii``
  [rad/s^2] (where that is below 0.9 a_max): with weak drives the arm slows
  down earlier.
- The contacts (paper IV.C, eqs. 22-23: the force the robot applies along each force row, projected
  by J^T): a force row i of sign s_i and force F_i pushes the robot with the joint torque
  ``-s_i F_i J_Z,i^T`` (the gradient of the contact's energy, F = k s z: for a compliant contact's
  rows too, F = K_c pen). The drives hold the measured forces F_m on top of the motion,
  ``tau = M qddot + h + tau_c``, ``tau_c = J_Z,F^T (s F_m)``, within the limits
  ``-tau_max <= M qddot + h + tau_c <= tau_max``; the qddot rows then act as in free space and the force
  laws shape the deformation as in acceleration mode. The kinematic plant's forward dynamics feel the
  real contacts, ``qddot = aba(q, qdot, tau - J_Z,F^T (s F_true))`` (:func:`contact_torque`): where
  F_m = F_true the two cancel; a physics plant's contacts push on their own.
- Where gravity alone needs more than a joint's limit, the tick's status is
  error with a message naming the joint and the torque needed: the drives
  saturate and the arm sags (the plant's joint stops catch it). Nothing
  yet keeps the arm out of such poses beforehand: a guard on g(q) (a
  velocity damper as a hard row) was tried and made levels infeasible more
  often than it helped (see the README's "Not yet").
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...spec.errors import Issue
from ..hierarchy import HardRows
from .base import register_mode
from .acceleration import AccelerationMode


A_BRAKE_MIN = 1e-3
"""[rad/s^2] the least braking deceleration assumed (a drive saturated by gravity still has friction)"""


@register_mode
class TorqueMode(AccelerationMode):
    name = "torque"
    logs = ("qddot", "tau")

    def __init__(self, task):
        super().__init__(task)
        ctl = task.spec.control
        self.tau_max = np.asarray(task.model.effortLimit, dtype=float) * ctl.torque_scale
        self.tau_max[~np.isfinite(self.tau_max) | (self.tau_max <= 0)] = np.inf
        self._lim = np.isfinite(self.tau_max)
        self._dyn = task.model.createData()
        self._aba = task.model.createData()
        self._M = self._h = self._g = None
        self.contacts = ContactTorque(task)
        """tau_c of the measured forces (zero without force rows)"""
        self._tau_c = np.zeros(task.nv)
        self._fresh = False
        self._joint_of_v = _joint_names_by_v(task.model)

    @classmethod
    def check_system(cls, spec):
        return super().check_system(spec) + [
            Issue("control.mode", f"torque mode needs fixed-base robots: robots[{i}] ('{r.name}') is a "
                                  "free-flyer with no contact model")
            for i, r in enumerate(spec.robots) if r.base == "free-flyer"]

    def _dynamics(self, q, qdot) -> None:
        model = self.task.model
        M = pin.crba(model, self._dyn, q)
        self._M = np.triu(M) + np.triu(M, 1).T
        self._h = pin.nonLinearEffects(model, self._dyn, q, qdot)
        self._g = pin.computeGeneralizedGravity(model, self._dyn, q)

    def bounds(self, q, qdot):
        """The acceleration bounds, braking no harder than each drive can at this state."""
        self._dynamics(q, qdot)
        self._fresh = True
        lim = self._lim
        if not lim.any():
            return self.limits.acceleration_bounds(q, qdot)
        a_brake = np.full(self.task.nv, np.inf)
        a_brake[lim] = np.maximum((self.tau_max[lim] - np.abs(self._h[lim])) / np.diag(self._M)[lim], A_BRAKE_MIN)
        return self.limits.acceleration_bounds(q, qdot, a_brake)

    def hard_rows(self, q, qdot):
        if not self._fresh:  # (a tick whose bounds were not asked for: the safe stop's torque)
            self._dynamics(q, qdot)
        self._fresh = False
        M, h = self._M, self._h + self._tau_c
        lim = self._lim
        if not lim.any():
            return None
        tau_max = self.tau_max[lim]
        C, lo, hi = M[lim], -tau_max - h[lim], tau_max - h[lim]
        return HardRows(C, lo, hi)

    def hold_contacts(self, J: np.ndarray, F_m: np.ndarray) -> None:
        """This tick's measured contact forces F_m [N] at the rows' Jacobians J: the drives hold them
        (tau_c, see the module docstring). Call before :meth:`hard_rows`."""
        self._tau_c = self.contacts.torque(J, F_m) if self.contacts else self._tau_c

    def overload(self) -> str | None:
        """At this tick (after :meth:`hard_rows`): the joint whose torque limit gravity alone exceeds, if any."""
        g = self._g
        if g is None:
            return None
        over = np.abs(g) - self.tau_max
        i = int(np.argmax(over))
        if over[i] <= 0:
            return None
        need, limit = abs(g[i]), self.tau_max[i]
        return (f"gravity alone needs {need:.2f} N m at {self._joint_of_v[i]}, {100.0 * need / limit:.1f} % of "
                f"its limit {limit:.2f} N m (control.torque_scale {self.task.spec.control.torque_scale:g}): "
                "the drives saturate and the arm sags")

    def torque(self, x):
        # Saturated like a real drive: whatever the QP's status (a relaxed or
        # fallback level can ask for more), no torque beyond its limit is applied.
        tau = self._M @ x + self._h
        if self.contacts:
            tau = tau + self._tau_c
        return np.minimum(np.maximum(tau, -self.tau_max), self.tau_max)

    def _qddot(self, q, qdot, x, tau):
        if tau is None:  # the controller failed and commanded a brake, not a torque
            return x
        return pin.aba(self.task.model, self._aba, q, qdot, tau).copy()


class ContactTorque:
    """``J_Z,F^T (s F)``: the joint torque that balances the force rows' forces F [N] (one per force row of
    the task; s their signs), from the rows' Jacobians J (the task's rows x nv)."""

    def __init__(self, task):
        rows, signs, frows = [], [], []
        for c in task.constraints:
            if c.force_slice is not None:
                rows += range(c.rows.start, c.rows.stop)
                frows += range(c.force_slice.start, c.force_slice.stop)
                signs += list(np.broadcast_to(c.sign, (len(c.coords),)))
        self.rows, self.frows = np.array(rows, dtype=int), np.array(frows, dtype=int)
        self.signs = np.array(signs, dtype=float)

    def __bool__(self) -> bool:
        return bool(len(self.rows))

    def torque(self, J: np.ndarray, F: np.ndarray) -> np.ndarray:
        return J[self.rows].T @ (self.signs * F[self.frows])


def contact_torque(task, J: np.ndarray, F: np.ndarray) -> np.ndarray:
    """:class:`ContactTorque` of ``task`` at once (the kinematic plant's real contacts)."""
    return ContactTorque(task).torque(J, F)


def _joint_names_by_v(model) -> list[str]:
    """The joint name of each velocity coordinate."""
    names = [""] * model.nv
    for j in range(1, model.njoints):
        jm = model.joints[j]
        for k in range(jm.idx_v, jm.idx_v + jm.nv):
            names[k] = model.names[j]
    return names
