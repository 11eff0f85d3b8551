"""Exceptions of taskspec. Every error about a task file names the JSON path
of the bad value, e.g. ``constraints[2].target.period: must be > 0``."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Issue:
    """One problem in a task: where (JSON path) and what."""

    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class TaskspecError(Exception):
    """Base class of every error taskspec raises on purpose."""


class TaskError(TaskspecError):
    """A task (file or in-memory spec) is invalid; ``issues`` lists why."""

    def __init__(self, issues: list[Issue] | Issue | str, *, source: str | None = None):
        if isinstance(issues, str):
            issues = [Issue("", issues)]
        elif isinstance(issues, Issue):
            issues = [issues]
        self.issues = list(issues)
        self.source = source
        head = f"{source}: " if source else ""
        super().__init__(head + "; ".join(str(i) for i in self.issues))


class RobotNotFound(TaskError):
    """A robot source names no known example-robot-data robot or URDF."""


class SaveError(TaskspecError):
    """A task could not be written (bad name, folder escape, I/O)."""
