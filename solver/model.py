"""The task model: every value object of a task file, importable from one
place, to build a task in code instead of as a dict.

    from taskspec.solver import model as m

    task = m.TaskSpec(
        format=1, name="press",
        robots=[m.RobotSpec(name="panda", source="example-robot-data:panda")],
        objects=[m.ObjectSpec(name="table", pose=m.Pose(xyz=(0.5, 0, 0.3)), shape=m.Box(type="box", size=(0.4, 0.4, 0.02))),
                 m.ObjectSpec(name="tool", parent="panda/panda_hand_tcp")],
        features=[m.FeatureSpec(name="top", object="table"), m.FeatureSpec(name="tip", object="tool")],
        constraints=[m.ConstraintSpec(name="press", f1="top", f2="tip", coords=["z"], kind="force",
                                      target=m.Constant(type="constant", value=10.0), force=m.ForceSpec(stiffness=1e4))],
    )

A model checks its own fields when built (pydantic); the references between
them (a feature's object exists, ...) are checked by
:func:`taskspec.solver.validate`, which every load and run calls too.

Units everywhere: m, rad, s, N, Hz. The models of the kinds (sensor kinds,
monitor kinds) are the registered ones: a kind registered later (a user's
file) is part of :class:`TaskSpec` from then on.
"""

from __future__ import annotations

from .sensing.distance import DistanceSensorSpec
from .sensing.force import ForceSensorSpec
from .sensing.pose import PoseSensorSpec
from .plants.mujoco.spec import MujocoPlantSpec
from .spec.plant import KinematicPlantSpec, PlantSpec
from .spec.geometry import Box, Cylinder, Mesh, Plane, Pose, Shape, Sphere
from .spec.phases import ConstraintOverride, MonitorSpec, Phase, Transition
from .spec.profiles import Constant, Profile, Ramp, Sine, Waypoints
from .spec.sensing import (ConstantVelocityMotion, EstimatorSpec, Motion, SensorSpec, SineMotion, TruthSpec,
                           UncertaintySpec)
from .tick.phases.monitors.all_of import AllOf
from .tick.phases.monitors.any_of import AnyOf
from .tick.phases.monitors.error_below import ErrorBelow
from .tick.phases.monitors.threshold import Threshold
from .tick.phases.monitors.time import TimeMonitor
from .spec.task import (CollisionSpec, ConstraintSpec, ContactSim, ControlSpec, FeatureSpec, ForceSensorSim, ForceSpec, ObjectSpec,
                        Opening, PostureSpec, RobotSpec, SimulationSpec, TaskSpec)

__all__ = [
    # the document
    "TaskSpec", "RobotSpec", "ObjectSpec", "FeatureSpec", "ConstraintSpec", "ForceSpec", "CollisionSpec", "PostureSpec",
    "ControlSpec", "SimulationSpec", "ContactSim", "Opening", "ForceSensorSim",
    # geometry
    "Pose", "Shape", "Box", "Plane", "Cylinder", "Sphere", "Mesh",
    # target profiles
    "Profile", "Constant", "Ramp", "Sine", "Waypoints",
    # phases and monitors
    "Phase", "ConstraintOverride", "Transition", "MonitorSpec", "TimeMonitor", "ErrorBelow", "Threshold", "AllOf", "AnyOf",
    # sensing and estimation
    "SensorSpec", "ForceSensorSpec", "DistanceSensorSpec", "PoseSensorSpec", "TruthSpec", "Motion",
    "ConstantVelocityMotion", "SineMotion", "UncertaintySpec", "EstimatorSpec",
    # the robot side a task runs on (task.plant)
    "PlantSpec", "KinematicPlantSpec", "MujocoPlantSpec",
]
