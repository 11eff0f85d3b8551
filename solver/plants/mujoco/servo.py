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
its coordinates are taken as zero in M qddot, and the welds carry it: the
motors' torques are the whole-body statics of the supported robot,
``tau = (M a + h)_joints - J_c,joints^T lambda`` with the welds' wrenches
``lambda`` the least-norm solution of ``J_c,base^T lambda = (M a + h)_base``
(the base needs no motor because the feet push it), not the free-floating
``h`` that would leave the legs' load to the servo's error.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ...native import extension, wanted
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
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self.base = np.array([m.jnt_dofadr[j] + i for j in free for i in range(6)], dtype=int)
        """the dofs of the floating bases (no motor)"""
        self.welds = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in system.welds] if len(self.base) else []
        self._jac = np.zeros((6 * len(self.welds), m.nv))
        jm = system.joints
        order = np.empty(m.nv, dtype=int)
        order[jm.dof1] = jm.v1
        self._same_order = not jm.special and len(jm.v1) == len(self.dof) == jm.nv and \
            np.array_equal(order[self.dof], np.arange(len(self.dof)))
        """the actuated MuJoCo dofs are Pinocchio's velocity coordinates 0..nv-1, in order"""
        self._ref = (np.zeros(len(self.dof)), np.zeros(len(self.dof)))
        """the persistent (q_ref, v_ref) of the contiguous path, which the compiled substep writes"""
        self.reset()

    def reset(self) -> None:
        """No reference yet: the next tick starts it at the measured joints."""
        self.q_ref = None
        self.v_ref = None

    def _to_mujoco(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The actuated coordinates' values of a Pinocchio velocity-like vector x (velocities, accelerations or
        generalized forces) at configuration q (x itself where they are Pinocchio's first coordinates in
        order: 1-DOF joints only, no base; read, never written)."""
        if self._same_order:
            return x
        self.system.joints.to_mujoco(q, x, self._qpos, self._qvel)
        return self._qvel[self.dof]

    def _bind(self, data: mujoco.MjData) -> None:
        """Views of ``data``'s arrays the substeps read and write (MuJoCo's arrays keep their memory for the
        life of the MjData): plain slices where the actuated coordinates are contiguous, so the hot loop
        makes no copies."""
        self._data = data
        qs, ds = _slice(self.qpos), _slice(self.dof)
        self._qa = data.qpos[qs] if isinstance(qs, slice) else None
        self._va = data.qvel[ds] if isinstance(ds, slice) else None
        self._bias = data.qfrc_bias[ds] if isinstance(ds, slice) else None
        self._ctrl = data.ctrl
        self._a_act = self._a[ds] if isinstance(ds, slice) else None
        self._Ma_act = self._Ma[ds] if isinstance(ds, slice) else None
        n = len(self.dof)
        self._lo, self._hi, self._t = np.zeros(n), np.zeros(n), np.zeros(n)
        self._law = None
        """the compiled substep (taskspec.solver.native's ServoLaw) on these views, when the extension is there"""
        if self._qa is not None and wanted()[0]:
            self._law = extension().ServoLaw(*self._ref, self._qa, self._va, self._a_act, self.h, self.kp,
                                                    self.kd, self.band)

    def tick(self, model: mujoco.MjModel, data: mujoco.MjData, command, q: np.ndarray) -> None:
        """Run the substeps of one control tick under ``command`` (q: the Pinocchio configuration at its start)."""
        act = self.dof
        mounts = self.system.mounts
        if command.order == 2 and command.tau is not None:
            data.ctrl[:] = self._to_mujoco(q, command.tau)
            for _ in range(self.system.substeps):
                if mounts:  # a compliant mount's full K: its spring force at this step's state
                    mujoco.mj_step1(model, data)
                    mounts.apply(data)
                    mujoco.mj_step2(model, data)
                else:
                    mujoco.mj_step(model, data)
            return
        if data is not getattr(self, "_data", None):
            self._bind(data)
        x = self._to_mujoco(q, command.x)
        if self._qa is not None and not self.welds:
            if self.q_ref is None:
                self.q_ref, self.v_ref = self._ref
                self.q_ref[:] = self._qa
                self.v_ref[:] = self._va
            return self._tick_contiguous(model, data, command.order, x)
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
            if self.welds:
                data.ctrl[:] = self._supported(model, data, a)
            else:
                mujoco.mj_mulM(model, data, Ma, a)
                data.ctrl[:] = Ma[act] + data.qfrc_bias[act]
            if mounts:
                mounts.apply(data)
            mujoco.mj_step2(model, data)

    def _tick_contiguous(self, model, data, order: int, x: np.ndarray) -> None:
        """The substeps of :meth:`tick` for a fixed base whose actuated coordinates are contiguous, in place on
        views and the persistent reference: the same arithmetic, operation by operation (so the same numbers),
        without the copies; each substep's servo law in one compiled call where the extension is there."""
        step1, step2, mulM = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_mulM
        law, Ma, a, Ma_act, bias, ctrl = self._law, self._Ma, self._a, self._Ma_act, self._bias, self._ctrl
        mounts = self.system.mounts
        if mounts:  # a compliant mount's spring force at each step's state, before its dynamics
            def step2(model, data, _step2=step2):
                mounts.apply(data)
                _step2(model, data)
        add = np.add
        if law is not None:
            for _ in range(self.system.substeps):
                step1(model, data)
                law.substep(x, order)
                mulM(model, data, Ma, a)
                add(Ma_act, bias, out=ctrl)
                step2(model, data)
            return
        h, kp, kd, band = self.h, self.kp, self.kd, self.band
        qa, va = self._qa, self._va
        a_act, lo, hi, t = self._a_act, self._lo, self._hi, self._t
        v_ref, q_ref = self.v_ref, self.q_ref
        mul, sub = np.multiply, np.subtract
        for _ in range(self.system.substeps):
            step1(model, data)
            if order == 1:
                v_ref[:] = x
            else:
                mul(x, h, out=t)
                add(v_ref, t, out=v_ref)
            mul(v_ref, h, out=t)
            add(q_ref, t, out=t)  # q_ref + v_ref h
            sub(qa, band, out=lo)
            add(qa, band, out=hi)
            np.minimum(np.maximum(t, lo, out=t), hi, out=q_ref)  # clip to the tracking band
            sub(q_ref, qa, out=t)
            mul(t, kp, out=a_act)  # kp (q_ref - q)
            sub(v_ref, va, out=t)
            mul(t, kd, out=t)
            if order == 1:
                add(a_act, t, out=a_act)
            else:
                add(x, a_act, out=a_act)
                add(a_act, t, out=a_act)  # qddot_cmd + kp (..) + kd (..)
            mulM(model, data, Ma, a)
            add(Ma_act, bias, out=ctrl)
            step2(model, data)

    def _supported(self, model, data, a: np.ndarray) -> np.ndarray:
        """The motors' torques for joint accelerations a[dof] when the welds hold the floating base: the base's
        acceleration the welds allow (J_c a = 0), the generalized force f = M a + h, the welds' wrenches lambda
        from the base's rows of f, and the joints' share of f less theirs (module docstring)."""
        J, base, act = self._jac, self.base, self.dof
        for k, b in enumerate(self.welds):
            mujoco.mj_jacBody(model, data, J[6 * k:6 * k + 3], J[6 * k + 3:6 * k + 6], b)
        a[base] = -np.linalg.lstsq(J[:, base], J[:, act] @ a[act], rcond=None)[0]
        f = self._Ma
        mujoco.mj_mulM(model, data, f, a)
        f += data.qfrc_bias
        lam = np.linalg.lstsq(J[:, base].T, f[base], rcond=None)[0]
        a[base] = 0.0
        return f[act] - J[:, act].T @ lam


def _slice(index: np.ndarray):
    """``index`` as a slice when it is a contiguous increasing range (a view instead of a copy), else itself."""
    index = np.asarray(index, dtype=int)
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


__all__ = ["Servo"]
