"""taskspec's headless core: task model, constraint Jacobians, prioritised QP
control, simulation and the runner. Imports no GUI code."""

from .compile import CompiledTask, compile_task
from .errors import Issue, SaveError, TaskError, TaskspecError
from .simulation import Simulation, TickRecord
from .spec import TaskSpec
from .taskfile import dumps, load_task, parse_task, safe_task_path, save_task, validate_spec

__all__ = [
    "CompiledTask", "compile_task", "Issue", "SaveError", "TaskError", "TaskspecError", "Simulation",
    "TickRecord", "TaskSpec", "dumps", "load_task", "parse_task", "safe_task_path", "save_task", "validate_spec",
]
