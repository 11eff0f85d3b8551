"""Acceleration-resolved control (paper IV.B, eqs. 16-20): the QP solves for
joint accelerations qddot [rad/s^2, m/s^2], integrated semi-implicitly:
``qdot <- qdot + qddot dt``, then ``q <- q (+) qdot dt``.

The laws need zdot = J_Z qdot and the drift Jdot_Z qdot; the drift is the
central difference of J_Z along q(s) = q (+) s qdot (the paper's remark (i)):

    Jdot_Z qdot ~ (J_Z(q (+) h qdot) - J_Z(q (+) -h qdot)) qdot / 2h,   h = 1e-5 s.

Variable bounds: |qddot| <= a_max with the next velocity inside the braking
bounds (see :mod:`taskspec.solver.control.limits`).

Gain check: the discrete second-order loop needs K_D dt < 1 and K_P dt^2 < 0.25
(constraints, phase overrides and the posture).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..kinematics import Kinematics
from ..limits import JointLimits
from .base import Mode, gain_settings, register_mode, second_order_issue


@register_mode
class AccelerationMode(Mode):
    name = "acceleration"
    order = 2
    logs = ("qddot",)

    DRIFT_STEP = 1e-5
    """[s] step of the central difference giving Jdot_Z qdot"""

    def __init__(self, task):
        super().__init__(task)
        self.limits = JointLimits(task)
        self._kin_fd = (Kinematics(task), Kinematics(task))
        self.zdot = np.zeros(task.n_rows)
        self.drift = np.zeros(task.n_rows)
        self.a_max = task.spec.control.acceleration_limit

    @classmethod
    def check_gains(cls, spec):
        dt = spec.control.dt
        out = super().check_gains(spec)
        for path, _, kp, kd in gain_settings(spec):
            issue = second_order_issue(path, kp, kd, dt)
            if issue is not None:
                out.append(issue)
        post = second_order_issue("posture.gain", spec.posture.gain, spec.posture.gain_d, dt)
        return out + ([post] if post else [])

    def sense(self, kin, q, qdot):
        self.zdot[:] = kin.J @ qdot
        h = self.DRIFT_STEP
        kp, km = self._kin_fd
        model = self.task.model
        kp.update(pin.integrate(model, q, qdot * h))
        km.update(pin.integrate(model, q, -qdot * h))
        self.drift[:] = (kp.J - km.J) @ qdot / (2 * h)

    def bounds(self, q, qdot):
        return self.limits.acceleration_bounds(q, qdot)

    def stop(self, q, qdot):
        return np.clip(-qdot / self.task.dt, -self.a_max, self.a_max)  # brake as hard as allowed

    def integrate(self, q, qdot, x, tau):
        qddot = self._qddot(q, qdot, x, tau)
        v = qdot + qddot * self.task.dt
        return pin.integrate(self.task.model, q, v * self.task.dt), v, qdot, qddot

    def _qddot(self, q, qdot, x, tau):
        return x
