"""What a client (the GUI) asks the core about robots and frames.

Pure functions of a robot spec or a compiled task: the 1-DOF joints of a
robot with slider-ready limits, the frame names of a compiled model, and
the world placement of named frames at a configuration (where the GUI puts
a robot's meshes and the objects fixed to its links), and what a running
simulation's last tick was held back by (which joint limit binds, which
constraint sits at a singular point of its chart). Nothing here is used by
the control tick.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from ..compile.task import CompiledTask
from ..spec.errors import Issue, TaskError
from ..control.hierarchy import solve_raw
from ..compile.robots import build_system, joint_limits
from ..compile.robots.catalog import CATALOG, ERD_PREFIX
from ..spec.task import RobotSpec

SLIDER_FALLBACK = (-math.pi, math.pi)
"""[rad, m] the range offered for a joint without usable position limits
(continuous joints, URDFs without or with absurd limits)"""
SLIDER_MAX = 1e3
"""limits beyond +-SLIDER_MAX are not usable as a slider's range"""


@dataclass(frozen=True)
class JointInfo:
    """One 1-DOF joint of a robot (revolute, prismatic or continuous)."""

    name: str
    """joint name inside the robot (no '<robot>/' prefix), as initial_q and locked_joints use"""
    lower: float
    """[rad, m] finite lower end of its range (:data:`SLIDER_FALLBACK` if unlimited)"""
    upper: float
    default: float
    """initial position without initial_q: neutral or the SRDF reference
    (a continuous joint's angle atan2(sin, cos))"""


def robot_joints(robot: RobotSpec) -> list[JointInfo]:
    """The 1-DOF joints of ``robot`` *before* locking (locking is one of the
    choices a GUI offers), in model order, with finite limits and default
    positions; [] if the robot cannot be loaded.

    Limits are the model's as :func:`joint_limits` cleans them; where that
    leaves no finite range (or one beyond +-:data:`SLIDER_MAX`) the range is
    :data:`SLIDER_FALLBACK`. The model comes from :func:`build_system`'s cache."""
    probe = RobotSpec(name="probe", source=robot.source, base=robot.base, reference=robot.reference)
    try:
        system = build_system([probe])
    except TaskError:
        return []
    model, q0 = system.model, system.q0
    lo_v, hi_v, _, _ = joint_limits(model)
    out = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nv != 1:
            continue
        name = model.names[j].split("/", 1)[1]
        lo, hi = float(lo_v[jm.idx_v]), float(hi_v[jm.idx_v])
        if not (math.isfinite(lo) and math.isfinite(hi)) or abs(lo) > SLIDER_MAX or abs(hi) > SLIDER_MAX:
            lo, hi = SLIDER_FALLBACK
        if jm.nq == 1:
            default = float(q0[jm.idx_q])
        else:  # continuous joint stored as (cos, sin)
            default = math.atan2(float(q0[jm.idx_q + 1]), float(q0[jm.idx_q]))
        out.append(JointInfo(name, lo, hi, default))
    return out


def robot_frames(task: CompiledTask, robots: Iterable[str] | None = None) -> list[str]:
    """'<robot>/<frame>' names of the compiled model, in model order (of the
    given robots only, if ``robots`` is given). Features' own frames
    ('feature:<name>') are not robot frames and are left out."""
    wanted = None if robots is None else set(robots)
    out = []
    for f in task.model.frames:
        robot, sep, _ = f.name.partition("/")
        if sep and ":" not in robot and (wanted is None or robot in wanted):
            out.append(f.name)
    return out


def frame_placements(task: CompiledTask, q: np.ndarray, frames: Sequence[str]) -> dict[str, pin.SE3]:
    """World placement of each named frame ('<robot>/<frame>') of the
    compiled model at configuration ``q``; names the model lacks are left
    out. One forward-kinematics pass for all of them."""
    model = task.model
    ids = {name: model.getFrameId(name) for name in dict.fromkeys(frames) if model.existFrame(name)}
    if not ids:
        return {}
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return {name: pin.SE3(data.oMf[i]) for name, i in ids.items()}


@dataclass(frozen=True)
class LimitHit:
    """A joint bound that holds the last command back."""

    joint: str
    """'<robot>/<joint>' of the compiled model"""
    side: str
    """'lower' or 'upper': the command wanted to go below the lower bound or above the upper one"""
    bound: float
    """the bound of the command the limit allowed [rad/s, m/s, or per s^2 in second order]"""
    wanted: float
    """what the same tick's levels ask for without any joint bound"""
    q: float
    """[rad, m] the joint's position (its first coordinate)"""
    limit: float | None
    """[rad, m] the position limit on that side (None: unlimited; the bound is a velocity or
    acceleration limit)"""


BINDING_TOL = 1e-6
"""a command closer than this to its bound is at it; the unbounded one must go beyond by more"""


def binding_limits(sim, rec) -> list[LimitHit]:
    """The joint bounds that bind at ``sim``'s last tick (``rec``, the
    TickRecord that tick returned): those at which the command sits *and*
    past which the tick's levels, solved without any joint bound, would have
    moved the joint. A bound that is merely touched (a Panda finger resting
    at its limit, which nothing asks to move) is not reported.

    Costs one extra solve of the tick's levels: for a display, not for the
    control loop. Call it right after the tick, before the next one (under
    the lock that guards the simulation's steps): it reads the simulation's
    kinematics and the controller's targets of that tick."""
    ctl = sim.qp
    task, mode = sim.task, sim.mode
    ctx = SimpleNamespace(kin=sim.kin, q=np.asarray(rec.q), qdot=np.asarray(rec.qdot), n=rec.n, t=rec.t)
    x = np.asarray(rec.qdot if mode.order == 1 else rec.qddot)
    if x is None or len(x) != task.nv:
        return []
    lb, ub = mode.bounds(ctx.q, ctx.qdot)
    try:
        inf = np.full(len(lb), np.inf)
        free, _, _ = solve_raw(ctl.levels(ctx), -inf, inf, ctl.backend, None, ctl.shortcut)
    except Exception:  # a display helper never raises
        return []
    tol = BINDING_TOL
    model = task.model
    out = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        for k in range(jm.nv):
            v = jm.idx_v + k
            for side, b, beyond in (("lower", lb[v], free[v] < lb[v] - tol), ("upper", ub[v], free[v] > ub[v] + tol)):
                if not (np.isfinite(b) and abs(x[v] - b) <= tol and beyond):
                    continue
                limit = None
                if jm.nq == jm.nv:
                    lim = (task.q_lower if side == "lower" else task.q_upper)[v]
                    limit = float(lim) if np.isfinite(lim) else None
                out.append(LimitHit(model.names[j], side, float(b), float(free[v]), float(ctx.q[jm.idx_q + k]),
                                    limit))
    return out


def singular_constraints(task: CompiledTask, R: Sequence[np.ndarray], p: Sequence[np.ndarray]) -> list[str]:
    """Names of the constraints whose chart is at a singular point at the
    feature poses (R, p) (world orientation and position of every feature,
    as a TickRecord gives them): e.g. ZYX Euler angles at beta = +-pi/2, a
    distance at 0."""
    out = []
    for c in task.constraints:
        R1t = np.asarray(R[c.f1]).T
        d = R1t @ (np.asarray(p[c.f2]) - np.asarray(p[c.f1]))
        try:
            singular = c.chart.local(d, R1t @ np.asarray(R[c.f2]))[3]
        except Exception:
            continue
        if singular:
            out.append(c.name)
    return out


def anchor_placements(task: CompiledTask, q, names) -> dict:
    """World placement (``pin.SE3``) of each frame an object tree can hang
    from: 'world' (the identity), '<robot>/<frame>' (:func:`frame_placements`)
    and '<robot>/@com' (the centre of mass of the robot's joints' subtree,
    world axes: exactly where :func:`compile_task` puts the features of an
    object on it). Names the model lacks are left out. For viewers, which
    must place an object where the core does without knowing how a CoM
    parent works. A viewer that asks every frame: :class:`AnchorPlacer`."""
    return AnchorPlacer(task, names)(q)


class AnchorPlacer:
    """:func:`anchor_placements` for one task and one list of names, asked
    again and again (a viewer's frames, 35 a second): the frame ids, the CoM
    subtree roots and the Pinocchio data are looked up and made once; each
    call is one forward-kinematics pass and a placement per named frame."""

    def __init__(self, task: CompiledTask, names):
        self.model = model = task.model
        self.data = model.createData()
        names = list(dict.fromkeys(names))
        self.world = "world" in names
        self.frames = [(n, model.getFrameId(n)) for n in names
                       if n != "world" and not n.endswith("/@com") and model.existFrame(n)]
        self.coms = []
        for n in names:
            if n.endswith("/@com"):
                robot = n[: -len("/@com")]
                roots = [j for j in range(1, model.njoints) if model.names[j].startswith(robot + "/")]
                if roots:
                    self.coms.append((n, roots[0]))

    def __call__(self, q) -> dict:
        model, data = self.model, self.data
        q = np.asarray(q, dtype=float)
        out = {}
        if self.frames:
            pin.forwardKinematics(model, data, q)
            for n, i in self.frames:
                out[n] = pin.SE3(pin.updateFramePlacement(model, data, i))
        if self.world:
            out["world"] = pin.SE3.Identity()
        if self.coms:
            pin.computeJointJacobians(model, data, q)
            for n, root in self.coms:
                # as Kinematics does (centerOfMass's subtree CoMs are in the joints' local frames)
                pin.jacobianSubtreeCenterOfMass(model, data, root)
                out[n] = pin.SE3(np.eye(3), np.array(data.com[root]))
        return out


__all__ = ["AnchorPlacer", "BINDING_TOL", "JointInfo", "LimitHit", "SLIDER_FALLBACK", "SLIDER_MAX", "anchor_placements", "binding_limits",
           "frame_placements", "robot_frames", "robot_joints", "singular_constraints"]


def describe_robot(source: str, base: str = "fixed") -> dict:
    """What ``taskspec frames ROBOT`` lists of a robot: its source, the catalogue's description, default
    end effector and reference (a catalogue robot), every joint (type, coordinates, position, velocity
    and effort limits; None where the URDF gives none) and every frame (type, the joint that moves it),
    names without a robot prefix, in model order. ``source``: a catalogue name (``panda``),
    ``example-robot-data:<name>`` or a URDF path as task files name them. Raises :class:`TaskError`
    (a :class:`RobotNotFound` with the closest names for an unknown robot)."""
    if not source.startswith(ERD_PREFIX) and not source.endswith(".urdf"):
        source = ERD_PREFIX + source
    try:
        spec = RobotSpec(name="robot", source=source, base=base)
    except ValueError as e:  # pydantic's ValidationError is a ValueError
        errors = getattr(e, "errors", lambda: [{"msg": str(e)}])()
        raise TaskError([Issue("ROBOT", str(x.get("msg", x)).removeprefix("Value error, ")) for x in errors]) \
            from None
    system = build_system([spec])
    model = system.model
    entry = CATALOG.get(source[len(ERD_PREFIX):]) if source.startswith(ERD_PREFIX) else None
    lo, hi, _, vmax = joint_limits(model)

    def finite(x: float) -> float | None:
        return float(x) if math.isfinite(x) and abs(x) < 1e6 else None

    joints = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        one = jm.nv == 1 and jm.nq == 1
        joints.append({"name": model.names[j].split("/", 1)[1], "type": jm.shortname().removeprefix("JointModel"),
                       "nq": jm.nq, "nv": jm.nv,
                       "lower": finite(lo[jm.idx_v]) if one else None, "upper": finite(hi[jm.idx_v]) if one else None,
                       "velocity": finite(vmax[jm.idx_v]) if jm.nv == 1 else None,
                       "effort": finite(float(model.effortLimit[jm.idx_v])) if jm.nv == 1 else None})
    frames = []
    for f in model.frames:
        robot, sep, name = f.name.partition("/")
        if sep and robot == "robot":
            parent = model.names[f.parentJoint] if hasattr(f, "parentJoint") else model.names[f.parent]
            frames.append({"name": name, "type": str(f.type).rsplit(".", 1)[-1],
                           "joint": parent.split("/", 1)[1] if "/" in parent else None})
    return {"source": source, "base": base, "description": entry.description if entry else "",
            "end_effector": entry.end_effector if entry else None, "reference": entry.reference if entry else None,
            "nq": model.nq, "nv": model.nv, "joints": joints, "frames": frames}
