"""What viewers and tools ask about a task, beyond running it: the GUI and
the command line use this and :mod:`taskspec.solver` only.

- the robots: the catalogue of example-robot-data, a robot's joints and
  frames, frame and anchor placements, the limits that hold a command back;
- a simulation's sensing for drawing: object poses (model, estimate, truth),
  3-sigma ellipsoids, sensor rays;
- the registries of every kind (:func:`kinds`), and what a monitor may read;
- files: where the shipped assets and task library are, a safe path in a
  folder, templates' descriptions;
- the compiled task and the runner's pieces (for the command line).
"""

from __future__ import annotations

from .compile.charts import DEFAULT_CHART
from .compile.poses import euler_zyx, pose_to_se3, wrap_angle
from .compile.robots import CATALOG, joint_limits
from .compile.task import CompiledTask, compile_task
from .control.kinematics import Kinematics
from .estimation.status import EstimatorStatus
from .run.display import (CollisionSegment, Ellipsoid, ObjectPose, collision_segments, estimate_ellipsoids,
                          object_poses, sensor_rays)
from .run.introspect import (AnchorPlacer, JointInfo, LimitHit, anchor_placements, binding_limits, frame_placements,
                             robot_frames, robot_joints, singular_constraints)
from .run.recorder import Recorder
from .run.runner import check_run_length, summarize, write_outputs
from .spec import registry as _registry
from .compile.robots.catalog import robot_mesh_roots
from .spec.assets import ASSETS, SAVED_TASKS, asset_file, mesh_within
from .spec.registry import CHARTS, ESTIMATORS, LAWS, MODES, MONITORS, PLANTS, PROCESS_MODELS, SENSORS
from .spec.taskfile import MAX_DEPTH, parse_json, safe_task_path, shipped_tasks
from .spec.templates import check_values, is_template, template_description
from .tick.phases.monitors import describe as describe_monitor
from .tick.phases.monitors.threshold import SENSOR_SIGNALS, SIGNALS, UNCERTAINTY_SIGNALS
from .run.simulation import feature_poses, make_plant
from .run.introspect import describe_robot
from .run.outputs import OutputError, set_aside
from .run.signals import SignalGuard
from .spec.reading import MAX_FILE_BYTES
from .sweep.reopen import SweepFolder, is_sweep_folder, open_sweep

_KINDS = {"chart": CHARTS, "law": LAWS, "mode": MODES, "sensor": SENSORS, "process_model": PROCESS_MODELS,
          "monitor": MONITORS, "estimator": ESTIMATORS, "plant": PLANTS}


def kinds(kind: str) -> dict:
    """The registered members of one kind, by name: 'chart' (Chart instances), 'law', 'mode',
    'sensor' (SensorModel classes, whose ``spec`` is the task-file model), 'process_model',
    'monitor' (MonitorKind instances, ``spec`` likewise), 'estimator', 'plant'. A copy: registering
    goes through the ``register_*`` functions of :mod:`taskspec.solver`."""
    try:
        return dict(_KINDS[kind])
    except KeyError:
        raise KeyError(f"unknown kind '{kind}'; known: {', '.join(_KINDS)}") from None


def on_kinds_change(listener) -> None:
    """Call ``listener()`` whenever a sensor or monitor kind registers (a viewer rebuilding its widgets)."""
    _registry.SENSORS.on_change(listener)
    _registry.MONITORS.on_change(listener)


__all__ = [
    # robots and frames
    "CATALOG", "JointInfo", "robot_joints", "robot_frames", "frame_placements", "AnchorPlacer", "anchor_placements",
    "LimitHit", "binding_limits", "singular_constraints", "joint_limits", "feature_poses",
    # sensing, for drawing
    "ObjectPose", "object_poses", "Ellipsoid", "estimate_ellipsoids", "sensor_rays", "EstimatorStatus",
    "CollisionSegment", "collision_segments",
    # the registries, and what monitors read
    "kinds", "on_kinds_change", "DEFAULT_CHART", "describe_monitor", "SIGNALS", "SENSOR_SIGNALS",
    "UNCERTAINTY_SIGNALS",
    # files
    "ASSETS", "SAVED_TASKS", "asset_file", "safe_task_path", "shipped_tasks", "parse_json", "MAX_DEPTH", "is_template",
    "template_description", "check_values", "robot_mesh_roots", "mesh_within",
    # poses
    "pose_to_se3", "euler_zyx", "wrap_angle",
    # the compiled task and the runner's pieces
    "CompiledTask", "compile_task", "Kinematics", "Recorder", "check_run_length", "summarize", "write_outputs",
    "make_plant",
    # the runner's outputs, signals, and a robot's frames for the command line
    "OutputError", "set_aside", "SignalGuard", "MAX_FILE_BYTES", "describe_robot",
    # a sweep's folder read back (the GUI's table of runs)
    "SweepFolder", "is_sweep_folder", "open_sweep",
]
