"""How the robots of a task are put together into one model, shared by the
kinematic model (:mod:`.system`) and its collision geometry: the names
prefixed ``<robot>/``, each robot mounted on the world or on a frame of a
robot listed before it, and the geometry of the URDFs' ``<collision>``
elements reduced and appended exactly like the joints they hang on.
"""

from __future__ import annotations

from pathlib import Path

import pinocchio as pin

from ...spec.errors import Issue, RobotNotFound, TaskError, did_you_mean
from ...spec.task import RobotSpec
from ..poses import pose_to_se3


def prefix_names(model: pin.Model, prefix: str, geometry: pin.GeometryModel | None = None) -> None:
    """Rename joints and frames (and the geometry objects, if given) '<prefix>/<name>'. Some URDFs (z1)
    give a joint and a link the same name; a later duplicate becomes '<name>~2' so that every frame
    name is unique (appendModel and task files look frames up by name)."""
    for i in range(1, model.njoints):
        model.names[i] = f"{prefix}/{model.names[i]}"
    names = [f.name for f in model.frames]
    body = pin.FrameType.BODY
    order = sorted(range(len(names)), key=lambda i: model.frames[i].type != body)  # links keep their name
    seen: dict[str, int] = {}
    for i in order:
        f = model.frames[i]
        if f.name == "universe":
            continue
        name = f"{prefix}/{f.name}"
        seen[name] = seen.get(name, 0) + 1
        f.name = name if seen[name] == 1 else f"{name}~{seen[name]}"
        model.frames[i] = f
    if geometry is not None:
        for g in geometry.geometryObjects:
            g.name = f"{prefix}/{g.name}"


def mount_of(model: pin.Model, spec: RobotSpec, i: int) -> tuple[int, pin.SE3]:
    """(the frame of ``model`` robot i is appended at, the placement of its base there): the world or a
    frame of a robot before it; a free-flyer's base pose is in its root joint's configuration instead."""
    if spec.mount == "world":
        parent = 0
    else:
        if not model.existFrame(spec.mount):
            raise TaskError([Issue(f"robots[{i}].mount", f"no frame '{spec.mount}'"
                                                         f"{did_you_mean(spec.mount, [f.name for f in model.frames])}")])
        parent = model.getFrameId(spec.mount)
    return parent, (pin.SE3.Identity() if spec.base == "free-flyer" else pose_to_se3(spec.base_pose))


def collision_geometry(specs: list[RobotSpec], robots: list, urdfs: dict[str, tuple[Path, list[str]]]
                       ) -> pin.GeometryModel:
    """The collision geometry of every robot, aligned with the model :func:`.system.build_system` gives
    for ``specs`` (the same reduction, names and mounts, so every object's ``parentJoint`` is that
    model's). ``robots``: the loaded robots (full model, reduced model, locks) of the cached system."""
    model, geometry = pin.Model(), pin.GeometryModel()
    for i, (spec, robot) in enumerate(zip(specs, robots)):
        urdf, package_dirs = urdfs[spec.name]
        try:
            g = pin.buildGeomFromUrdf(robot.full, str(urdf), pin.GeometryType.COLLISION, package_dirs=package_dirs)
        except (ValueError, RuntimeError, OSError) as e:
            raise RobotNotFound([Issue(f"robots[{i}].source", f"cannot load the collision geometry of "
                                                              f"'{spec.source}': {str(e)[:300]}")]) from None
        m = robot.full
        if robot.lock is not None:
            m, g = pin.buildReducedModel(robot.full, g, *robot.lock)
        m = pin.Model(m)
        prefix_names(m, spec.name, g)
        parent, placement = mount_of(model, spec, i)
        model, geometry = pin.appendModel(model, m, geometry, g, parent, placement)
    return geometry


__all__ = ["collision_geometry", "mount_of", "prefix_names"]
