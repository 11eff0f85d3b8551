"""Exceptions of taskspec. Every error about a task file names the JSON path
of the bad value, e.g. ``constraints[2].target.period: must be > 0``."""

from __future__ import annotations

import difflib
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


def _cut(text: str, n: int) -> str:
    """A message holding a user's very long string, shortened in the middle."""
    return text if len(text) <= n else f"{text[: n * 2 // 3]} ... {text[-(n // 3) :]}"


class TaskError(TaskspecError):
    """A task (file or in-memory spec) is invalid; ``issues`` lists why.
    Paths and messages longer than a few hundred characters (a file's very
    long string quoted back) are shortened."""

    def __init__(self, issues: list[Issue] | Issue | str, *, source: str | None = None):
        if isinstance(issues, str):
            issues = [Issue("", issues)]
        elif isinstance(issues, Issue):
            issues = [issues]
        self.issues = [i if len(i.path) <= 200 and len(i.message) <= 500 else Issue(_cut(i.path, 200),
                                                                                     _cut(i.message, 500))
                       for i in issues]
        self.source = source
        head = f"{source}: " if source else ""
        super().__init__(head + "; ".join(str(i) for i in self.issues))


class RobotNotFound(TaskError):
    """A robot source names no known example-robot-data robot or URDF."""


class SaveError(TaskspecError):
    """A task could not be written (bad name, folder escape, I/O)."""


def nearest_names(wanted: str, known: list[str], n: int = 3) -> list[str]:
    """The names of ``known`` nearest to ``wanted``, for a "did you mean". A
    ``<robot>/<name>`` reference is compared on the part after the prefix,
    among that robot's names (``panda/hand`` finds ``panda/panda_hand``):
    names holding it whole first (shortest first), then the closest spellings."""
    robot, sep, local = wanted.partition("/")
    pool = [k for k in known if k.startswith(robot + "/")] if sep else list(known)
    if sep and not pool:
        pool = list(known)
    head = f"{robot}/" if sep and all(k.startswith(robot + "/") for k in pool) else ""
    locals_ = {k[len(head):]: k for k in pool}
    key = local if head else wanted
    if not key:
        return []
    whole = sorted((name for name in locals_ if key.lower() in name.lower()), key=len)
    close = difflib.get_close_matches(key, list(locals_), n=n, cutoff=0.5)
    out = list(dict.fromkeys(whole + close))[:n]
    return [locals_[x] for x in out]


def did_you_mean(wanted: str, known: list[str]) -> str:
    """ "; did you mean 'a' or 'b'?" for the nearest known names ("" if none is near)."""
    close = nearest_names(wanted, known)
    if not close:
        return ""
    return "; did you mean " + " or ".join(f"'{c}'" for c in close) + "?"


def unique_names(kind: str, items, issues: list[Issue]) -> dict[str, int]:
    """name -> index of the first item with it; every later duplicate becomes an
    issue at ``<kind>[i].name`` (shared by every list of the task model)."""
    seen: dict[str, int] = {}
    for i, it in enumerate(items):
        if it.name in seen:
            issues.append(Issue(f"{kind}[{i}].name", f"duplicate name '{it.name}' (also {kind}[{seen[it.name]}])"))
        seen.setdefault(it.name, i)
    return seen
