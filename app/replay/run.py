"""A finished run, read back from the folder ``taskspec run`` wrote: its
``summary.json``, ``log.npz`` and ``task.json`` (the task as it ran), the
task compiled again from that file (its relative robot and mesh paths
looked up in the folder the original task came from, ``task_folder`` of the
summary), and the checks that the log belongs to it.

Every way a folder can fail to be a replayable run is a :class:`ReplayError`
with a sentence that says what is wrong and what to do: no such folder, no
log, a run written before taskspec kept ``task.json``, a task.json edited
since (its hash is in the summary), a log whose arrays do not fit the task
(another task version, another robot), a file that cannot be read.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from taskspec.solver import TaskSpec, parse_task
from taskspec.solver.inspect import CompiledTask, compile_task


class ReplayError(ValueError):
    """A folder that cannot be replayed, with the reason."""


@dataclass
class Visit:
    """One stay in a phase: ticks [first, last] of the log."""

    phase: str
    first: int
    last: int


@dataclass
class Run:
    folder: Path
    summary: dict
    spec: TaskSpec
    task: CompiledTask
    arrays: dict[str, np.ndarray]
    visits: list[Visit] = field(default_factory=list)

    @property
    def t(self) -> np.ndarray:
        return self.arrays["t"]

    @property
    def q(self) -> np.ndarray:
        return self.arrays["q"]

    @property
    def ticks(self) -> int:
        return len(self.t)

    def label(self) -> str:
        s = self.summary
        return f"{self.folder.name}: {s.get('task', '?')} on {s.get('plant', '?')}, {s.get('outcome_line', '')}"

    def tick_at(self, t: float) -> int:
        """The last tick at or before time t [s] (clamped to the log)."""
        return int(np.clip(np.searchsorted(self.t, t + 1e-12, side="right") - 1, 0, self.ticks - 1))


def load_run(folder: str | Path) -> Run:
    """Read the run in ``folder`` (see the module docstring)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReplayError(f"'{folder}' is not a folder: give the --out folder of a taskspec run")
    log_file, summary_file, task_file = folder / "log.npz", folder / "summary.json", folder / "task.json"
    if not log_file.is_file():
        raise ReplayError(f"'{folder}' holds no taskspec run: there is no log.npz in it")
    try:
        summary = json.loads(summary_file.read_text(encoding="utf-8")) if summary_file.is_file() else {}
    except (OSError, ValueError) as e:
        raise ReplayError(f"'{summary_file}' cannot be read ({e})") from None
    if not isinstance(summary, dict):
        raise ReplayError(f"'{summary_file}' is not a taskspec summary")
    if not task_file.is_file():
        raise ReplayError(f"'{folder}' was written by an older taskspec, which did not keep the task beside "
                          "the log (no task.json): run the task again with taskspec run to replay it")
    try:
        text = task_file.read_text(encoding="utf-8")
        data = json.loads(text)
    except (OSError, ValueError) as e:
        raise ReplayError(f"'{task_file}' cannot be read ({e})") from None
    want = summary.get("task_sha256")
    if want and hashlib.sha256(text.encode()).hexdigest() != want:
        raise ReplayError(f"'{task_file}' was changed after the run (its hash is not the one summary.json "
                          "holds): the log would be shown on another task")
    base = summary.get("task_folder")
    base = Path(base) if isinstance(base, str) and Path(base).is_dir() else folder
    try:
        spec = parse_task(data, source=str(task_file), folder=base)
        task = compile_task(spec)
    except Exception as e:  # a task this taskspec does not accept any more (an older format, a moved robot)
        raise ReplayError(f"the task of this run ({task_file}) does not load in this taskspec: {e}") from None
    try:
        with np.load(log_file) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except Exception as e:
        raise ReplayError(f"'{log_file}' cannot be read ({type(e).__name__}: {e})") from None
    _check_fits(arrays, task, log_file)
    run = Run(folder, summary, spec, task, arrays)
    run.visits = _visits(run)
    return run


def _check_fits(a: dict, task: CompiledTask, log_file: Path) -> None:
    for key in ("t", "q"):
        if key not in a:
            raise ReplayError(f"'{log_file}' has no '{key}': not a taskspec log")
    T = len(a["t"])
    if T == 0:
        raise ReplayError(f"'{log_file}' holds no tick")
    if a["q"].ndim != 2 or a["q"].shape != (T, task.model.nq):
        raise ReplayError(f"the log does not belong to this task: its q is {a['q'].shape[1:] or 'scalar'} per tick, "
                          f"the task's robots have nq = {task.model.nq} (another task or task version)")
    if np.any(np.diff(a["t"]) <= 0):
        raise ReplayError(f"'{log_file}': its times do not increase")
    for c in task.constraints:
        z = a.get(f"{c.name}/z")
        if z is None or z.shape != (T, len(c.coords)):
            raise ReplayError(f"the log does not belong to this task: constraint '{c.name}' "
                              f"({len(c.coords)} coordinates) is not in it as such (another task version)")


def _visits(run: Run) -> list[Visit]:
    phase = run.arrays.get("phase")
    names = [p.name for p in run.spec.phases]
    if phase is None or not names:
        return []
    phase = phase.astype(int)
    cuts = np.flatnonzero(np.diff(phase)) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts - 1, [len(phase) - 1]])
    return [Visit(names[phase[s]] if 0 <= phase[s] < len(names) else f"#{phase[s]}", int(s), int(e))
            for s, e in zip(starts, ends)]


__all__ = ["ReplayError", "Run", "Visit", "load_run"]
