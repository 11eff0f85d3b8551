"""The MuJoCo model of a task, built with ``mujoco.MjSpec`` from the compiled
task (no XML is written): the robots (:mod:`.robots`), the objects and welds
(:mod:`.objects`), the force constraints' spring-mounted surfaces
(:mod:`.surfaces`) and the compliant contacts' mounts (:mod:`.mounts`), with the options the plant's
settings give.

Physics: the ``implicitfast`` integrator (joint damping and the surfaces'
spring damping implicit), a step h = control.dt / ceil(control.dt /
timestep), elliptic friction cones, gravity along the Pinocchio model's.
Joint stops and welds have the time constant 2 h (as stiff as MuJoCo's
soft constraints allow at that step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from ...compile.task import CompiledTask
from ...sensing.scene import SceneGeometry
from ...sensing.truth import Truth
from ...spec.errors import Issue, TaskError
from .mounts import Mounts, add_mounts
from .objects import add_objects, add_welds, default_welds
from .robots import JointMap, add_actuators, add_collision_geometry, add_robots, joint_map
from .spec import MujocoPlantSpec
from .surfaces import SurfaceRow, add_surfaces


@dataclass
class MujocoSystem:
    """A compiled MuJoCo model of a task, and how its parts map to the task's."""

    model: mujoco.MjModel
    joints: JointMap
    substeps: int
    """physics steps per control tick"""
    act_v: np.ndarray
    """Pinocchio v index of every actuator"""
    act_dof: np.ndarray
    """MuJoCo dof index of every actuator"""
    tau_max: np.ndarray
    """[N m, N] each actuator's effort limit (inf: none)"""
    surfaces: list[SurfaceRow]
    spring_qpos: np.ndarray
    """qpos addresses of the surfaces' spring joints"""
    spring_dof: np.ndarray
    probe_geoms: np.ndarray
    """per surface row: its probe's geom id"""
    surface_geoms: dict[int, int] = field(default_factory=dict)
    """surface geom id -> its surface row's position in ``surfaces``"""
    mocap: list[tuple[int, int]] = field(default_factory=list)
    """(mocap index, object index) of the objects whose truth moves"""
    welds: list[str] = field(default_factory=list)
    robot_bodies: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """MuJoCo body id of every Pinocchio joint (index: joint id; 0 the world)"""
    mounts: Mounts | None = None
    """the compliant contacts' mounts (:mod:`.mounts`)"""
    n_force: int = 0
    """the task's force rows"""


def _friction(task: CompiledTask):
    objects = {o.name: o for o in task.spec.objects}
    feats = {f.name: f for f in task.spec.features}

    def of(c) -> float:
        a = objects[feats[task.features[c.f1].name].object].friction
        b = objects[feats[task.features[c.f2].name].object].friction
        return max(a, b)
    return of


def build(task: CompiledTask, settings: MujocoPlantSpec) -> MujocoSystem:
    """The MuJoCo model of ``task`` (see the module docstring). TaskError names what cannot be built (a robot
    without collision geometry, a force constraint without a surface, a solid that cannot be)."""
    model = task.model
    substeps = max(1, math.ceil(task.dt / settings.timestep - 1e-9))
    h = task.dt / substeps
    spec = mujoco.MjSpec()
    spec.modelname = task.spec.name or "task"
    spec.compiler.degree = False
    spec.option.timestep = h
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.gravity = np.asarray(model.gravity.linear, dtype=float) if settings.gravity else np.zeros(3)
    bodies = add_robots(spec, model, (2.0 * h, 1.0))
    actuators = add_actuators(spec, model)
    add_collision_geometry(spec, bodies, task.system.collision_model(), [r.name for r in task.spec.robots])
    data = model.createData()
    pin.forwardKinematics(model, data, task.q0)
    pin.updateFramePlacements(model, data)
    scene = SceneGeometry(task)
    truth = Truth(task, scene)
    world = truth.world(0.0, data) if not truth.empty else None
    real_f1 = {}
    for c in task.constraints:
        if c.force_slice is not None:
            f = task.features[c.f1]
            real_f1[c.f1] = world.features[c.f1] if world is not None and c.f1 in world.features else (f.R_off, f.p_off)
    surfaces = add_surfaces(spec, task, bodies, real_f1, settings, _friction(task))
    mounts, carried = add_mounts(spec, task, bodies, settings, _friction(task))
    mocap = add_objects(spec, task, bodies, scene, truth, data, carried)
    weld_names = settings.welds if settings.welds is not None else default_welds(task, data)
    welds = add_welds(spec, task, weld_names, data, "plant.welds")
    try:
        mj = spec.compile()
    except ValueError as e:
        raise TaskError([Issue("plant", f"MuJoCo cannot build this task: {e}")]) from None
    jmap = joint_map(mj, model)
    jid = [mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n) for n, _, _ in actuators]
    springs = [mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, n) for s in surfaces for n in s.joints]
    geom = lambda n: mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    return MujocoSystem(
        model=mj, joints=jmap, substeps=substeps,
        act_v=np.array([iv for _, iv, _ in actuators], dtype=int),
        act_dof=np.array([mj.jnt_dofadr[i] for i in jid], dtype=int),
        tau_max=np.array([t for _, _, t in actuators], dtype=float),
        surfaces=surfaces,
        spring_qpos=np.array([mj.jnt_qposadr[i] for i in springs], dtype=int),
        spring_dof=np.array([mj.jnt_dofadr[i] for i in springs], dtype=int),
        probe_geoms=np.array([geom(s.probe) for s in surfaces], dtype=int),
        surface_geoms={geom(g): k for k, s in enumerate(surfaces) for g in s.geoms},
        mocap=[(int(mj.body_mocapid[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, n)]), j) for n, j in mocap],
        welds=welds,
        robot_bodies=np.array([0] + [mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, model.names[j])
                                     for j in range(1, model.njoints)], dtype=int),
        mounts=Mounts(mj, mounts, task),
        n_force=task.n_force,
    )


__all__ = ["MujocoSystem", "build"]
