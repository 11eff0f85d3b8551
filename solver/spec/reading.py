"""Reading a task document: bytes to text to JSON to a checked :class:`TaskSpec`,
with every guard a file from an untrusted hand needs (one parser for task
files and templates alike).

- the size (:data:`MAX_FILE_BYTES`, :func:`read_file`), UTF-8 (:func:`decode`),
  nesting (:data:`MAX_DEPTH`), integer length, NaN and infinity, lone
  surrogates and duplicate keys (:func:`parse_json`), each refused with where
  it is (a JSON path, or a line and column);
- strict types: numbers are JSON numbers (``"5"`` is not a number, ``1.5`` is
  not an integer, ``true`` is neither);
- an unknown key is refused with the nearest known one ("did you mean");
- then the references between the parts (:func:`check_references`).
"""

from __future__ import annotations

import difflib
import json
import os
import re
import types
import typing
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from .assets import reading_from, set_task_folder
from .checks import check_references
from .errors import Issue, TaskError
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


_STRICT_NUMBER = {"float_type": "a number is written without quotes, and true / false are not numbers",
                  "int_type": "an integer is written without quotes or a fraction",
                  "int_from_float": "an integer is written without a fraction"}
"""the strict number errors, and what a file must write instead"""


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
        if e["type"] in _STRICT_NUMBER and isinstance(e.get("input"), (str, bool)):
            msg = f"{msg}: {_STRICT_NUMBER[e['type']]}"
        if "input" in e and e["type"] not in ("missing",) and not isinstance(e["input"], (dict, list)):
            msg = f"{msg} (got {_short(repr(e['input']))})"
        elif e["type"] == UNKNOWN_KIND and isinstance(e.get("input"), dict):  # the kind's name, not the whole item
            key = e["ctx"]["key"]
            msg = f"{msg} (got {_short(repr(e['input'][key]))})" if key in e["input"] else f"{msg} (no '{key}')"
        if e["type"] == "extra_forbidden" and loc and isinstance(loc[-1], str):
            msg = _unknown_key(loc, msg)
        issue = Issue(json_path(loc, data), msg)
        if issue not in issues:
            issues.append(issue)
    return issues


def _members(t: Any) -> list[Any]:
    """The types a value of annotation ``t`` may be: Annotated, Optional and unions unwrapped."""
    origin = typing.get_origin(t)
    if origin is typing.Annotated:
        return _members(typing.get_args(t)[0])
    if origin is typing.Union or origin is types.UnionType:
        return [m for a in typing.get_args(t) for m in _members(a)]
    return [t]


def _tag_matches(model: type[BaseModel], tag: str) -> bool:
    """Whether ``tag`` (a discriminated union's part of a pydantic location: 'sine', 'force_sensor') names ``model``."""
    for f in model.model_fields.values():
        for m in _members(f.annotation):
            if typing.get_origin(m) is typing.Literal and any(
                    isinstance(a, str) and tag in (a, f"{a}_sensor", f"{a}_plant") for a in typing.get_args(m)):
                return True
    return False


def _step(types_: list[Any], part: Any) -> list[Any]:
    out: list[Any] = []
    models = [t for t in types_ if isinstance(t, type) and issubclass(t, BaseModel)]
    if isinstance(part, str) and models and not any(part in m.model_fields or any(
            f.alias == part for f in m.model_fields.values()) for m in models):
        return [m for m in models if _tag_matches(m, part)] or types_  # a union's tag, not a key
    for t in types_:
        origin, args = typing.get_origin(t), typing.get_args(t)
        if isinstance(t, type) and issubclass(t, BaseModel) and isinstance(part, str):
            for name, f in t.model_fields.items():
                if part in (name, f.alias):
                    out.extend(_members(f.annotation))
        elif origin in (list, tuple) and isinstance(part, int) and args:
            out.extend(_members(args[0]))
        elif origin is dict and isinstance(part, str) and len(args) == 2:
            out.extend(_members(args[1]))
    return out


def _unknown_key(loc: tuple[Any, ...], msg: str) -> str:
    """The message of a key no model has, with the nearest key the model at its place has."""
    at: list[Any] = [TaskSpec]
    for part in loc[:-1]:
        at = _step(at, part)
        if not at:
            return msg
    known = sorted({f.alias or name for m in at if isinstance(m, type) and issubclass(m, BaseModel)
                    for name, f in m.model_fields.items()})
    if not known:
        return msg
    key = str(loc[-1])
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6) or \
        difflib.get_close_matches(key.lower().replace("-", "_"), known, n=1, cutoff=0.6)
    head = f"unknown key '{_short(key)}'"
    if close:
        return f"{head}: did you mean '{close[0]}'?"
    return f"{head}; known here: {', '.join(known)}" if len(known) <= 20 else head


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
    """Values the parser marked (NaN, huge integers, keys given twice) and
    strings that are not valid Unicode (lone surrogates from \\ud800
    escapes), with their JSON paths; for a document built in code (a dict),
    also NaN, infinity, huge integers and nesting deeper than
    :data:`MAX_DEPTH`. Iterative, so any depth is safe."""
    issues: list[Issue] = []
    stack: list[tuple[str, Any, int]] = [("", data, 0)]
    while stack and len(issues) < 20:
        path, v, depth = stack.pop()
        if isinstance(v, (dict, list)) and depth >= MAX_DEPTH:
            issues.append(Issue(path, f"nested more than {MAX_DEPTH} levels deep (a task nests at most "
                                      f"{MAX_DEPTH} levels)"))
        elif isinstance(v, dict):
            for k, x in v.items():
                k = k if isinstance(k, str) else str(k)
                p = f"{path}.{_short(k)}" if path else _short(k)
                if _bad_unicode(k):
                    issues.append(Issue(path, f"the key {_short(ascii(k))} is not valid Unicode (a lone surrogate)"))
                stack.append((p, x, depth + 1))
        elif isinstance(v, list):
            stack.extend((f"{path}[{i}]", x, depth + 1) for i, x in enumerate(v))
        elif isinstance(v, _NotJSON):
            issues.append(Issue(path, v.why))
        elif isinstance(v, str) and _bad_unicode(v):
            issues.append(Issue(path, f"{_short(ascii(v))} is not valid Unicode (a lone surrogate)"))
        elif isinstance(v, float) and not np.isfinite(v):
            issues.append(Issue(path, f"{v} is not a JSON number (numbers in a task are finite)"))
        elif isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 66:
            issues.append(Issue(path, f"an integer of about {int(v.bit_length() * 0.30103) + 1} digits is out "
                                      "of range"))
    return sorted(issues, key=lambda i: i.path)


def _bad_unicode(s: str) -> bool:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def _pairs(pairs: list[tuple[str, Any]]) -> dict:
    """A JSON object; a key given twice gets a mark in place of its values
    (reported at its JSON path by :func:`_check_tree`: the last one does not
    silently win)."""
    out: dict = {}
    counts: dict[str, int] = {}
    for k, v in pairs:
        counts[k] = counts.get(k, 0) + 1
        out[k] = v
    for k, n in counts.items():
        if n > 1:
            out[k] = _NotJSON(f"the key '{_short(k)}' is given {n} times (a key appears once in an object)")
    return out


def parse_json(text: str, *, source: str | None = None) -> Any:
    """The JSON value of a task file's text; raises :class:`TaskError` saying
    where the text is not a task's JSON (syntax, nesting, NaN, huge integers,
    a key given twice)."""
    deep = _too_deep(text)
    if deep is not None:
        raise TaskError([deep], source=source)
    try:
        data = json.loads(text, parse_int=_parse_int, parse_constant=_parse_constant, object_pairs_hook=_pairs)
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


def read_file(path: str | os.PathLike) -> bytes:
    """The bytes of a task or template file, at most :data:`MAX_FILE_BYTES`;
    raises :class:`TaskError` (the file as source) if it cannot be read or is larger."""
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
    return data


def read_document(data: dict | str | bytes, *, source: str | None = None) -> dict:
    """A task or template document (a JSON object) from UTF-8 bytes, text or a
    dict, through every guard of :func:`parse_json` (a dict: its values and
    its depth); raises :class:`TaskError` saying where."""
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
    return data


def _json_value(v: Any) -> Any:
    """json.dumps's fallback for what code (not a file) may put in a document: numpy scalars and arrays."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, BaseModel):
        return v.model_dump(mode="json", by_alias=True)
    raise TypeError(f"{type(v).__name__} is not a JSON value")


def _validate(data: dict) -> TaskSpec:
    """TaskSpec from a document, strictly: the document is validated as the JSON it
    is (``"5"`` is not a number, ``1.5`` not an integer, ``true`` neither), while
    arrays still make tuples and objects models, as a file's JSON does."""
    try:
        text = json.dumps(data, default=_json_value, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise TaskError([Issue("", f"not a JSON document: {_short(str(e), 120)}")]) from None
    return TaskSpec.model_validate_json(text, strict=True)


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
    data = read_document(data, source=source)
    if max_ticks is not None:
        control = data.get("control", {})
        if isinstance(control, dict):
            data = {**data, "control": {**control, "max_ticks": max_ticks}}
    where = Path(os.path.abspath(folder)) if folder is not None else None
    try:
        with reading_from(where):
            spec = _validate(data)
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


