"""Compliant contacts (kind 'compliant', :mod:`taskspec.solver.compile.compliance`) as real physics: the
tool sits on a compliant mount, the contact is rigid.

Per compliant constraint (its mount the real one, a 6 x 6 K at f2, ``force.frame`` 'f2'):

- the **mount**: a body of its own at f2's undeformed pose, the child of the robot body that carries f2,
  on three slide and three hinge joints along and about f2's axes through its origin (joint coordinates
  q_m = (dp, dtheta): to first order the deformation of :mod:`.compliance`, in f2's axes). Its
  stiffness is the full K, as the generalised force ``-K q_m`` set before every physics step (MuJoCo's
  joint springs are diagonal); each joint has the damping ``2 zeta sqrt(K_ii m_ii)`` (implicit in
  ``implicitfast``; zeta the plant's ``surface_damping``). The mount carries the objects below f2's object
  (the peg's geometry) and the plant's ``surface_mass`` as the tool's mass, its weight compensated (the
  mount's rest pose is the unloaded one, as the model's).
- the **end**: probes (spheres of ``probe_radius``) on the mount in f2's x-y plane, one at f2's origin for
  a point contact (coords ``z``), four on a circle for a flat end held flush (coords ``z, beta, gamma``:
  the radius of f2's object if it is a cylinder, else 1 cm);
- the **face**: a rigid box whose top is f1's x-y plane at the contact's offset, in the world; probes and
  face touch through explicit contact pairs (the friction of the two objects, ``contact_timeconst``).

The force rows read MuJoCo: F = -sign T_c^T w, w the face's wrench on the tool (about its real origin, in
f1's axes) and T_c the columns of the chart's inverse rate map for the constraint's coordinates (the
contact's wrench basis, :mod:`.compliance`): the normal force and the moments about the face's axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ...compile.task import CompiledTask
from ...spec.errors import Issue, TaskError
from .robots import quat_wxyz
from .surfaces import CONTACT_SOLIMP, GROUP_PROBE, GROUP_SURFACE, THICKNESS

_FLAT = ("z", "beta", "gamma")
_POINT = ("z",)
_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass
class MountRow:
    """One compliant contact's mount in the MuJoCo model."""

    constraint: str
    force_slice: slice
    body: str
    joints: list[str]
    probes: list[str]
    face: str
    K: np.ndarray
    f1: int
    sign: float
    chart: object
    sel: np.ndarray
    dof: np.ndarray | None = None
    """MuJoCo dof addresses of the six joints (set after compiling)"""
    qpos: np.ndarray | None = None
    body_id: int = -1
    probe_ids: frozenset = frozenset()
    face_id: int = -1


def _refuse(path: str, c, why: str) -> None:
    raise TaskError([Issue(path, f"compliant contact '{c.name}': {why}")])


def add_mounts(spec: mujoco.MjSpec, task: CompiledTask, bodies: dict, settings, friction) -> tuple[list[MountRow], dict]:
    """Every compliant contact's mount, probes and face (see the module docstring). Returns the mounts and
    ``{object index: (mount body, its pose in the robot joint's frame)}`` for the objects the mounts carry.
    TaskError names what the MuJoCo plant cannot build."""
    names = {c.name: i for i, c in enumerate(task.spec.constraints)}
    objects = {o.name: j for j, o in enumerate(task.spec.objects)}
    feat_spec = {f.name: f for f in task.spec.features}
    rho, m, zeta = settings.probe_radius, settings.surface_mass, settings.surface_damping
    out, carried = [], {}
    for c in task.constraints:
        if c.mount_real is None:
            continue
        path = f"constraints[{names[c.name]}]"
        mount = c.mount_real
        if mount.frame != "f2":
            _refuse(f"{path}.force.frame", c, "the MuJoCo plant builds a mount from its 6 x 6 stiffness at f2 "
                                              "(force.frame 'f2'); a block in the coordinates has no mount geometry")
        coords = tuple(c.coords)
        if c.chart.name != "pose" or coords not in (_FLAT, _POINT):
            _refuse(f"{path}.coords", c, "the MuJoCo plant builds a point contact (pose chart, coords ['z']) or a flat "
                                         f"end held flush (['z', 'beta', 'gamma']), got {c.chart.name} {list(coords)}")
        f1, f2 = task.features[c.f1], task.features[c.f2]
        if f1.joint != 0 or f2.joint == 0:
            _refuse(f"{path}.f1", c, "the MuJoCo plant builds a face fixed in the world (f1) touched by a tool on a "
                                     "robot (f2)")
        base = f"mount:{c.name}"
        body = bodies[f2.joint].add_body(name=base, pos=f2.p_off, quat=quat_wxyz(f2.R_off))
        r_g = 0.02  # [m] the tool's radius of gyration about f2's origin
        body.explicitinertial = True
        body.mass, body.ipos = m, (0.0, 0.0, 0.0)
        body.fullinertia = [m * r_g * r_g] * 3 + [0.0, 0.0, 0.0]
        body.gravcomp = 1.0  # the mount's rest pose carries the tool's weight: K q_m is the contact's wrench alone
        K = mount.K
        joints = []
        for a, axis in enumerate(_AXES * 2):
            jn = f"{base}#{'slide' if a < 3 else 'hinge'}{'xyz'[a % 3]}"
            inertia = m if a < 3 else m * r_g * r_g
            body.add_joint(name=jn, type=mujoco.mjtJoint.mjJNT_SLIDE if a < 3 else mujoco.mjtJoint.mjJNT_HINGE,
                           axis=axis, damping=2.0 * zeta * math.sqrt(K[a, a] * inertia))
            joints.append(jn)
        # the objects at and below f2's object ride on the mount (their geometry is the tool's)
        tool = objects[feat_spec[task.features[c.f2].name].object]
        below = {tool}
        for j, o in enumerate(task.spec.objects):
            if o.parent in {task.spec.objects[b].name for b in below}:
                below.add(j)
        carried.update({j: (body, f2.p_off, f2.R_off) for j in below})
        shape = task.spec.objects[tool].shape
        spread = float(shape.radius) if coords == _FLAT and getattr(shape, "type", "") == "cylinder" else 0.01
        points = [(0.0, 0.0)] if coords == _POINT else [(spread, 0.0), (0.0, spread), (-spread, 0.0), (0.0, -spread)]
        probes = []
        for k, (x, y) in enumerate(points):
            pn = f"probe:{c.name}#{k}"
            body.add_geom(name=pn, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(rho, 0, 0), pos=(x, y, rho),
                          group=GROUP_PROBE, contype=0, conaffinity=0, rgba=(0.9, 0.3, 0.2, 1.0))
            probes.append(pn)
        face = f"face:{c.name}"
        offset = float(np.asarray(c.offset).reshape(-1)[0])
        L = settings.surface_extent
        spec.worldbody.add_geom(name=face, type=mujoco.mjtGeom.mjGEOM_BOX, size=(L, L, THICKNESS / 2),
                                pos=f1.p_off + f1.R_off @ np.array([0.0, 0.0, offset - THICKNESS / 2]),
                                quat=quat_wxyz(f1.R_off), group=GROUP_SURFACE, contype=0, conaffinity=0,
                                rgba=(0.5, 0.6, 0.8, 0.6))
        mu = friction(c)
        stiff = 2.0 * float(spec.option.timestep)  # as rigid as MuJoCo's soft contacts go: the mount is the compliance
        for pn in probes:
            spec.add_pair(name=f"{face}|{pn}", geomname1=face, geomname2=pn, condim=3,
                          friction=(mu, mu, 0.005, 1e-4, 1e-4), solref=(stiff, 1.0), solimp=CONTACT_SOLIMP)
        out.append(MountRow(c.name, c.force_slice, base, joints, probes, face, np.array(K, dtype=float), c.f1,
                            float(mount.sign), c.chart, np.asarray(c.sel, dtype=int)))
        if c.sign[0] != -1.0:
            _refuse(f"{path}.force.sign", c, "the MuJoCo plant builds the face below the tool (force.sign -1)")
    return out, carried


class Mounts:
    """The mounts of a compiled MuJoCo model: their stiffness before each step, their force rows after it."""

    def __init__(self, model: mujoco.MjModel, rows: list[MountRow], task: CompiledTask):
        self.rows = rows
        self._f6 = np.zeros(6)
        for r in rows:
            jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in r.joints]
            r.dof = np.array([model.jnt_dofadr[j] for j in jid], dtype=int)
            r.qpos = np.array([model.jnt_qposadr[j] for j in jid], dtype=int)
            r.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, r.body)
            r.probe_ids = frozenset(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in r.probes)
            r.face_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, r.face)
        self._f1 = {r.constraint: (task.features[r.f1].R_off, task.features[r.f1].p_off) for r in rows}
        self._model = model

    def __bool__(self) -> bool:
        return bool(self.rows)

    def apply(self, data: mujoco.MjData) -> None:
        """The mounts' springs, -K q_m, as applied generalised forces (call before each step's dynamics)."""
        for r in self.rows:
            data.qfrc_applied[r.dof] = -(r.K @ data.qpos[r.qpos])

    def forces(self, data: mujoco.MjData, F: np.ndarray) -> None:
        """Write each compliant contact's force rows into F: -sign T_c^T w (see the module docstring)."""
        m = self._model
        for r in self.rows:
            R1, p1 = self._f1[r.constraint]
            p2, R2 = data.xpos[r.body_id].copy(), data.xmat[r.body_id].reshape(3, 3).copy()
            f_sum, t_sum = np.zeros(3), np.zeros(3)
            for i in range(data.ncon):
                con = data.contact[i]
                g1, g2 = int(con.geom1), int(con.geom2)
                if r.face_id not in (g1, g2) or not (g1 in r.probe_ids or g2 in r.probe_ids):
                    continue
                mujoco.mj_contactForce(m, data, i, self._f6)
                f = np.asarray(con.frame).reshape(3, 3).T @ self._f6[:3]  # geom1 on geom2
                if g1 in r.probe_ids:
                    f = -f  # the face's force on the probe
                f_sum += f
                t_sum += np.cross(np.asarray(con.pos) - p2, f)
            w1 = np.concatenate([R1.T @ f_sum, R1.T @ t_sum])
            _, Dp, Dw, _ = r.chart.local(R1.T @ (p2 - p1), R1.T @ R2)
            T = np.linalg.inv(np.hstack([Dp, Dw]))
            F[r.force_slice] = -r.sign * (T[:, r.sel].T @ w1)


__all__ = ["MountRow", "Mounts", "add_mounts"]
