"""The task's objects in the MuJoCo model, and the welds that hold a floating
robot.

An object with a shape becomes a geom where the real world puts it (its
``truth`` at t = 0, else the model's pose): in the world body, in a mocap
body when its truth moves (moved every tick), or in the body of the robot
joint that carries it. A ``solid`` object collides with the robots (boxes,
spheres, cylinders, meshes as their convex hull, planes as MuJoCo planes in
the world and as thin boxes on a robot); every other shape is a marker that
nothing touches but the distance sensors' rays see (world objects only: geom
group 0). An object on ``<robot>/@com`` follows a centre of mass and cannot
be solid.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from ...compile.task import CompiledTask
from ...sensing.raycast import BoxShape, CylinderShape, MeshShape, PlaneShape, SphereShape
from ...sensing.scene import SceneGeometry
from ...sensing.truth import Truth
from ...spec.errors import Issue, TaskError
from .robots import quat_wxyz

GROUP_WORLD, GROUP_CARRIED = 0, 2
SOLID_CONTYPE, SOLID_CONAFFINITY = 2, 1
PLANE_ON_ROBOT = 0.002
"""[m] half-thickness of a plane carried by a robot (a thin box of its drawing size)"""


def _geom_of(shape, spec_shape, static: bool) -> dict:
    if isinstance(shape, BoxShape):
        return dict(type=mujoco.mjtGeom.mjGEOM_BOX, size=0.5 * np.asarray(shape.size, dtype=float))
    if isinstance(shape, SphereShape):
        return dict(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(shape.radius, 0, 0))
    if isinstance(shape, CylinderShape):
        return dict(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(shape.radius, shape.length / 2, 0))
    if isinstance(shape, PlaneShape):
        w, h = spec_shape.size
        if static:
            return dict(type=mujoco.mjtGeom.mjGEOM_PLANE, size=(w / 2, h / 2, 0.01))
        return dict(type=mujoco.mjtGeom.mjGEOM_BOX, size=(w / 2, h / 2, PLANE_ON_ROBOT))
    if isinstance(shape, MeshShape):
        return dict(type=mujoco.mjtGeom.mjGEOM_MESH, vertices=np.concatenate(
            [shape.v0, shape.v0 + shape.e1, shape.v0 + shape.e2]))
    raise TaskError([Issue("objects", f"shape {type(shape).__name__} has no MuJoCo geometry")])


def add_objects(spec: mujoco.MjSpec, task: CompiledTask, bodies: dict, scene: SceneGeometry, truth: Truth,
                data: pin.Data, carried: dict | None = None) -> list[tuple[str, int]]:
    """Every object with a shape as a geom (see the module docstring); ``data``: the Pinocchio data at the initial
    configuration (forward kinematics done); ``carried``: {object index: (body, p, R)} for objects on a body of
    their own at (p, R) in their joint's frame (a compliant mount, :mod:`.mounts`). Returns the mocap bodies:
    (body name, object index) to move each tick. TaskError names a solid that cannot be."""
    carried = carried or {}
    world = truth.world(0.0, data) if not truth.empty else None
    mocap = []
    for j, (o, so) in enumerate(zip(task.spec.objects, scene.objects)):
        if o.shape is None:
            continue
        path = f"objects[{j}]"
        if so.com_root is not None:
            if o.solid:
                raise TaskError([Issue(f"{path}.solid", f"object '{o.name}' follows a centre of mass: it cannot be "
                                                        "solid on the MuJoCo plant")])
            continue
        shape, spec_shape = truth.shapes[j], o.shape  # the real shape; a plane's drawing size from the spec
        R, p = world.objects[j] if world is not None and j in world.objects else scene.model_object_pose(j, data)
        kw = dict(name=f"object:{o.name}", rgba=(*o.color, 1.0 if o.solid else 0.35))
        if o.solid:
            kw.update(contype=SOLID_CONTYPE, conaffinity=SOLID_CONAFFINITY, friction=(o.friction, 0.005, 1e-4))
        else:
            kw.update(contype=0, conaffinity=0)
        moving = so.world and truth.moving and j in truth.objects
        if so.world:
            static = not moving
            geom = _geom_of(shape, spec_shape, static)
            if moving:
                body = spec.worldbody.add_body(name=f"mocap:{o.name}", pos=p, quat=quat_wxyz(R), mocap=True)
                mocap.append((body.name, j))
                pose = dict(pos=(0, 0, 0), quat=(1, 0, 0, 0))
            else:
                body = spec.worldbody
                pose = dict(pos=p, quat=quat_wxyz(R))
            group = GROUP_WORLD
        else:
            geom = _geom_of(shape, spec_shape, False)
            body = bodies[so.joint]
            Mj = data.oMi[so.joint]
            M = Mj.inverse() * pin.SE3(R, p)
            if j in carried:  # on its mount: the pose in the mount's body
                body, pm, Rm = carried[j]
                M = pin.SE3(Rm, pm).inverse() * M
            pose = dict(pos=M.translation, quat=quat_wxyz(M.rotation))
            group = GROUP_CARRIED
            if o.solid:  # a carried solid is part of the robot: it collides with the world's solids
                kw.update(contype=1, conaffinity=2)
        vertices = geom.pop("vertices", None)
        if vertices is not None:
            spec.add_mesh(name=f"mesh:{o.name}", uservert=np.asarray(vertices, dtype=float).reshape(-1).tolist())
            geom["meshname"] = f"mesh:{o.name}"
        body.add_geom(group=group, **pose, **geom, **kw)
    return mocap


WELD_SOLIMP = (0.9999, 0.9999, 1e-3, 0.5, 2.0)
"""a weld as hard as MuJoCo's soft constraints go: with the default impedance (0.9-0.95) 5-10 % of the
legs' unsupported acceleration leaks through the welds of a standing humanoid every step, and it folds"""
SUPPORT_BAND = 0.05
"""[m] held frames this close above the lowest one stand on the ground (welded by default)"""


def default_welds(task: CompiledTask, data: pin.Data) -> list[str]:
    """The frames a free-flyer robot is held by when the plant's ``welds`` is not given: of the robot frames the
    task keeps fixed in the world in all six pose coordinates with a constant target, the lowest ones at the
    initial configuration ``data`` (within :data:`SUPPORT_BAND` of the lowest: the soles of a standing humanoid,
    not a hand it holds still), else the robot's root body."""
    spec, model = task.spec, task.model
    out = []
    for r in spec.robots:
        if r.base != "free-flyer":
            continue
        held: dict[str, float] = {}
        for c in task.constraints:
            if c.chart.name != "pose" or sorted(c.coords) != sorted(c.chart.coords) or c.kind != "geometric" or \
                    c.target is None or not getattr(c.target, "constant", False):
                continue
            f1, f2 = task.features[c.f1], task.features[c.f2]
            robot_side = f2 if f1.joint == 0 else f1 if f2.joint == 0 else None
            if robot_side is None or not model.names[robot_side.joint].startswith(r.name + "/"):
                continue
            held[model.names[robot_side.joint]] = float((data.oMi[robot_side.joint] * pin.SE3(
                robot_side.R_off, robot_side.p_off)).translation[2])
        if held:
            low = min(held.values())
            out += sorted(n for n, z in held.items() if z <= low + SUPPORT_BAND)
        else:
            out.append(next(model.names[j] for j in range(1, model.njoints) if model.names[j].startswith(r.name + "/")))
    return out


def add_welds(spec: mujoco.MjSpec, task: CompiledTask, names: list[str], data: pin.Data, path: str) -> list[str]:
    """Weld the body carrying each named frame (``<robot>/<frame>``, or a joint's body by the joint's name) to the
    world at its pose in ``data`` (the initial configuration). Returns the welded bodies' names."""
    model = task.model
    bodies = []
    for i, name in enumerate(names):
        if model.existJointName(name):
            j = model.getJointId(name)
        elif model.existFrame(name):
            j = model.frames[model.getFrameId(name)].parentJoint
        else:
            raise TaskError([Issue(f"{path}[{i}]", f"no robot frame or joint '{name}' to weld")])
        if j == 0:
            raise TaskError([Issue(f"{path}[{i}]", f"'{name}' is fixed to the world already")])
        M = data.oMi[j].inverse()  # the world's pose in the body (MuJoCo's relpose: body2 in body1)
        q = quat_wxyz(M.rotation)
        spec.add_equality(name=f"weld:{name}", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                          name1=model.names[j], data=[0, 0, 0, *M.translation, *q, 1.0, 0.0],  # anchor, relpose, torquescale
                          solref=(2.0 * float(spec.option.timestep), 1.0), solimp=WELD_SOLIMP)
        bodies.append(model.names[j])
    return bodies


__all__ = ["GROUP_CARRIED", "GROUP_WORLD", "add_objects", "add_welds", "default_welds"]
