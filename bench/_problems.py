"""The two benchmark scenarios, each built twice: as a taskspec task and as a
Pink problem, from ONE description, so both sides solve the same IK.

Scenario: frames that track a circle with their full 6D pose, frames held at
their initial 6D pose, and posture regularisation, under joint position and
velocity limits. Both sides solve one weighted QP per step of dt:

    min_v  sum_tasks w |J v - (v_ff + K_P e)|^2 + w_post |v - K_post (q_rest - q)|^2 + mu |v|^2
    s.t.   joint velocity limits, and the position limits as
           limit_gain (q_min - q) / dt <= v <= limit_gain (q_max - q) / dt

Mapping between the two (Pink solves for Delta q = v dt, which scales its
whole objective by dt^2 and changes nothing else):

    Pink FrameTask cost c [1/m, 1/rad]   ->  taskspec constraint weight c^2
    Pink PostureTask cost c_p            ->  taskspec posture.weight c_p^2
    Pink task gain alpha                 ->  taskspec K_P = alpha / dt
    Pink damping mu                      ->  taskspec damping: taskspec adds
                                             1e-12 W_q-free Tikhonov itself, so
                                             control.damping = 0 gives mu = 1e-12,
                                             Pink's default
    Pink lm_damping 0 (its default)      ->  taskspec control.lm_damping = 0
    Pink ConfigurationLimit(gain 0.5) + VelocityLimit -> the same limits, which
                                             taskspec passes as variable bounds

A circle of radius r and period T starts at the frame's initial pose T0 and
lies in T0's x-y plane:  d(t) = r (cos wt - 1, sin wt, 0) in T0, w = 2 pi / T,
orientation held at T0's. taskspec has the feedforward rate d'(t) of its
profile (paper eq. 13); Pink's FrameTask has none, so its target is led by
d'(t) / K_P, which makes its control law v = d' + K_P e too.

Differences that remain (reported, not hidden):
- the error coordinates: taskspec uses the position of the frame in T0 and ZYX
  Euler angles relative to T0; Pink the body-frame SE(3) logarithm to the
  target. They agree to first order near the target, which is where both run.
- taskspec posture excludes the free-flyer through a zero joint weight, as
  Pink's PostureTask does.

The same scenarios as a placo problem (:class:`PlacoSide`, for
``bench_vs_placo.py``): see that class for the mapping. Pink and placo are
imported only by the side that needs them (placo pins its own Pinocchio
version, so it lives in a venv of its own, usually without Pink).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from taskspec.solver.compile.task import compile_task
from taskspec.solver.run.simulation import Simulation
from taskspec.solver.control.status import Flag, Status
from taskspec.solver.compile.robots import resolve_source
from taskspec.solver.spec.base import COORDINATES
from taskspec.solver.spec.task import TaskSpec
from taskspec.solver.spec.taskfile import parse_task


@dataclass(frozen=True)
class Circle:
    """A frame whose 6D pose tracks a circle in the x-y plane of its initial pose."""

    frame: str
    radius: float = 0.05
    """[m]"""
    period: float = 2.0
    """[s]"""

    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """d(t) [m] and d'(t) [m/s], expressed in the initial frame pose."""
        w = 2.0 * math.pi / self.period
        c, s = math.cos(w * t), math.sin(w * t)
        r = self.radius
        return np.array([r * (c - 1.0), r * s, 0.0]), np.array([-r * w * s, r * w * c, 0.0])

    def profile(self) -> dict:
        """d(t) as a taskspec sine profile over (x, y, z, alpha, beta, gamma)."""
        r = self.radius
        return {"type": "sine", "offset": [-r, 0.0, 0.0, 0.0, 0.0, 0.0], "amplitude": [r, r, 0.0, 0.0, 0.0, 0.0],
                "phase": [math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0], "period": self.period}


@dataclass(frozen=True)
class Scenario:
    name: str
    robot: str
    """key of solver.robots.CATALOG"""
    reference: str
    """SRDF configuration the robot starts in"""
    circles: tuple[Circle, ...]
    fixed: tuple[str, ...] = ()
    """frames held at their initial 6D pose"""
    free_flyer: bool = False
    locked_joints: tuple[str, ...] = ()
    dt: float = 5e-3
    """[s]"""
    gain: float = 20.0
    """K_P of every frame task [1/s] (Pink gain K_P dt)"""
    frame_cost: float = 1.0
    """Pink position and orientation cost [1/m, 1/rad]"""
    posture_cost: float = 1e-2
    posture_gain: float = 1.0
    """[1/s]"""
    damping: float = 1e-12
    limit_gain: float = 0.5


SCENARIOS = (
    Scenario("panda", "panda", "default", circles=(Circle("panda_hand_tcp"),),
             locked_joints=("panda_finger_joint1", "panda_finger_joint2")),
    Scenario("talos", "talos", "half_sitting",
             circles=(Circle("gripper_left_base_link"), Circle("gripper_right_base_link")),
             fixed=("left_sole_link", "right_sole_link"), free_flyer=True),
)


# --------------------------------------------------------------------------- the model, as a Pink user builds it


def pink_model(sc: Scenario) -> tuple[pin.Model, np.ndarray]:
    """The robot from its URDF and SRDF, locked joints removed: (model, q0)."""
    urdf, srdf, _, _ = resolve_source(f"example-robot-data:{sc.robot}")
    if sc.free_flyer:
        model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    else:
        model = pin.buildModelFromUrdf(str(urdf))
    pin.loadReferenceConfigurations(model, str(srdf), False)
    q0 = model.referenceConfigurations[sc.reference].copy()
    if sc.locked_joints:
        locked = [model.getJointId(j) for j in sc.locked_joints]
        model = pin.buildReducedModel(model, locked, q0)
        q0 = model.referenceConfigurations[sc.reference].copy()
    return model, q0


def frame_poses(model: pin.Model, q: np.ndarray, frames) -> dict[str, pin.SE3]:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return {f: data.oMf[model.getFrameId(f)].copy() for f in frames}


def task_frames(sc: Scenario) -> list[str]:
    return [c.frame for c in sc.circles] + list(sc.fixed)


# --------------------------------------------------------------------------- taskspec


def _pose(M: pin.SE3) -> dict:
    xyzquat = pin.SE3ToXYZQUAT(M)
    return {"xyz": [float(v) for v in xyzquat[:3]], "quat_xyzw": [float(v) for v in xyzquat[3:]]}


def taskspec_spec(sc: Scenario, q0: np.ndarray, poses: dict[str, pin.SE3], *, shortcut: bool = True) -> TaskSpec:
    """The scenario as a taskspec task: every frame task a 6D constraint
    between a world feature at the frame's initial pose and the frame, all in
    priority 0 with the posture."""
    robot = {"name": sc.robot, "source": f"example-robot-data:{sc.robot}", "reference": sc.reference,
             "locked_joints": list(sc.locked_joints)}
    posture = {"weight": sc.posture_cost**2, "gain": sc.posture_gain, "priority": 0}
    if sc.free_flyer:
        robot["base"] = "free-flyer"  # root pose from the reference configuration, as in q0
        posture["joint_weights"] = {f"{sc.robot}/root_joint": 0.0}
    objects, features, constraints = [], [], []
    targets = [(c.frame, "circle", c.profile()) for c in sc.circles]
    targets += [(f, "fixed", {"type": "constant", "value": 0.0}) for f in sc.fixed]
    for frame, kind, profile in targets:
        objects += [{"name": f"{frame}_start", "pose": _pose(poses[frame])},
                    {"name": frame, "parent": f"{sc.robot}/{frame}"}]
        features += [{"name": f"{frame}_start", "object": f"{frame}_start"}, {"name": frame, "object": frame}]
        constraints.append({"name": f"{frame}_{kind}", "f1": f"{frame}_start", "f2": frame,
                            "coords": list(COORDINATES), "target": profile, "gain": sc.gain,
                            "weight": sc.frame_cost**2, "priority": 0})
    return parse_task({
        "format": 1, "name": f"bench_{sc.name}", "robots": [robot], "objects": objects, "features": features,
        "constraints": constraints, "posture": posture,
        "control": {"dt": sc.dt, "solver": "piqp", "damping": 0.0, "lm_damping": 0.0, "limit_gain": sc.limit_gain,
                    "shortcut": shortcut},
    })


_QP = Flag.QP.value


class TaskspecSide:
    """One step: ``Simulation.step()``, the whole tick pipeline (sense,
    laws, QP hierarchy, integrate, the TickRecord) as `taskspec run` runs it."""

    def __init__(self, spec: TaskSpec):
        self.task = compile_task(spec)
        self.sim = Simulation(self.task)
        self.model = self.task.model
        self.dt = self.task.dt
        self.reset()

    @property
    def q(self) -> np.ndarray:
        return self.sim.q

    @property
    def n(self) -> int:
        return self.sim.n

    def reset(self) -> None:
        self.sim.reset()
        self.qp_ticks = 0
        self.non_optimal_ticks = 0

    def step(self) -> None:
        r = self.sim.step()
        # plain ints: Flag & Flag builds an enum member (~1.5 us, more than a tenth of the Panda step)
        self.qp_ticks += (r.flags._value_ & _QP) != 0
        self.non_optimal_ticks += r.status is not Status.OPTIMAL


def python_path_side(spec: TaskSpec) -> TaskspecSide:
    """taskspec on its reference path (TASKSPEC_TICK=python: no compiled stage), for the ratio of the two paths."""
    old = os.environ.get("TASKSPEC_TICK")
    os.environ["TASKSPEC_TICK"] = "python"
    try:
        return TaskspecSide(spec)
    finally:
        if old is None:
            os.environ.pop("TASKSPEC_TICK")
        else:
            os.environ["TASKSPEC_TICK"] = old


# --------------------------------------------------------------------------- Pink


class PinkSide:
    """One step: set the moving targets; pink.solve_ik; integrate (which
    updates the configuration's kinematics for the next step)."""

    def __init__(self, sc: Scenario, model: pin.Model, q0: np.ndarray, poses: dict[str, pin.SE3], solver: str):
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        self._pink = pink
        self.sc, self.model, self.q0, self.solver = sc, model, q0, solver
        cost, alpha = sc.frame_cost, sc.gain * sc.dt
        self.moving = [(FrameTask(c.frame, position_cost=cost, orientation_cost=cost, gain=alpha), c, poses[c.frame])
                       for c in sc.circles]
        fixed = [FrameTask(f, position_cost=cost, orientation_cost=cost, gain=alpha) for f in sc.fixed]
        for task, f in zip(fixed, sc.fixed):
            task.set_target(poses[f])
        posture = PostureTask(cost=sc.posture_cost, gain=sc.posture_gain * sc.dt)
        posture.set_target(q0)
        self.tasks = [task for task, _, _ in self.moving] + fixed + [posture]
        self.limits = [ConfigurationLimit(model, config_limit_gain=sc.limit_gain), VelocityLimit(model)]
        self.reset()

    def reset(self) -> None:
        self.configuration = self._pink.Configuration(self.model, self.model.createData(), self.q0)
        self.n = 0

    @property
    def q(self) -> np.ndarray:
        return self.configuration.q

    def step(self) -> None:
        sc = self.sc
        t = self.n * sc.dt
        for task, circle, start in self.moving:
            d, d_dot = circle.offset(t)
            task.set_target(start * pin.SE3(np.eye(3), d + d_dot / sc.gain))
        v = self._pink.solve_ik(self.configuration, self.tasks, sc.dt, solver=self.solver, damping=sc.damping,
                          limits=self.limits)
        self.configuration.integrate_inplace(v, sc.dt)
        self.n += 1


# --------------------------------------------------------------------------- placo


def placo_urdf(sc: Scenario) -> tuple[str, str]:
    """(path, text) of the scenario's URDF as placo loads it: the same file,
    its collision and visual geometry removed (placo's RobotWrapper would load
    the meshes through package:// paths it does not resolve, and no task here
    needs geometry), locked joints made fixed (Pink's model removes them with
    ``pin.buildReducedModel``: the same kinematics for every frame used here)."""
    import xml.etree.ElementTree as ET

    urdf = resolve_source(f"example-robot-data:{sc.robot}")[0]
    root = ET.parse(urdf).getroot()
    for link in root.iter("link"):
        for tag in ("collision", "visual"):
            for el in link.findall(tag):
                link.remove(el)
    for joint in root.iter("joint"):
        if joint.get("name") in sc.locked_joints:
            joint.set("type", "fixed")
            for el in joint.findall("mimic"):
                joint.remove(el)
    return str(urdf), ET.tostring(root, encoding="unicode")


class PlacoSide:
    """The scenario as a placo ``KinematicsSolver`` problem. One step: set the
    targets; ``solver.solve(True)`` (builds the tasks' rows and the QP, solves
    it with eiquadprog, integrates q); ``robot.update_kinematics()`` (the next
    step's frames and Jacobians). ``core_ns`` is the time of those two calls
    alone, without the Python that sets the targets.

    placo's formulation: every task is ``A dq = b`` with b the whole error
    (position: world target - world position; orientation:
    log3(R_target R^T), world axes; joints: target - q), a soft task costs
    ``weight |A dq - b|^2``, plus ``regularization |dq|^2``; limits are rows
    ``q_min <= q + dq <= q_max`` and ``|dq| <= v_max dt``. Mapping:

        Pink cost c / taskspec weight c^2   ->  placo weight c^2
        Pink damping / taskspec 1e-12       ->  placo problem.regularization = 1e-12
        joint and velocity limits           ->  enable_joint_limits, enable_velocity_limits,
                                                solver.dt = dt (placo's position limits close the
                                                whole distance in one step: limit_gain 1, which
                                                the taskspec side then uses too)
        fixed base (Panda)                  ->  placo always adds a floating base: mask_fbase(True)

    placo has no task gains: ``b`` is the whole error, i.e. gain 1 (dead-beat).
    The gains of the other sides (K_P dt = 0.1 for frames, K dt = 0.005 for the
    posture) are given to it through the targets, from the current pose:
    position target ``p + K_P dt (p_lead - p)``, orientation target
    ``exp3(K_P dt log3(R_goal R^T)) R``, joint targets ``q + K dt (q_rest - q)``,
    so that b = K dt e exactly (p_lead: the circle led by d'/K_P, as Pink's)."""

    def __init__(self, sc: Scenario, model: pin.Model, q0: np.ndarray, poses: dict[str, pin.SE3]):
        import placo

        self.sc, self.model, self.q0 = sc, model, q0
        path, text = placo_urdf(sc)
        self.robot = robot = placo.RobotWrapper(path, placo.Flags.ignore_collisions, text)
        names = list(robot.model.names)[2:]  # universe, placo's floating base, then the joints
        want = list(model.names)[2:] if sc.free_flyer else list(model.names)[1:]
        if names != want:
            raise SystemExit(f"{sc.name}: placo's joints {names} differ from Pink's {want}")
        # placo's q: floating base (7) then the joints; a fixed-base robot sits at the identity
        self._ff = 0 if sc.free_flyer else 7
        self.q0_placo = q0.copy() if sc.free_flyer else np.concatenate((pin.neutral(robot.model)[:7], q0))
        self.solver = solver = placo.KinematicsSolver(robot)
        solver.dt = sc.dt
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(True)
        solver.problem.regularization = sc.damping
        if not sc.free_flyer:
            solver.mask_fbase(True)
        w = sc.frame_cost**2
        self.alpha = sc.gain * sc.dt
        self.frames = []
        for frame, circle in [(c.frame, c) for c in sc.circles] + [(f, None) for f in sc.fixed]:
            task = solver.add_frame_task(frame, poses[frame].homogeneous)
            task.configure(frame, "soft", w, w)
            self.frames.append((task, frame, circle, poses[frame]))
        self.posture = solver.add_joints_task()
        self.posture.configure("posture", "soft", sc.posture_cost**2)
        self.alpha_posture = sc.posture_gain * sc.dt
        self.joint_names = names
        self._q_index = np.array([robot.get_joint_offset(n) for n in names])
        self.q_rest = self.q0_placo[self._q_index]
        self.reset()

    def reset(self) -> None:
        self.robot.state.q = self.q0_placo.copy()
        self.robot.state.qd = np.zeros(self.robot.model.nv)
        self.robot.update_kinematics()
        self.n = 0
        self.core_ns = 0

    @property
    def q(self) -> np.ndarray:
        """q in Pink's model (no floating base for a fixed-base robot)."""
        return self.robot.state.q[self._ff:].copy()

    def _targets(self, t: float) -> None:
        sc, robot, a = self.sc, self.robot, self.alpha
        T = np.eye(4)
        for task, frame, circle, start in self.frames:
            if circle is None:
                p_goal = start.translation
            else:
                d, d_dot = circle.offset(t)
                p_goal = start.translation + start.rotation @ (d + d_dot / sc.gain)
            M = robot.get_T_world_frame(frame)
            R, p = M[:3, :3], M[:3, 3]
            T[:3, :3] = pin.exp3(a * pin.log3(start.rotation @ R.T)) @ R
            T[:3, 3] = p + a * (p_goal - p)
            task.T_world_frame = T
        qj = self.robot.state.q[self._q_index]
        self.posture.set_joints(dict(zip(self.joint_names, (qj + self.alpha_posture * (self.q_rest - qj)).tolist())))

    def step(self) -> None:
        self._targets(self.n * self.sc.dt)
        t0 = time.perf_counter_ns()
        self.solver.solve(True)
        self.robot.update_kinematics()
        self.core_ns = time.perf_counter_ns() - t0
        self.n += 1


# --------------------------------------------------------------------------- checking both solve the same problem


def tracking_errors(sc: Scenario, model: pin.Model, poses: dict[str, pin.SE3], qs: list[np.ndarray]) -> dict:
    """Max errors over a run, ``qs[n]`` being q after step n (at t = (n + 1) dt):
    circle frames' position [m] and orientation [rad] against the circle,
    fixed frames' 6D drift (position [m], orientation [rad])."""
    data = model.createData()
    ids = {f: model.getFrameId(f) for f in task_frames(sc)}
    err = {"circle_pos": 0.0, "circle_rot": 0.0, "fixed_pos": 0.0, "fixed_rot": 0.0}
    for n, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        t = (n + 1) * sc.dt
        targets = [(c.frame, "circle", poses[c.frame] * pin.SE3(np.eye(3), c.offset(t)[0])) for c in sc.circles]
        targets += [(f, "fixed", poses[f]) for f in sc.fixed]
        for frame, kind, target in targets:
            M = data.oMf[ids[frame]]
            err[f"{kind}_pos"] = max(err[f"{kind}_pos"], float(np.linalg.norm(M.translation - target.translation)))
            rot = float(np.linalg.norm(pin.log3(target.rotation.T @ M.rotation)))
            err[f"{kind}_rot"] = max(err[f"{kind}_rot"], rot)
    return err


def joint_gap(model: pin.Model, qs_a: list[np.ndarray], qs_b: list[np.ndarray]) -> float:
    """max_n |q_a[n] - q_b[n]|_inf (pin.difference): how far two runs drift apart [rad, m]."""
    return max(float(np.max(np.abs(pin.difference(model, a, b)))) for a, b in zip(qs_a, qs_b))
