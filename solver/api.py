"""The public API of taskspec's core, re-exported by ``taskspec.solver``:
what a user needs to load, check, run and extend a task.

    import taskspec.solver as ts

    spec = ts.load_task("saved_tasks/seam_following.json")   # or build one: taskspec.solver.model
    sim = ts.Simulation(spec)
    rec = sim.step()            # a TickRecord: z, z_d, errors, forces, Status, Flag, the phase
    log = ts.simulate(spec)     # the whole run; ts.run_task writes the log, summary and plots

Four surfaces, nothing else is public:

- ``taskspec.solver`` (this module): task files, running, analysis, and the
  ``register_*`` functions with the base class of each kind;
- ``taskspec.solver.model``: every value object of a task file;
- ``taskspec.solver.inspect``: what viewers and tools ask about a task (robot
  frames and joints, object poses, the registries, file locations);
- ``taskspec.solver.sweep``: Monte-Carlo sweeps of a task (``taskspec sweep``).
"""

from __future__ import annotations

import os
from pathlib import Path

from .compile.charts import Chart, register_chart, safe_radius
from .compile.task import compile_task
from .control.laws import Law, register_law
from .control.modes import Mode, register_mode
from .control.status import Flag, Status
from .estimation import Filter, ProcessModel, register_estimator, register_process_model
from .run.analysis import SpecAnalysis, analyze_at, analyze_simulation
from .run.runner import RunLog, run_task, simulate
from .sensing import SensorModel, register_sensor
from .spec.base import FORMAT_VERSION
from .spec.checks import check_references
from .spec.errors import Issue, RobotNotFound, SaveError, TaskError, TaskspecError
from .spec.task import TaskSpec
from .spec.taskfile import dumps, load_task, parse_task, save_task, to_dict
from .spec.templates import instantiate_file, instantiate as _instantiate, load_template, template_parameters
from .tick.phases import MonitorKind, register_monitor
from .plants import Plant, register_plant
from .run.simulation import Simulation
from .sensing.readings import Reading, ReadingError, Wrench
from .tick.command import Command
from .tick.controller import Controller
from .tick.record import TickRecord


def validate(task: TaskSpec | dict | str | os.PathLike, *, compile: bool = True) -> list[Issue]:
    """Every problem of a task, each with its JSON path (``constraints[2].coords[1]: ...``);
    [] when it is valid. ``task``: a :class:`TaskSpec`, a dict, or a file path. With
    ``compile`` (the default) the robots are loaded too, and their frames, joints and the gains
    against control.dt are checked (what a run would refuse)."""
    try:
        if isinstance(task, (str, os.PathLike)):
            task = load_task(task)
        elif isinstance(task, dict):
            task = parse_task(task)
        else:
            issues = check_references(task)
            if issues:
                return issues
        if compile:
            compile_task(task)
    except TaskError as e:
        return list(e.issues)
    return []


def instantiate(template: dict | str | os.PathLike, values: dict | None = None, *,
                source: str | None = None) -> TaskSpec:
    """A plain task from a template (a file path or its parsed JSON) with ``values`` for its
    parameters (defaults for the rest). TaskError names a bad value with its JSON path
    (and ``source``, the file it came from, if given)."""
    if isinstance(template, (str, os.PathLike)):
        return instantiate_file(Path(template), values)
    return _instantiate(template, values, source=source)


def analyze(subject: Simulation | TaskSpec | str | os.PathLike, t: float | None = None, **kw) -> SpecAnalysis:
    """The specification analysis (per priority level: rank, redundant and conflicting rows by
    name, free joint-space DOF): of a running :class:`Simulation` at its last tick, or of a task
    (spec or file) simulated from its initial state to time ``t`` [s] (default 0)."""
    if isinstance(subject, Simulation):
        return analyze_simulation(subject, **kw)
    return analyze_at(subject, t, **kw)


__all__ = [
    # task files
    "load_task", "parse_task", "save_task", "dumps", "to_dict", "validate", "instantiate", "load_template",
    "template_parameters", "TaskSpec", "FORMAT_VERSION",
    # errors
    "TaskspecError", "TaskError", "Issue", "SaveError", "RobotNotFound",
    # running and analysis
    "Simulation", "TickRecord", "Status", "Flag", "simulate", "run_task", "RunLog", "analyze", "SpecAnalysis",
    # the controller on its own, for any robot loop
    "Controller", "Command", "Reading", "Wrench", "ReadingError", "Plant", "register_plant",
    # extension points: a kind is a subclass of its base and one register_* call
    "Chart", "register_chart", "safe_radius", "Law", "register_law", "Mode", "register_mode", "SensorModel", "register_sensor",
    "ProcessModel", "register_process_model", "MonitorKind", "register_monitor", "Filter", "register_estimator",
]
