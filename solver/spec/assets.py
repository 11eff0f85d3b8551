"""Where the files a task names are: robot descriptions and meshes.

A task names a file (a URDF, a mesh) by a relative path, looked up in this
order, the first folder holding it winning:

1. the folder of the task file it was read from (:func:`task_folder`; a task
   built in code or parsed from a dict has none);
2. each folder of the environment variable ``TASKSPEC_ROBOT_PATH``
   (:data:`ROBOT_PATH_VAR`, separated by ``os.pathsep`` like ROS's
   ``ROS_PACKAGE_PATH``; read at every lookup, not at import): a folder of
   packages, so ``pkg/urdf/arm.urdf`` there is ``<folder>/pkg/urdf/arm.urdf``
   and the URDF's ``package://pkg/...`` URIs resolve there too;
3. the shipped ``assets/`` folder, named from the project
   (``assets/robots/planar_3r.urdf``). It is package data: it lies beside
   ``solver/`` in the checkout and beside ``taskspec/solver`` in an installed
   package, so :data:`ASSETS` is found through the package, never through
   the current directory.

An absolute path, a ``..`` part or a file that resolves out of the folder it
was found in (a symbolic link) is refused with a message naming the path as
written and the folders the task may use; a shipped file is never named by
its resolved location.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .base import short as _short

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
"""the folder holding solver/, assets/ and saved_tasks/ (the checkout, or site-packages/taskspec)"""
ASSETS = PACKAGE_ROOT / "assets"
"""the shipped robot descriptions and meshes"""
SAVED_TASKS = PACKAGE_ROOT / "saved_tasks"
"""the shipped task library and its templates"""

ROBOT_PATH_VAR = "TASKSPEC_ROBOT_PATH"
"""the environment variable listing the user's folders of robot descriptions and meshes (``os.pathsep``-separated)"""

_FOLDER_ATTR = "_taskspec_folder"
"""the instance attribute a task read from a file keeps its folder in (not a field: not saved, not compared)"""

_READING_FROM: ContextVar[Path | None] = ContextVar("taskspec_reading_from", default=None)
"""the folder of the task file being parsed, for the wording of :func:`check_project_path`'s refusals"""


# --------------------------------------------------------------------------- the task's folder


def task_folder(spec: Any) -> Path | None:
    """The folder of the task file ``spec`` was read from (an absolute path),
    or None for a task built in code or parsed from a dict."""
    try:
        return vars(spec).get(_FOLDER_ATTR)
    except TypeError:  # no __dict__
        return None


def set_task_folder(spec: Any, folder: str | os.PathLike | None) -> Any:
    """Remember on ``spec`` (in place, and returned) the folder its relative
    file paths are looked up in first. It is kept as a plain instance
    attribute, not a pydantic field or private attribute, so it is not
    saved, not validated, and plays no part in ``==`` (pydantic compares
    fields and private attributes only); ``model_copy`` and ``deepcopy``
    carry it along, a dict dumped from the spec does not."""
    value = Path(os.path.abspath(folder)) if folder is not None else None
    object.__setattr__(spec, _FOLDER_ATTR, value)
    return spec


@contextmanager
def reading_from(folder: Path | None) -> Iterator[None]:
    """While a task file from ``folder`` is validated: its refusals of a file
    path name that folder among the ones the task may use."""
    token = _READING_FROM.set(folder)
    try:
        yield
    finally:
        _READING_FROM.reset(token)


# --------------------------------------------------------------------------- the folders


def robot_path() -> list[Path]:
    """The folders listed in ``TASKSPEC_ROBOT_PATH`` now, in order, as absolute
    paths (``~`` expanded, empty entries skipped); [] when it is not set."""
    raw = os.environ.get(ROBOT_PATH_VAR, "")
    out: list[Path] = []
    for entry in raw.split(os.pathsep):
        entry = entry.strip()
        if entry:
            p = Path(os.path.abspath(os.path.expanduser(entry)))
            if p not in out:
                out.append(p)
    return out


@dataclass(frozen=True)
class Place:
    """A folder a task's relative file paths are looked up in."""

    name: str
    """how a message names it: "the task file's folder /home/me/tasks", "the assets/ folder" """
    root: Path
    """the relative path is joined to this folder"""
    bound: Path
    """the file must lie under this folder, after symbolic links are resolved"""


def search_places(folder: str | os.PathLike | None = None) -> list[Place]:
    """Where a relative file path of a task from ``folder`` (None: not read
    from a file) is looked up, in order: that folder, each
    ``TASKSPEC_ROBOT_PATH`` folder, the shipped assets/ (named from the
    project: ``assets/...``)."""
    places = []
    if folder is not None:
        f = Path(os.path.abspath(folder))
        places.append(Place(f"the task file's folder {f}", f, f))
    places.extend(Place(f"the {ROBOT_PATH_VAR} folder {p}" + ("" if p.is_dir() else " (no such folder)"), p, p)
                  for p in robot_path())
    places.append(Place("the assets/ folder", PACKAGE_ROOT, ASSETS))
    return places


def _or(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def allowed_folders(folder: str | os.PathLike | None = None) -> str:
    """The folders a task from ``folder`` may name files in, as a message says them."""
    items = []
    if folder is not None:
        items.append(f"the task file's folder {Path(os.path.abspath(folder))}")
    env = robot_path()
    if env:
        items.append(f"a {ROBOT_PATH_VAR} folder ({', '.join(str(p) for p in env)})")
    else:
        items.append(f"a folder listed in {ROBOT_PATH_VAR} (not set)")
    items.append("the shipped assets/ folder (as 'assets/...')")
    return _or(items)


# --------------------------------------------------------------------------- checks and lookup


def check_project_path(path: str) -> str:
    """A file a task loads (a URDF, a mesh) is named by a relative path with
    '/' separators: no absolute path (nor ``~``, nor a drive letter), no
    '..' part, no backslash or control character, not a folder. Returns the
    path unchanged; raises ValueError saying why and naming the folders the
    task may use. Whether the file exists is :func:`asset_file`'s question."""
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in path) or "\\" in path:
        raise ValueError("a file path has no backslashes or control characters; use '/'")
    where = allowed_folders(_READING_FROM.get())
    if path.startswith(("/", "~")) or re.match(r"^[A-Za-z]:", path):
        raise ValueError(f"'{_short(path)}' is an absolute path: name a file by a path relative to {where}")
    parts = path.split("/")
    if ".." in parts:
        raise ValueError(f"'{_short(path)}' leaves its folder ('..'): name a file by a path relative to {where}")
    if not parts[-1] or all(p in ("", ".") for p in parts):
        raise ValueError(f"'{_short(path)}' does not name a file")
    return path


@dataclass(frozen=True)
class Found:
    """A file a task names, found."""

    path: Path
    """its absolute path, symbolic links resolved"""
    place: Place
    """the folder it was found in"""


def locate_file(relative: str, what: str = "file", folder: str | os.PathLike | None = None) -> Found:
    """Find the file a task names by ``relative`` (a URDF, a mesh) in
    :func:`search_places` order: the task file's ``folder`` (None: none),
    each ``TASKSPEC_ROBOT_PATH`` folder, the shipped assets/. The first
    folder holding it wins. ``what`` names the file in messages.

    Raises ValueError, naming the path as written: it is not a relative path
    (:func:`check_project_path`); it resolves out of the folder it is in (a
    symbolic link: never said where to); it is in none of them (every folder
    searched is listed)."""
    check_project_path(relative)
    rel = Path(relative)
    searched: list[str] = []
    for place in search_places(folder):
        candidate = place.root / rel
        if not candidate.is_relative_to(place.bound):  # the assets/ place: a path not starting with assets/
            continue
        searched.append(place.name)
        if not os.path.lexists(candidate):
            continue
        resolved = candidate.resolve()
        if not resolved.is_relative_to(place.bound.resolve()):
            raise ValueError(f"{what} '{_short(relative)}' leads out of {place.name} (a symbolic link?): a task "
                             f"loads files from {allowed_folders(folder)} only")
        if resolved.is_file():
            return Found(resolved, place)
    why = [f"not found in {_or(searched)}" if searched else "not found (the task was not read from a file)"]
    if rel.parts[0] != "assets":
        shipped = (ASSETS / rel).is_file()
        why.append("not under assets/ (a shipped file is named 'assets/...'" +
                   (f": did you mean 'assets/{_short(relative)}'?)" if shipped else ")"))
    if not robot_path():
        why.append(f"{ROBOT_PATH_VAR} is not set")
    raise ValueError(f"{what} '{_short(relative)}' " + "; ".join(why))


def asset_file(relative: str, what: str = "file", folder: str | os.PathLike | None = None) -> Path:
    """The absolute path of a file a task names (a URDF, a mesh): the first
    of the task file's ``folder`` (None: the task was not read from a file),
    the ``TASKSPEC_ROBOT_PATH`` folders and the shipped assets/ that holds it
    (:func:`locate_file`). Raises ValueError saying why not; the message
    names the file as written, never a resolved path outside its folder."""
    return locate_file(relative, what, folder).path


def package_dirs(found: Found) -> list[str]:
    """The folders Pinocchio resolves a URDF's ``package://<pkg>/<rest>`` URIs
    in (``<dir>/<pkg>/<rest>``), nearest first: the URDF's own folder and
    each parent up to the folder it was found in, then every
    ``TASKSPEC_ROBOT_PATH`` folder (the ROS convention: they hold packages),
    then the shipped assets/."""
    out: list[str] = []
    bound = found.place.bound.resolve()
    folder = found.path.parent
    while True:
        out.append(str(folder))
        if folder == bound or folder == folder.parent or not folder.is_relative_to(bound):
            break
        folder = folder.parent
    for p in [*robot_path(), ASSETS]:
        s = str(p.resolve())
        if s not in out:
            out.append(s)
    return out


# --------------------------------------------------------------------------- the meshes a URDF names


def mesh_roots(package_dirs: list[str] | tuple[str, ...] = (), extra: list[Path] | tuple[Path, ...] = ()
               ) -> list[Path]:
    """The folders a robot's meshes may be read from, symbolic links resolved: its
    package folders (the URDF's folder up to the folder it was found in; give none
    for a catalogue robot), ``extra`` (the example-robot-data folder), every
    ``TASKSPEC_ROBOT_PATH`` folder and the shipped assets/."""
    out: list[Path] = []
    for p in [*map(Path, package_dirs), *extra, *robot_path(), ASSETS]:
        r = Path(os.path.realpath(p))
        if r not in out:
            out.append(r)
    return out


def mesh_within(path: str | os.PathLike, roots: list[Path]) -> bool:
    """Whether the file at ``path`` lies, after every symbolic link is resolved, in one of ``roots``
    (:func:`mesh_roots`): what a GUI checks before it reads and sends a mesh a URDF names."""
    real = Path(os.path.realpath(path))
    return any(real.is_relative_to(r) for r in roots)


def _mesh_candidates(filename: str, urdf: Path, package_dirs: list[str] | tuple[str, ...]) -> list[Path]:
    """Every file a URDF's ``<mesh filename=...>`` may be read from, as Pinocchio looks it up:
    ``package://<pkg>/<rest>`` in each package folder, ``file://`` and absolute paths as they
    are, a relative path from the URDF's folder and each package folder."""
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        return [Path(d) / rest for d in package_dirs]
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    p = Path(filename)
    if p.is_absolute():
        return [p]
    return [urdf.parent / p, *(Path(d) / p for d in package_dirs)]


MAX_URDF_BYTES = 64 * 2**20
"""a URDF is at most 64 MiB"""


def urdf_mesh_issues(urdf: str | os.PathLike, package_dirs: list[str] | tuple[str, ...], roots: list[Path]
                     ) -> list[str]:
    """Why a URDF may not be loaded for what it names: every visual or
    collision ``<mesh filename=...>`` that would be read from outside
    ``roots`` (:func:`mesh_roots`; an absolute path, ``..`` parts or a
    symbolic link leading out), as a message naming the link and the
    filename as written. [] if every mesh is within (or is found nowhere:
    nothing is read)."""
    urdf = Path(urdf)
    try:
        if urdf.stat().st_size > MAX_URDF_BYTES:
            return [f"the URDF is larger than {MAX_URDF_BYTES // 2**20} MiB"]
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as e:
        return [f"cannot read the URDF: {_short(str(e), 120)}"]
    problems: list[str] = []
    for link in root.iter("link"):
        for kind in ("visual", "collision"):
            for el in link.iter(kind):
                for mesh in el.iter("mesh"):
                    filename = mesh.get("filename", "")
                    for c in _mesh_candidates(filename, urdf, package_dirs):
                        if os.path.lexists(c) and not mesh_within(c, roots):
                            problems.append(f"link '{_short(link.get('name', '?'))}' names the {kind} mesh "
                                            f"'{_short(filename, 120)}', which is outside the folders a robot's "
                                            "meshes may come from (its own folder and package folders, "
                                            f"{ROBOT_PATH_VAR}, assets/, example-robot-data)")
                            break
    return problems


__all__ = ["ASSETS", "Found", "PACKAGE_ROOT", "Place", "ROBOT_PATH_VAR", "SAVED_TASKS", "allowed_folders",
           "asset_file", "check_project_path", "locate_file", "mesh_roots", "mesh_within", "package_dirs",
           "reading_from", "robot_path", "search_places", "set_task_folder", "task_folder", "urdf_mesh_issues"]
