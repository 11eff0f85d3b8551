"""The ``mujoco`` plant: the task on rigid-body physics.

The model is built from the task (:mod:`.model`): the robots with their
inertias, joint stops, torque limits and collision geometry, the objects
(solids collide, markers are seen by rays), each force constraint's surface
on a spring of its stiffness, friction per object, welds for a floating
base. The commands drive MuJoCo's motors through the robot's own servo
(:mod:`.servo`); the sensors read MuJoCo:

- a force sensor (the implicit one, or ``sensors[]`` of kind force): the
  normal force of each contact, with the sensor's noise, filter, rate and
  delay; with a ``frame``, the wrench of every contact on the robot below
  that frame instead (a :class:`~taskspec.solver.sensing.readings.Wrench`,
  which the controller resolves into its force rows);
- a distance sensor: ``mj_ray`` from its feature along its z axis against
  the world's objects (its ``targets`` only), with its noise;
- any other kind: its own model of the real world, with the robot where
  MuJoCo has it (a pose sensor: the poses of the bodies).

The real world (objects where their ``truth`` puts them, moving ones as
mocap bodies) and what only a simulation knows for the log (F_true: the
contact forces; z_true; the estimates' truth) come from the same
:class:`~taskspec.solver.plants.world.RealWorld` as the kinematic plant's.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ...compile.task import CompiledTask
from ...control.kinematics import Kinematics
from ...sensing.readings import Reading, Wrench
from ...tick.context import TickContext
from ..base import Plant, register_plant
from ..world import RealWorld
from .contacts import ContactPoint, ContactReader
from .model import build
from .objects import GROUP_WORLD
from .robots import quat_wxyz
from .servo import Servo
from .spec import MujocoPlantSpec

_RAY_GROUPS = np.array([1 if g == GROUP_WORLD else 0 for g in range(6)], dtype=np.uint8)


@register_plant
class MujocoPlant(Plant):
    """Rigid-body physics for a task (see the module docstring)."""

    name = "mujoco"
    spec = MujocoPlantSpec

    def __init__(self, task: CompiledTask, settings: MujocoPlantSpec | None = None):
        super().__init__(task, settings)
        self.system = build(task, self.settings)
        self.model = self.system.model
        """the MuJoCo model (``mujoco.MjModel``)"""
        self.data = mujoco.MjData(self.model)
        """its state (``mujoco.MjData``)"""
        self.world = RealWorld(task)
        self.kin = Kinematics(task)
        self.servo = Servo(self.system, self.settings)
        self.contacts = ContactReader(self.system)
        self.F_true = np.zeros(task.n_force)
        """[N] the contact force of every force row at the last readings"""
        self._targets = {}
        self._frames = {}
        for s in self.world.sensors:
            if s.kind == "distance":
                self._targets[s.index] = {mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM,
                                                            f"object:{task.spec.objects[j].name}") for j in s.targets}
            if s.spec.measures_force and getattr(s.spec, "frame", None):
                self._frames[s.index] = s.spec.frame
        self._ctx = TickContext(0, 0.0, task.q0, np.zeros(task.nv))
        self._needs_kin = self.world.needed or bool(self._frames) or any(s.kind != "force" for s in self.world.sensors)
        """whether the readings need the robot's kinematics (feature poses): not for contact forces alone"""
        self.reset()

    # ------------------------------------------------------------------ state

    def reset(self, q: np.ndarray | None = None) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q = self.task.q0 if q is None else q
        self.system.joints.to_mujoco(q, np.zeros(self.task.nv), d.qpos, d.qvel)
        d.qpos[self.system.spring_qpos] = 0.0
        self.n = 0
        self._move_mocap(0.0)
        mujoco.mj_forward(m, d)
        self.world.reset()
        self.servo.reset()
        self._state = None

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = self._now()
        return q.copy(), v.copy()

    def _now(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qdot) now, the plant's own arrays (converted from MuJoCo once per tick): read, never written."""
        if self._state is None or self._state[0] != self.n:
            self._state = (self.n, *self.system.joints.from_mujoco(self.data.qpos, self.data.qvel))
        return self._state[1], self._state[2]

    @property
    def t(self) -> float:
        return self.n * self.task.dt

    # ------------------------------------------------------------------ sensing

    def readings(self) -> dict:
        dt = self.task.dt
        out = {}
        for s, taken, y in self._sample():
            frame = self._frames.get(s.index)
            if frame is not None:
                force, torque = self.wrench(frame)
                out[s.name] = Wrench(force, torque, frame, self.n * dt)
            else:
                out[s.name] = Reading(y, taken * dt)
        return out

    def samples(self) -> dict[int, tuple[int, np.ndarray]] | None:
        """This tick's readings as a controller in the same process takes them, ``{sensor index: (tick
        taken, value)}``, handed over without the checks a loop's :meth:`readings` get (what
        ``Controller.finish`` does with the kinematic plant's samples); None when a reading needs those
        checks (a wrench to resolve into force rows, a value its kind may refuse): :meth:`readings`
        then, for this tick."""
        if self._frames:
            return None
        out = {}
        for s, taken, y in self._sample():
            # one dot product tells finite from not (a sum of squares past 1e308 also takes the checked path)
            if not math.isfinite(np.dot(y, y)) and not (s.no_return and np.isfinite(y[~np.isnan(y)]).all()):
                return None  # as SensorModel.accept would refuse it: the checked path flags the tick
            out[s.index] = (taken, y)
        return out

    def _sample(self) -> list[tuple]:
        """(sensor, tick taken, value) of every sample delivered now; F_true of every force row."""
        q, v = self._now()
        kin, world, n, dt = self.kin, self.world, self.n, self.task.dt
        if self._needs_kin:
            kin.update(q)
        ctx = self._ctx  # one context for the simulated sensors, refilled every tick
        ctx.n, ctx.t, ctx.q, ctx.qdot, ctx.kin = n, n * dt, q, v, kin
        ctx.F_true = self.F_true = self.contacts.row_forces(self.data)
        view = None
        if world.needed:
            view = world.view = world.real_view(kin, ctx.t)
            ctx.real = view
            if world.true_plans is not None:
                world.true_plans.evaluate(view.R, view.p, world.z_real)
        else:
            world.view = None
        out = []
        for s in world.sensors:
            clean = self._ray(s, kin) if s.index in self._targets and n % s.period == 0 else None
            got = s.tick(n, view, ctx, clean)
            if got is not None:
                out.append((s, *got))
        return out

    def _ray(self, s, kin) -> np.ndarray:
        """A distance sensor's noise-free range by ``mj_ray``: from its feature along its z axis, the first of its
        targets within its range (NaN: none)."""
        m, d = self.model, self.data
        o, u = kin.p[s.feature].copy(), kin.R[s.feature][:, 2].copy()
        geomid = np.zeros(1, dtype=np.int32)
        travelled = 0.0
        for _ in range(8):  # past markers that are not its targets
            t = mujoco.mj_ray(m, d, o, u, _RAY_GROUPS, 1, -1, geomid)
            if t < 0:
                return np.array([math.nan])
            travelled += t
            if int(geomid[0]) in self._targets[s.index]:
                return np.array([travelled if s.in_range(travelled) else math.nan])
            o = o + (t + 1e-6) * u
            travelled += 1e-6
        return np.array([math.nan])

    def wrench(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """(force [N], torque [N m]) of the contacts on the robot below ``frame`` (a feature or a robot frame), about
        its origin, in its axes: what a force/torque sensor there reads."""
        task, kin = self.task, self.kin
        i = task.feature_index.get(frame)
        if i is not None:
            R, p, joint = kin.R[i], kin.p[i], task.features[i].joint
        else:
            f = task.model.frames[task.model.getFrameId(frame)]
            joint = f.parentJoint
            M = kin.data.oMi[joint] * f.placement
            R, p = M.rotation, M.translation
        return self.contacts.wrench(self.data, int(self.system.robot_bodies[joint]), R, p)

    def contact_points(self) -> list[ContactPoint]:
        """Every active contact now: point, force on the robot side, the two geoms (for viewers)."""
        return self.contacts.points(self.data)

    # ------------------------------------------------------------------ the command

    def apply(self, command, dt: float) -> None:
        if abs(dt - self.task.dt) > 1e-12:
            raise ValueError(f"the mujoco plant steps at the task's control.dt = {self.task.dt:g} s, not {dt:g} s")
        q, _ = self._now()
        self.servo.tick(self.model, self.data, command, q)
        self.n += 1
        self._move_mocap(self.n * self.task.dt)

    def _move_mocap(self, t: float) -> None:
        if not self.system.mocap:
            return
        world = self.world.truth.world(t, None)
        for k, j in self.system.mocap:
            R, p = world.objects[j]
            self.data.mocap_pos[k] = p
            self.data.mocap_quat[k] = quat_wxyz(R)


__all__ = ["MujocoPlant"]
