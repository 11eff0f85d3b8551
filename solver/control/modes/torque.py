"""Torque-resolved control (paper IV.C, eqs. 21-23): the acceleration QP of
:mod:`.acceleration` with the torque limits as hard rows of every level,

    -tau_max - h <= M qddot <= tau_max - h,     tau = M qddot + h,

(M the joint-space inertia, h = C qdot + g from Pinocchio), and the robot
simulated by forward dynamics, ``qddot = pin.aba(q, qdot, tau)``. Fixed-base
robots only: there is no contact model for a floating base.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...spec.errors import Issue
from ..hierarchy import HardRows
from .base import register_mode
from .acceleration import AccelerationMode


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
        self._M = self._h = None

    @classmethod
    def check_system(cls, spec):
        return super().check_system(spec) + [
            Issue("control.mode", f"torque mode needs fixed-base robots: robots[{i}] ('{r.name}') is a "
                                  "free-flyer with no contact model")
            for i, r in enumerate(spec.robots) if r.base == "free-flyer"]

    def hard_rows(self, q, qdot):
        model = self.task.model
        M = pin.crba(model, self._dyn, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, self._dyn, q, qdot)
        self._M, self._h = M, h
        lim = self._lim
        if not lim.any():
            return None
        return HardRows(M[lim], -self.tau_max[lim] - h[lim], self.tau_max[lim] - h[lim])

    def torque(self, x):
        # Saturated like a real drive: whatever the QP's status (a relaxed or
        # fallback level can ask for more), no torque beyond its limit is applied.
        tau = self._M @ x + self._h
        return np.minimum(np.maximum(tau, -self.tau_max), self.tau_max)

    def _qddot(self, q, qdot, x, tau):
        if tau is None:  # the controller failed and commanded a brake, not a torque
            return x
        return pin.aba(self.task.model, self._aba, q, qdot, tau).copy()
