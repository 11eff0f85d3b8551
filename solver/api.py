"""The public API of taskspec's core: the one import surface of the GUI, the
command line and user scripts.

    from taskspec.solver import api
    spec = api.load_task("saved_tasks/seam_following.json")
    sim = api.Simulation(spec)
    rec = sim.step()              # a TickRecord: z, errors, forces, Status, Flag, feature poses

Task files: :func:`load_task`, :func:`parse_task`, :func:`dumps`,
:func:`save_task` (atomic), :func:`safe_task_path`, :func:`check_references`.
Running: :func:`compile_task`, :class:`Simulation`, :class:`Recorder`,
:func:`simulate`, :func:`run_task`, :func:`write_outputs`.
Sensing and estimation: the models of :mod:`spec_sensing`, :func:`sensing_layout`
(log keys), :class:`EstimatorStatus`, and for viewers :func:`object_poses`
(model / estimate / truth), :func:`estimate_ellipsoids`, :func:`sensor_rays`
(``Simulation.sensing`` is the task's sensing system, ``TickRecord.sensing`` a tick's values).
Extension points: :data:`CHARTS` / :class:`Chart` / :func:`register_chart`,
:data:`LAWS` / :class:`Law` / :func:`register_law`, :data:`MODES` /
:class:`Mode` / :func:`register_mode`, the tick :mod:`pipeline`, and the
pure hierarchy solver :func:`solve_lexicographic`.
"""

from __future__ import annotations

import numpy as _np

from .run.analysis import DependentRow, LevelAnalysis, SpecAnalysis, analyze, analyze_at, analyze_simulation
from .compile.charts import CHARTS, DEFAULT_CHART, Chart, PairPlan, get_chart, register_chart
from .compile.task import CompiledConstraint, CompiledFeature, CompiledTask, compile_task, resolve_frame
from .spec.errors import Issue, RobotNotFound, SaveError, TaskError, TaskspecError
from .control.hierarchy import Bounds, HardRows, LevelProblem, Solution, solve_lexicographic
from .run.introspect import (JointInfo, LimitHit, binding_limits, frame_placements, robot_frames, robot_joints,
                         singular_constraints)
from .control.kinematics import Kinematics
from .control.laws import LAWS, Law, RowTargets, get_law, register_law
from .control.laws.feedback import feedback
from .control.modes import MODES, Mode, get_mode, register_mode
from .tick.pipeline import STAGE_ORDER, Stage, TickContext
from .compile.poses import euler_zyx, pose_to_se3, wrap_angle
from .control.qp import QPBackend
from .run.recorder import Recorder
from .compile.robots import CATALOG, PROJECT_ROOT, build_system, erd_robots_dir, joint_limits, resolve_source
from .run.runner import RunLog, run_task, simulate, summarize, write_outputs
from .tick.simulation import Simulation, TickRecord, feature_poses
from .spec.base import FORMAT_VERSION
from .spec.task import ConstraintSpec, ControlSpec, RobotSpec, TaskSpec
from .spec.geometry import Pose
from .control.status import FLAG_LABELS, Flag, Status
from .spec.taskfile import (check_references, dumps, load_task, parse_task, process_umask, safe_task_path, save_task,
                       to_dict)
from .spec.templates import (Parameter, check_values, instantiate, instantiate_file, is_template, load_template,
                        template_description, template_parameters)
from .tick.phases import PhaseMachine
from .spec.checks import check_phases
from .spec.phases import SENSOR_SIGNALS, SIGNALS, UNCERTAINTY_SIGNALS, Phase, Transition
from .estimation.status import EstimatorStatus
from .run.display import Ellipsoid, ObjectPose, estimate_ellipsoids, object_poses, sensor_rays
from .sensing.layout import SensingLayout, SensingRecord, has_sensing, sensing_layout
from .run.report import nees_statistics
from .spec.sensing import (DistanceSensorSpec, EstimatorSpec, ForceSensorSpec, PoseSensorSpec, TruthSpec,
                           UncertaintySpec)
from .spec.checks import check_sensing

__all__ = [
    "EstimatorStatus", "Ellipsoid", "ObjectPose", "estimate_ellipsoids", "object_poses", "sensor_rays",
    "SensingLayout", "SensingRecord", "has_sensing", "sensing_layout", "nees_statistics", "DistanceSensorSpec",
    "EstimatorSpec", "ForceSensorSpec", "PoseSensorSpec", "TruthSpec", "UncertaintySpec", "check_sensing",  # sensing

    "DependentRow", "LevelAnalysis", "SpecAnalysis", "analyze", "analyze_at", "analyze_simulation",
    "Parameter", "check_values", "instantiate", "instantiate_file", "is_template", "load_template",
    "template_description", "template_parameters", "PhaseMachine", "check_phases", "Phase", "Transition",
    "CATALOG", "CHARTS", "Bounds", "Chart", "CompiledConstraint", "CompiledFeature", "CompiledTask",
    "ConstraintSpec", "ControlSpec", "DEFAULT_CHART", "FLAG_LABELS", "FORMAT_VERSION", "Flag", "HardRows", "Issue",
    "Kinematics", "LAWS", "Law", "LevelProblem", "MODES", "Mode", "PROJECT_ROOT", "PairPlan", "Pose", "QPBackend",
    "Recorder", "RobotNotFound", "RobotSpec", "RowTargets", "RunLog", "STAGE_ORDER", "SaveError", "Simulation",
    "Solution", "Stage", "Status", "TaskError", "TaskSpec", "TaskspecError", "TickContext", "TickRecord",
    "build_system", "check_references", "compile_task", "dumps", "erd_robots_dir", "euler_zyx", "feature_poses",
    "feedback", "get_chart", "get_law", "get_mode", "joint_limits", "load_task", "parse_task", "pose_to_se3",
    "register_chart", "register_law", "register_mode", "resolve_frame", "resolve_source", "run_task",
    "process_umask", "safe_task_path", "save_task", "simulate", "solve_lexicographic", "summarize", "to_dict", "wrap_angle",
    "write_outputs",
    "JointInfo", "LimitHit", "binding_limits", "frame_placements", "robot_frames", "robot_joints",
    "singular_constraints",  # introspect: what the GUI asks
]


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
        import pinocchio as _pin

        self._pin = _pin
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
        pin, model, data = self._pin, self.model, self.data
        q = _np.asarray(q, dtype=float)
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
                out[n] = pin.SE3(_np.eye(3), _np.array(data.com[root]))
        return out


__all__ += ["anchor_placements", "AnchorPlacer"]  # for viewers: where object trees hang (robot frames and CoM parents)


# ---------------------------------------------------------------------- phases, for the GUI


def jump_to_phase(sim: Simulation, name: str, label: str = "user jump") -> dict:
    """Switch the simulation into phase ``name`` now, as a transition would
    (a changed target blends from the desired value it had), logged in
    ``sim.events`` with ``label`` as its monitor: the GUI's "jump to phase",
    for trying a phase out. A final or error phase ends the run as reaching
    it does (``sim.finished``); a jump out of an ended run starts the
    monitors again. Returns the event; ValueError names a phase that is not there."""
    import numpy as _np

    m = sim.phases
    if m is None:
        raise ValueError(f"phase: this task has no phases (cannot jump to '{name}')")
    if name not in m.names:
        raise ValueError(f"phase: no phase '{name}' (phases: {', '.join(m.names)})")
    to = m.names.index(name)
    plan = m.plans[to]
    m.pending = None
    if plan.final or plan.error:  # what the monitors do: the run ends, the last plan stays in command
        m.events.append({"tick": sim.n, "t": sim.t, "from": m.phase, "to": name, "monitor": label})
        m.finished = ("failure" if plan.error else "success", plan.message or f"reached phase '{name}'")
        return m.events[-1]
    F_m = sim.F_m
    ctx = TickContext(sim.n, sim.t, sim.q, sim.qdot, F_m=F_m if F_m is not None else _np.zeros(sim.task.n_force))
    ctx.kin = sim.kin
    m.finished = None
    m.enter(to, ctx, label)
    return m.events[-1]


def phase_snapshot(sim: Simulation) -> dict | None:
    """What an edit of a running task must not lose of its phases: the active
    phase, when it was entered, the events, the outcome (None: no phases)."""
    m = sim.phases
    if m is None:
        return None
    return {"phase": m.phase, "index": m.index, "count": len(m.names), "t_entry": m.clock.t_entry,
            "events": list(m.events), "finished": m.finished}


def resume_phase(sim: Simulation, snapshot: dict | None) -> bool:
    """Put a freshly built phase machine (``Simulation.set_task`` starts it in
    the initial phase) back where :func:`phase_snapshot` saw it, when the
    phase is still there (by name; by position if only its name changed).
    Returns whether it did."""
    m = sim.phases
    if m is None or snapshot is None:
        return False
    if snapshot["phase"] in m.names:
        index = m.names.index(snapshot["phase"])
    elif snapshot["count"] == len(m.names):
        index = snapshot["index"]
    else:
        return False
    if m.plans[index].final or m.plans[index].error:
        return False
    m.index = index
    m.clock.t_entry = snapshot["t_entry"]
    m.events[:] = snapshot["events"]
    m.finished = snapshot["finished"]
    return True


__all__ += ["jump_to_phase", "phase_snapshot", "resume_phase", "SIGNALS", "SENSOR_SIGNALS",
            "UNCERTAINTY_SIGNALS"]  # phases, for the GUI (what a threshold monitor may read)
