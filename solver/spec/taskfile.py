"""Reading, checking and writing task files (one parser, one writer).

The writer is canonical: ``dumps(loads(dumps(spec))) == dumps(spec)``, and a
file written by it reads back to an equal :class:`TaskSpec`. Defaults are not
written, so files stay short and say only what the author chose.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from .assets import SAVED_TASKS, reading_from, set_task_folder
from .checks import check_references
from .errors import Issue, SaveError, TaskError
from .base import FORMAT_VERSION
from .profiles import PROFILE_TAGS
from .geometry import SHAPE_TAGS
from .task import TaskSpec

from .kinds import UNKNOWN_KIND
from .registry import MONITORS, PLANTS, SENSORS
from .sensing import MOTION_TAGS



def _tags() -> frozenset[str]:
    """The tags of the document's discriminated unions, which pydantic puts in an error's location
    and a JSON path leaves out (the registered monitor and sensor kinds among them)."""
    return PROFILE_TAGS | SHAPE_TAGS | MOTION_TAGS | frozenset(MONITORS) | frozenset(f"{k}_sensor" for k in SENSORS) \
        | frozenset(f"{k}_plant" for k in PLANTS) | {"none"}


MAX_FILE_BYTES = 16 * 2**20
"""a task file is at most 16 MiB"""
MAX_DEPTH = 32
"""a task file nests objects and arrays at most this deep (the shipped ones: 6)"""

_BRANCH = re.compile(r"(constrained-)?(float|int|str|bool|none)|[a-z\-]*\[.*\]")
"""a member of a plain union in a pydantic location (``float``, ``list[constrained-float]``): not a key of the file"""


def _short(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


_MISSING = object()


def json_path(loc: tuple[Any, ...], data: Any = _MISSING) -> str:
    """('constraints', 2, 'target', 'sine', 'period') -> 'constraints[2].target.period'.

    Pydantic inserts the tag of a discriminated union (and the member of a
    plain union, ``float`` or ``list[float]``) into the location; the file
    has no such key, so it is dropped. Given the validated ``data``, a part
    that is a key of the file there is kept even if it reads like a tag
    (``simulation.force_sensor``). Very long keys are shortened."""
    out = ""
    node = data
    tags = _tags()
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            node = node[part] if isinstance(node, list) and 0 <= part < len(node) else _MISSING
            continue
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif part in tags or str(part).startswith(("function-", "union[", "tagged-union[")) \
                or _BRANCH.fullmatch(str(part)):
            continue
        else:
            node = _MISSING
        out += ("." if out else "") + _short(str(part))
    return out


def _union_member(loc: tuple[Any, ...], data: Any = _MISSING) -> tuple[str, bool] | None:
    """(JSON path of the union's value, whether the member is the list one) if loc goes through a plain union."""
    for i, part in enumerate(loc):
        if isinstance(part, str) and _BRANCH.fullmatch(part):
            return json_path(loc[:i], data), part.startswith(("list[", "tuple["))
    return None


def _issues_from_validation(err: ValidationError, data: Any = _MISSING) -> list[Issue]:
    errors = err.errors()
    # A number-or-list field (Scalars) reports one error per union member;
    # keep the member's that matches what the file holds: the list member's
    # if the value is a list, else the number member's.
    scalar_given = set()
    for e in errors:
        m = _union_member(tuple(e["loc"]), data)
        if m is not None and m[1] and e["type"] == "list_type" and not isinstance(e.get("input"), list):
            scalar_given.add(m[0])
    issues = []
    for e in errors:
        loc = tuple(e["loc"])
        m = _union_member(loc, data)
        if m is not None and m[1] == (m[0] in scalar_given):
            continue  # the other member's complaint
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if "input" in e and e["type"] not in ("missing",) and not isinstance(e["input"], (dict, list)):
            msg = f"{msg} (got {_short(repr(e['input']))})"
        elif e["type"] == UNKNOWN_KIND and isinstance(e.get("input"), dict):  # the kind's name, not the whole item
            key = e["ctx"]["key"]
            msg = f"{msg} (got {_short(repr(e['input'][key]))})" if key in e["input"] else f"{msg} (no '{key}')"
        issue = Issue(json_path(loc, data), msg)
        if issue not in issues:
            issues.append(issue)
    return issues


class _NotJSON:
    """What the parser puts where the text holds something a task cannot
    hold (NaN, Infinity, an integer of hundreds of digits); reported with its
    JSON path before validation."""

    __slots__ = ("why",)

    def __init__(self, why: str):
        self.why = why


def _parse_int(text: str):
    if len(text.lstrip("-")) > 20:
        return _NotJSON(f"an integer of {len(text.lstrip('-'))} digits is out of range")
    return int(text)


def _parse_constant(name: str):
    return _NotJSON(f"{name} is not a JSON number (numbers in a task are finite)")


def _position(text: str, i: int) -> str:
    line = text.count("\n", 0, i) + 1
    col = i - (text.rfind("\n", 0, i) + 1) + 1
    return f"line {line} column {col}"


def _too_deep(text: str) -> Issue | None:
    """Nesting deeper than MAX_DEPTH, found without recursion (the json
    module would raise RecursionError on thousands of levels)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return None
    codes = np.frombuffer(text.encode("utf-32-le", "surrogatepass"), dtype=np.uint32)
    idx = np.arange(len(codes))
    # a quote opens or closes a string unless an odd number of backslashes precede it
    backslash = codes == ord("\\")
    last_other = np.maximum.accumulate(np.where(backslash, -1, idx))
    run = idx - 1 - np.concatenate(([-1], last_other[:-1]))  # backslashes right before each character
    quote = (codes == ord('"')) & (run % 2 == 0)
    inside = (np.cumsum(quote) - quote) % 2 == 1  # in a string (its opening quote excluded, closing included)
    step = np.zeros(len(codes), dtype=np.int32)
    step[(codes == ord("[")) | (codes == ord("{"))] = 1
    step[(codes == ord("]")) | (codes == ord("}"))] = -1
    step[inside] = 0
    depth = np.cumsum(step)
    deep = np.flatnonzero(depth > MAX_DEPTH)
    if not len(deep):
        return None
    return Issue("", f"nested {int(depth.max())} levels deep at {_position(text, int(deep[0]))} (a task nests at "
                     f"most {MAX_DEPTH} levels)")


def _check_tree(data: Any) -> list[Issue]:
    """Values the parser marked (NaN, huge integers) and strings that are
    not valid Unicode (lone surrogates from \\ud800 escapes), with their
    JSON paths; iterative, so any depth is safe."""
    issues: list[Issue] = []
    stack: list[tuple[str, Any]] = [("", data)]
    while stack and len(issues) < 20:
        path, v = stack.pop()
        if isinstance(v, dict):
            for k, x in v.items():
                k = k if isinstance(k, str) else str(k)
                p = f"{path}.{_short(k)}" if path else _short(k)
                if _bad_unicode(k):
                    issues.append(Issue(path, f"the key {_short(ascii(k))} is not valid Unicode (a lone surrogate)"))
                stack.append((p, x))
        elif isinstance(v, list):
            stack.extend((f"{path}[{i}]", x) for i, x in enumerate(v))
        elif isinstance(v, _NotJSON):
            issues.append(Issue(path, v.why))
        elif isinstance(v, str) and _bad_unicode(v):
            issues.append(Issue(path, f"{_short(ascii(v))} is not valid Unicode (a lone surrogate)"))
    return sorted(issues, key=lambda i: i.path)


def _bad_unicode(s: str) -> bool:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def parse_json(text: str, *, source: str | None = None) -> Any:
    """The JSON value of a task file's text; raises :class:`TaskError` saying
    where the text is not a task's JSON (syntax, nesting, NaN, huge integers)."""
    deep = _too_deep(text)
    if deep is not None:
        raise TaskError([deep], source=source)
    try:
        data = json.loads(text, parse_int=_parse_int, parse_constant=_parse_constant)
    except json.JSONDecodeError as e:
        raise TaskError([Issue("", f"not valid JSON: {e.msg} at line {e.lineno} column {e.colno}")],
                        source=source) from None
    except (RecursionError, ValueError) as e:  # pragma: no cover - _too_deep and _parse_int come first
        raise TaskError([Issue("", f"not a task's JSON: {_short(str(e), 120)}")], source=source) from None
    issues = _check_tree(data)
    if issues:
        raise TaskError(issues, source=source)
    return data


def decode(data: bytes, *, source: str | None = None) -> str:
    """UTF-8 text of a task file (a leading BOM is allowed); raises
    :class:`TaskError` with the position of the first byte that is not UTF-8."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        head = data[: e.start]
        line = head.count(b"\n") + 1
        col = e.start - (head.rfind(b"\n") + 1) + 1
        raise TaskError([Issue("", f"not UTF-8 text: byte 0x{data[e.start]:02x} at line {line} column {col} "
                                   f"(offset {e.start})")], source=source) from None


def parse_task(data: dict | str | bytes, *, source: str | None = None, max_ticks: int | None = None,
               folder: str | os.PathLike | None = None) -> TaskSpec:
    """Build and check a :class:`TaskSpec` from JSON text (str or UTF-8
    bytes) or a dict. ``max_ticks`` overrides the file's control.max_ticks
    (``taskspec run --max-ticks``). ``folder`` is the folder the task's
    relative URDF and mesh paths are looked up in first (:func:`load_task`
    passes the task file's; None: the task has no folder, only
    ``TASKSPEC_ROBOT_PATH`` and the shipped assets/ are searched); the spec
    remembers it (``spec.assets.task_folder``) without saving it.

    Raises :class:`TaskError` listing every problem with its JSON path."""
    if isinstance(data, bytes):
        data = decode(data, source=source)
    if isinstance(data, str):
        data = parse_json(data, source=source)
    elif isinstance(data, dict):
        issues = _check_tree(data)
        if issues:
            raise TaskError(issues, source=source)
    if not isinstance(data, dict):
        raise TaskError([Issue("", f"a task is a JSON object, got {type(data).__name__}")], source=source)
    if max_ticks is not None:
        control = data.get("control", {})
        if isinstance(control, dict):
            data = {**data, "control": {**control, "max_ticks": max_ticks}}
    where = Path(os.path.abspath(folder)) if folder is not None else None
    try:
        with reading_from(where):
            spec = TaskSpec.model_validate(data)
    except ValidationError as e:
        raise TaskError(_issues_from_validation(e, data), source=source) from None
    except RecursionError:  # pragma: no cover - parse_json refuses deep nesting first
        raise TaskError([Issue("", f"nested too deeply (a task nests at most {MAX_DEPTH} levels)")],
                        source=source) from None
    set_task_folder(spec, where)
    issues = check_references(spec)
    if issues:
        raise TaskError(issues, source=source)
    return spec


def load_task(path: str | os.PathLike, *, max_ticks: int | None = None) -> TaskSpec:
    """Read, parse and check a task file (see :func:`parse_task`). Its
    relative URDF and mesh paths are looked up in the file's folder first,
    then in ``TASKSPEC_ROBOT_PATH`` and the shipped assets/; the spec
    remembers that folder (``spec.assets.task_folder``), the JSON it saves
    to does not hold it."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise TaskError([Issue("", f"cannot read: {e.strerror}")], source=str(path)) from None
    except ValueError as e:  # an embedded NUL in the name
        raise TaskError([Issue("", f"cannot read: {e}")], source=ascii(str(path))) from None
    if len(data) > MAX_FILE_BYTES:
        raise TaskError([Issue("", f"larger than {MAX_FILE_BYTES // 2**20} MiB: not a task file")], source=str(path))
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
