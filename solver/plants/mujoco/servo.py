"""How the controller's command drives MuJoCo's motors: the robot's own
joint servo, run at every physics step h.

- torque mode: the command's tau [N m, N] goes to the motors as it is, held
  over the tick (the motors clamp it at the URDF effort limits);
- velocity mode: a computed-torque servo around a reference that integrates
  the commanded joint velocities, ``q_ref <- q_ref + qdot_cmd h``:
  ``tau = M (kp (q_ref - q) + kd (qdot_cmd - qdot)) + h(q, qdot)``;
- acceleration mode: the same around the integrated commanded accelerations,
  ``qdot_ref <- qdot_ref + qddot_cmd h``, ``q_ref <- q_ref + qdot_ref h``,
  with ``qddot_cmd`` as feedforward.

M and h(q, qdot) (Coriolis, centrifugal, gravity) are MuJoCo's own at the
step's state (``mj_step1``), the gains kp [1/s^2], kd [1/s] the plant's
settings (ζ = kd / (2 sqrt(kp)): 1 by default, ω = 60 rad/s). The
reference is kept within ``tracking_limit`` of the measured joint, so a
joint held at a stop or by a contact does not wind up a torque that would
throw it when released. A floating base has no motor: the accelerations of
its coordinates are taken as zero in M qddot (the welds carry it).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .model import MujocoSystem
from .spec import MujocoPlantSpec


class Servo:
    """The inner loop of one MuJoCo plant (see the module docstring)."""

    def __init__(self, system: MujocoSystem, settings: MujocoPlantSpec):
        self.system = system
        m = system.model
        self.kp, self.kd, self.band = settings.servo_kp, settings.servo_kd, settings.tracking_limit
        self.h = float(m.opt.timestep)
        jid = m.actuator_trnid[:, 0]
        self.qpos = np.array([m.jnt_qposadr[j] for j in jid], dtype=int)
        self.dof = system.act_dof
        self._a = np.zeros(m.nv)
        self._Ma = np.zeros(m.nv)
        self._qpos = np.zeros(m.nq)
        self._qvel = np.zeros(m.nv)
        self.reset()

    def reset(self) -> None:
        """No reference yet: the next tick starts it at the measured joints."""
        self.q_ref = None
        self.v_ref = None

    def _to_mujoco(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The actuated coordinates' values of a Pinocchio velocity-like vector x (velocities, accelerations or
        generalized forces) at configuration q."""
        self.system.joints.to_mujoco(q, x, self._qpos, self._qvel)
        return self._qvel[self.dof]

    def tick(self, model: mujoco.MjModel, data: mujoco.MjData, command, q: np.ndarray) -> None:
        """Run the substeps of one control tick under ``command`` (q: the Pinocchio configuration at its start)."""
        act = self.dof
        if command.order == 2 and command.tau is not None:
            data.ctrl[:] = self._to_mujoco(q, command.tau)
            for _ in range(self.system.substeps):
                mujoco.mj_step(model, data)
            return
        x = self._to_mujoco(q, command.x)
        if self.q_ref is None:
            self.q_ref = data.qpos[self.qpos].copy()
            self.v_ref = data.qvel[act].copy()
        h, kp, kd, band = self.h, self.kp, self.kd, self.band
        a, Ma = self._a, self._Ma
        for _ in range(self.system.substeps):
            mujoco.mj_step1(model, data)
            qa, va = data.qpos[self.qpos], data.qvel[act]
            if command.order == 1:
                self.v_ref = x
                ff = 0.0
            else:
                self.v_ref = self.v_ref + x * h
                ff = x
            self.q_ref = np.clip(self.q_ref + self.v_ref * h, qa - band, qa + band)
            a[act] = ff + kp * (self.q_ref - qa) + kd * (self.v_ref - va)
            mujoco.mj_mulM(model, data, Ma, a)
            data.ctrl[:] = Ma[act] + data.qfrc_bias[act]
            mujoco.mj_step2(model, data)


__all__ = ["Servo"]
