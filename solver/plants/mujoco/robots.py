"""The robots of a task as MuJoCo bodies, built from the task's own Pinocchio
model rather than from the URDF a second time: one body per Pinocchio joint
(its placement, mass, centre of mass and rotational inertia), the joint in
it (hinge, slide, free, or slide-slide-hinge for a planar base) with its
position limits as joint stops, its damping, dry friction and armature, a
motor per actuated degree of freedom with the URDF effort limit as its
range, and the URDFs' collision geometry (boxes, spheres, cylinders,
capsules; meshes from the vertices Pinocchio loaded, which MuJoCo turns into
their convex hulls). Locked joints, mounts on another robot, free-flyer and
planar bases are then exactly those of the controller's model.

:class:`JointMap` converts configurations and velocities between the two:
Pinocchio's free-flyer is (p, quaternion x y z w) with velocities in the
body frame, MuJoCo's free joint (p, quaternion w x y z) with the linear
velocity in the world frame; a planar base is (x, y, cos, sin) against
(x, y, angle), a continuous joint (cos, sin) against an angle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import mujoco
import numpy as np
import pinocchio as pin

from ...spec.errors import Issue, TaskError

GROUP_ROBOT = 1
"""geom group of the robots' collision geometry (rays do not see it)"""
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 2
"""robots collide with solids (contype 2, conaffinity 1), not with themselves nor with each other"""

_HINGE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_SLIDE = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_CONTINUOUS = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}
_MIN_MASS = 1e-5
"""[kg] a massless Pinocchio body gets this (MuJoCo needs mass on every moving body)"""


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


@dataclass
class JointMap:
    """Index maps between the Pinocchio configuration (q, v) and MuJoCo's (qpos, qvel)."""

    nq: int
    nv: int
    q1: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """Pinocchio q index of every 1-DOF joint (hinge, slide)"""
    v1: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    qpos1: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    dof1: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    special: list = field(default_factory=list)
    """(kind, pin idx_q, pin idx_v, mujoco qpos address, mujoco dof address) of the others"""

    def to_mujoco(self, q: np.ndarray, v: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Write the Pinocchio state (q, v) into MuJoCo's qpos and qvel (in place)."""
        qpos[self.qpos1] = q[self.q1]
        qvel[self.dof1] = v[self.v1]
        for kind, iq, iv, a, d in self.special:
            if kind == "free":
                R = pin.Quaternion(q[iq + 6], q[iq + 3], q[iq + 4], q[iq + 5]).normalized().matrix()
                qpos[a:a + 3] = q[iq:iq + 3]
                qpos[a + 3:a + 7] = (q[iq + 6], q[iq + 3], q[iq + 4], q[iq + 5])
                qvel[d:d + 3] = R @ v[iv:iv + 3]
                qvel[d + 3:d + 6] = v[iv + 3:iv + 6]
            elif kind == "planar":
                c, s = q[iq + 2], q[iq + 3]
                qpos[a:a + 3] = (q[iq], q[iq + 1], np.arctan2(s, c))
                qvel[d:d + 3] = (c * v[iv] - s * v[iv + 1], s * v[iv] + c * v[iv + 1], v[iv + 2])
            else:  # continuous
                qpos[a] = np.arctan2(q[iq + 1], q[iq])
                qvel[d] = v[iv]

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The Pinocchio state (q, v) of MuJoCo's qpos and qvel (new arrays)."""
        q, v = np.zeros(self.nq), np.zeros(self.nv)
        q[self.q1] = qpos[self.qpos1]
        v[self.v1] = qvel[self.dof1]
        for kind, iq, iv, a, d in self.special:
            if kind == "free":
                w, x, y, z = qpos[a + 3:a + 7]
                n = np.sqrt(w * w + x * x + y * y + z * z)
                q[iq:iq + 3] = qpos[a:a + 3]
                q[iq + 3:iq + 7] = (x / n, y / n, z / n, w / n)
                R = pin.Quaternion(w / n, x / n, y / n, z / n).matrix()
                v[iv:iv + 3] = R.T @ qvel[d:d + 3]
                v[iv + 3:iv + 6] = qvel[d + 3:d + 6]
            elif kind == "planar":
                th = qpos[a + 2]
                c, s = np.cos(th), np.sin(th)
                q[iq:iq + 4] = (qpos[a], qpos[a + 1], c, s)
                v[iv:iv + 3] = (c * qvel[d] + s * qvel[d + 1], -s * qvel[d] + c * qvel[d + 1], qvel[d + 2])
            else:
                q[iq:iq + 2] = (np.cos(qpos[a]), np.sin(qpos[a]))
                v[iv] = qvel[d]
        return q, v


def _axis(model: pin.Model, j: int) -> tuple[bool, np.ndarray]:
    """(revolute, unit axis in the joint frame) of a 1-DOF joint, from its motion subspace."""
    jm = model.joints[j]
    jd = jm.createData()
    jm.calc(jd, pin.neutral(model))
    S = np.asarray(jd.S).reshape(6, -1)[:, 0]
    lin, ang = S[:3], S[3:]
    if np.linalg.norm(ang) > 1e-9:
        return True, ang / np.linalg.norm(ang)
    return False, lin / np.linalg.norm(lin)


def _body(parent, name: str, M: pin.SE3, inertia: pin.Inertia):
    b = parent.add_body(name=name, pos=M.translation, quat=quat_wxyz(M.rotation))
    m = max(float(inertia.mass), _MIN_MASS)
    I = np.asarray(inertia.inertia, dtype=float)
    I = 0.5 * (I + I.T) + np.eye(3) * max(1e-9, 1e-6 * m * 1e-2)
    b.explicitinertial = True
    b.mass = m
    b.ipos = np.asarray(inertia.lever, dtype=float)
    b.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    return b


def _limits(model: pin.Model, iq: int) -> tuple[float, float] | None:
    lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 1e6 or hi <= lo:
        return None
    return lo, hi


def add_robots(spec: mujoco.MjSpec, model: pin.Model, limit_solref: tuple[float, float]) -> dict:
    """Add every joint of ``model`` to ``spec`` (see the module docstring): {pin joint id: its body},
    with body 0 the world. TaskError names a joint type MuJoCo has no equivalent of."""
    bodies = {0: spec.worldbody}
    for j in range(1, model.njoints):
        jm, name = model.joints[j], model.names[j]
        kind = jm.shortname()
        b = bodies[j] = _body(bodies[model.parents[j]], name, model.jointPlacements[j], model.inertias[j])
        iq, iv = jm.idx_q, jm.idx_v
        common = dict(damping=float(model.damping[iv]) if jm.nv == 1 else 0.0,
                      armature=float(model.armature[iv]) if jm.nv == 1 else 0.0,
                      frictionloss=float(model.friction[iv]) if jm.nv == 1 else 0.0)
        if kind in _HINGE or kind in _SLIDE:
            revolute, axis = _axis(model, j)
            jt = b.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE if revolute else mujoco.mjtJoint.mjJNT_SLIDE,
                             axis=axis, **common)
            lim = _limits(model, iq)
            if lim is not None:
                jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                jt.range = lim
                jt.solref_limit = limit_solref
        elif kind in _CONTINUOUS:
            _, axis = _axis(model, j)
            b.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, **common)
        elif kind == "JointModelFreeFlyer":
            b.add_freejoint(name=name)
        elif kind == "JointModelPlanar":
            for k, (t, axis) in enumerate([(mujoco.mjtJoint.mjJNT_SLIDE, (1, 0, 0)), (mujoco.mjtJoint.mjJNT_SLIDE, (0, 1, 0)),
                                           (mujoco.mjtJoint.mjJNT_HINGE, (0, 0, 1))]):
                b.add_joint(name=f"{name}#{k}", type=t, axis=axis)
        else:
            raise TaskError([Issue("robots", f"joint '{name}' is a {kind}: the MuJoCo plant has no equivalent "
                                             "(hinge, slide, continuous, free-flyer and planar joints are supported)")])
    return bodies


def add_actuators(spec: mujoco.MjSpec, model: pin.Model) -> list[tuple[str, int, float]]:
    """A motor on every degree of freedom a Pinocchio joint actuates (not a free-flyer's): (MuJoCo joint name,
    Pinocchio v index, effort limit [N m, N], inf if none)."""
    out = []
    for j in range(1, model.njoints):
        jm, name = model.joints[j], model.names[j]
        kind = jm.shortname()
        if kind == "JointModelFreeFlyer":
            continue
        names = [f"{name}#{k}" for k in range(3)] if kind == "JointModelPlanar" else [name]
        for k, jn in enumerate(names):
            iv = jm.idx_v + k
            limit = float(model.effortLimit[iv])
            limit = limit if np.isfinite(limit) and limit > 0 else np.inf
            a = spec.add_actuator(name=jn, target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            if np.isfinite(limit):
                a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                a.ctrlrange = (-limit, limit)
            out.append((jn, iv, limit))
    return out


def add_collision_geometry(spec: mujoco.MjSpec, bodies: dict, geometry: pin.GeometryModel, robot_names: list[str]
                           ) -> list[str]:
    """The robots' collision objects as geoms of their joints' bodies (names kept). TaskError names a robot
    without any collision geometry, or an object of a shape MuJoCo cannot take."""
    have = {g.name.partition("/")[0] for g in geometry.geometryObjects}
    missing = [r for r in robot_names if r not in have]
    if missing:
        raise TaskError([Issue(f"robots[{robot_names.index(r)}].source",
                               f"robot '{r}' has no collision geometry (no <collision> in its URDF): the MuJoCo plant "
                               "needs it") for r in missing])
    names = []
    for i, g in enumerate(geometry.geometryObjects):
        shape = g.geometry
        kw = dict(name=g.name, pos=g.placement.translation, quat=quat_wxyz(g.placement.rotation), group=GROUP_ROBOT,
                  contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY, friction=(0.0, 0.0, 0.0))
        if isinstance(shape, coal.Box):
            geom = dict(type=mujoco.mjtGeom.mjGEOM_BOX, size=np.asarray(shape.halfSide, dtype=float))
        elif isinstance(shape, coal.Sphere):
            geom = dict(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(shape.radius, 0, 0))
        elif isinstance(shape, coal.Cylinder):
            geom = dict(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(shape.radius, shape.halfLength, 0))
        elif isinstance(shape, coal.Capsule):
            geom = dict(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=(shape.radius, shape.halfLength, 0))
        elif hasattr(shape, "vertices") and hasattr(shape, "num_vertices"):
            v = np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
            if len(v) < 4:
                continue
            mesh = f"{g.name}#mesh"
            spec.add_mesh(name=mesh, uservert=v.reshape(-1).tolist())
            geom = dict(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh)
        else:
            raise TaskError([Issue("robots", f"collision object '{g.name}' is a {type(shape).__name__}: the MuJoCo "
                                             "plant takes boxes, spheres, cylinders, capsules and meshes")])
        bodies[g.parentJoint].add_geom(**kw, **geom)
        names.append(g.name)
    return names


def joint_map(mj: mujoco.MjModel, model: pin.Model) -> JointMap:
    """The index maps of a compiled MuJoCo model built by :func:`add_robots` from ``model``."""
    jm = JointMap(model.nq, model.nv)
    q1, v1, a1, d1 = [], [], [], []
    for j in range(1, model.njoints):
        pj, name = model.joints[j], model.names[j]
        kind = pj.shortname()
        first = f"{name}#0" if kind == "JointModelPlanar" else name
        mjid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, first)
        a, d = int(mj.jnt_qposadr[mjid]), int(mj.jnt_dofadr[mjid])
        if kind in _HINGE or kind in _SLIDE:
            q1.append(pj.idx_q), v1.append(pj.idx_v), a1.append(a), d1.append(d)
        else:
            jm.special.append(("free" if kind == "JointModelFreeFlyer" else "planar" if kind == "JointModelPlanar"
                               else "continuous", pj.idx_q, pj.idx_v, a, d))
    jm.q1, jm.v1 = np.array(q1, dtype=int), np.array(v1, dtype=int)
    jm.qpos1, jm.dof1 = np.array(a1, dtype=int), np.array(d1, dtype=int)
    return jm


__all__ = ["GROUP_ROBOT", "JointMap", "ROBOT_CONAFFINITY", "ROBOT_CONTYPE", "add_actuators", "add_collision_geometry",
           "add_robots", "joint_map", "quat_wxyz"]
