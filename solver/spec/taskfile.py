"""Reading, checking and writing task files (one parser, one writer; the parser
and its guards are in :mod:`.reading`, shared with templates).

The writer is canonical: ``dumps(loads(dumps(spec))) == dumps(spec)``, and a
file written by it reads back to an equal :class:`TaskSpec`. Defaults are not
written, so files stay short and say only what the author chose.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from .assets import SAVED_TASKS
from .errors import SaveError
from .base import FORMAT_VERSION
from .reading import (MAX_DEPTH, MAX_FILE_BYTES, decode, json_path, parse_json, parse_task, read_document,
                      read_file)
from .task import TaskSpec
from .templates import instantiate, is_template


def load_task(path: str | os.PathLike, *, max_ticks: int | None = None) -> TaskSpec:
    """Read, parse and check a task file (see :func:`parse_task`). Its
    relative URDF and mesh paths are looked up in the file's folder first,
    then in ``TASKSPEC_ROBOT_PATH`` and the shipped assets/; the spec
    remembers that folder (``spec.assets.task_folder``), the JSON it saves
    to does not hold it.

    A template (a document with top-level ``parameters``, wherever the key
    stands in the file) is instantiated with its defaults, after the same
    guards: a template is never read as a plain task."""
    path = Path(path)
    data = read_document(read_file(path), source=str(path))
    if is_template(data):
        return instantiate(data, source=str(path), folder=path.parent, max_ticks=max_ticks)
    return parse_task(data, source=str(path), max_ticks=max_ticks, folder=path.parent)


def shipped_tasks(folder: str | os.PathLike | None = None) -> list[Path]:
    """The files of the shipped task library: the names listed in
    ``saved_tasks/MANIFEST`` (one a line, '#' comments), so that a user's own
    file saved into saved_tasks/ is never taken for part of the library."""
    folder = Path(folder) if folder is not None else SAVED_TASKS
    names = []
    for line in (folder / "MANIFEST").read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            names.append(line)
    return [folder / n for n in names]


def to_dict(spec: TaskSpec) -> dict:
    """The task as the JSON document the writer saves (defaults left out, ``format`` first)."""
    d = spec.model_dump(mode="json", exclude_defaults=True)
    d.pop("format", None)
    return {"format": FORMAT_VERSION, **d}


def dumps(spec: TaskSpec) -> str:
    """The canonical JSON text of a task (2-space indent, trailing newline)."""
    return json.dumps(to_dict(spec), indent=2, allow_nan=False) + "\n"


FILE_MODE = 0o666
"""saved task files get this, less the process umask (0644 under the usual 022)"""


def process_umask() -> int:
    """The umask, read without changing it (``os.umask`` sets it: a race with
    other threads, e.g. the GUI's)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


def save_task(spec: TaskSpec, path: str | os.PathLike) -> Path:
    """Write atomically: a temporary file in the same folder, fsync, rename.
    A crash or an error never leaves a half-written task behind. The file gets
    the usual document permissions (0666 less the umask): mkstemp creates it
    0600, and a task file is a document to share, not a secret. The mode is
    set before the rename, so the file never exists under its name with 0600."""
    path = Path(path)
    text = dumps(spec)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            os.fchmod(fd, FILE_MODE & ~process_umask())
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    except OSError as e:
        raise SaveError(f"{path}: cannot write: {e.strerror}") from None
    return path


def safe_task_path(folder: str | os.PathLike, name: str) -> Path:
    """Resolve a user-given file name inside ``folder``; refuse anything that
    would leave it (``..``, absolute paths, symlinks out)."""
    if not name or name.strip() != name:
        raise SaveError(f"bad file name {name!r}")
    if not name.endswith(".json"):
        name += ".json"
    folder = Path(folder).resolve()
    candidate = (folder / name).resolve()
    if Path(name).is_absolute() or candidate.parent != folder:
        raise SaveError(f"'{name}' is outside the task folder {folder}")
    return candidate


__all__ = ["FILE_MODE", "MAX_DEPTH", "MAX_FILE_BYTES", "decode", "dumps", "json_path", "load_task", "parse_json",
           "parse_task", "process_umask", "read_document", "read_file", "safe_task_path", "save_task",
           "shipped_tasks", "to_dict"]
