"""The task being edited, its file, and its undo history (a part of
:class:`app.state.AppState`, under its lock).

Every change of the task goes through :meth:`Document.edit`: the edit is
applied to a copy (a JSON dict of the whole spec), re-validated with
``parse_task`` and compiled with ``compile_task``; only if both succeed does
it replace the task (and swap it into the running simulation). Otherwise the
task stays exactly as it was and the reason, with its JSON path, is
returned and said to the tab that made the edit. Nothing is held that the
task file does not hold: Save writes ``spec``.

Undo and redo: every accepted edit pushes the task it replaced (up to
:data:`UNDO_STEPS`); edits of one *group* (the updates of one gizmo drag,
the keystrokes typed into one field within :data:`TYPING_MERGE` seconds)
are one step. New and Open start a new history.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from taskspec.solver import FORMAT_VERSION, SaveError, TaskError, TaskSpec, instantiate, load_task, parse_task
from taskspec.solver.inspect import CompiledTask, compile_task, safe_task_path, shipped_tasks

from .files import Stamp, name_problem, write_task
from .messages import MessageBoard
from .runstate import RunState

EMPTY_TEMPLATE = "(empty)"
UNDO_STEPS = 200
"""task edits that can be undone (the issue asks for at least 100)"""
TYPING_MERGE = 1.5
"""[s] edits of one field closer together than this are one undo step (typing '0.25' is one edit)"""
_REFUSED = (TaskError, ValidationError, ValueError, KeyError, IndexError, TypeError)
"""what a bad edit raises (anything else is a bug in the edit, said as an internal error)"""


def describe_error(err: Exception) -> str:
    """One line per problem, each starting with the JSON path of the bad value."""
    if isinstance(err, TaskError):
        return "; ".join(str(i) for i in err.issues)
    if isinstance(err, ValidationError):
        return "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in err.errors())
    return f"{err}" if str(err) else type(err).__name__


def check_file_name(name: str, folder: Path | None = None) -> str | None:
    """Why a Save As name is refused (None: fine): empty, only an extension, hidden, or a name the
    file system of ``folder`` would refuse (:func:`app.files.name_problem`). The folder check is
    the core's."""
    stem = name[:-5] if name.endswith(".json") else name
    if not name.strip():
        return "give a file name"
    if not stem or stem.startswith("."):
        return f"'{name}' is only an extension or a hidden file: give the file a name"
    return name_problem(name, folder if folder is not None else Path("."))


def _shipped(path: Path) -> bool:
    """Whether ``path`` is a file of the shipped task library (saved_tasks/MANIFEST)."""
    try:
        return path in {p.resolve() for p in shipped_tasks()}
    except (OSError, ValueError):
        return False


@dataclass(frozen=True)
class SavePlan:
    """Where a Save (As) would write and what it would replace: ``question`` (None: nothing to
    ask) names the file; the write goes ahead only while the file is still ``stamp``."""

    path: Path
    stamp: Stamp | None
    question: str | None
    title: str = ""
    yes: str = "Save"
    """the button that answers the question"""


class Document:
    """``spec`` and its compiled ``task``, the file Save writes, the undo and redo stacks. An
    accepted change goes into ``run`` (the simulation) and tells the listeners (``emit('task',
    origin)``); what is refused is said on ``board``."""

    def __init__(self, spec: TaskSpec, task: CompiledTask, *, folder: str | Path, templates: str | Path, lock,
                 run: RunState, board: MessageBoard, emit: Callable[[str, object], None]):
        self.lock, self.run, self.board, self.emit = lock, run, board, emit
        self.folder = Path(folder)
        self.templates = Path(templates)
        self.spec, self.task = spec, task
        self.path: Path | None = None
        """the file Save writes: the one the task was opened from or last saved to (None: Save As first)"""
        self.stamp: Stamp | None = None
        """that file as it was when opened or saved: Save replaces it without asking only while it is so"""
        self.baseline: TaskSpec = spec
        """the task as last opened, made new or saved: unsaved changes are the difference"""
        self.revision = 0
        """bumped on every accepted change of the task"""
        self.loads = 0
        """bumped when a task is opened or made new"""
        self.undo_stack: list[tuple[TaskSpec, str]] = []
        self.redo_stack: list[tuple[TaskSpec, str]] = []
        self._group: object = None
        self._group_at = 0.0
        self.last_error = ""
        """why the last refused edit was refused"""

    @property
    def dirty(self) -> bool:
        return self.spec != self.baseline

    @property
    def filename(self) -> str | None:
        """the name of the file Save writes (None: not chosen yet)"""
        return self.path.name if self.path is not None else None

    def in_folder(self, path: Path) -> bool:
        return path.parent == self.folder.resolve()

    # ------------------------------------------------------------------ edits

    def edit(self, what: str, change: Callable[[dict], None], *, origin=None, group=None,
             merge: float = TYPING_MERGE) -> bool:
        """Apply ``change`` to a JSON dict of the whole task; keep the result
        only if it validates and compiles. Returns whether it was accepted
        (``last_error`` says why not). Consecutive accepted edits of one
        ``group`` (less than ``merge`` seconds apart) are one undo step."""
        with self.lock:
            data = self.spec.model_dump(mode="json")
            try:
                change(data)
                spec = parse_task(data)
            except _REFUSED as e:
                return self._refuse(what, describe_error(e), origin)
            except Exception as e:  # a bug in an edit must not take the GUI down either
                return self._refuse(what, f"internal error {type(e).__name__}: {e}", origin)
            if spec == self.spec:
                return True
            old = self.spec
            if not self._apply(spec, what, origin):
                return False
            now = time.monotonic()
            if group is None or group != self._group or now - self._group_at > merge:
                self.undo_stack.append((old, what))
                del self.undo_stack[:-UNDO_STEPS]
            self._group, self._group_at = group, now
            self.redo_stack.clear()
            self.emit("task", origin)
            return True

    def _refuse(self, what: str, reason: str, origin) -> bool:
        self.last_error = reason
        self.board.say(f"refused ({what}): {reason}", error=True, origin=origin)
        return False

    def _apply(self, spec: TaskSpec, what: str, origin) -> bool:
        """Compile ``spec`` and swap it into the simulation (False, and said, if it cannot)."""
        try:
            task = compile_task(spec)
        except _REFUSED as e:
            return self._refuse(what, describe_error(e), origin)
        except Exception as e:
            return self._refuse(what, f"internal error {type(e).__name__}: {e}", origin)
        try:
            self.run.adopt(task, self.task, self.spec, spec)
        except Exception as e:  # e.g. a QP solver that is not installed
            return self._refuse(what, describe_error(e), origin)
        self.spec, self.task = spec, task
        self.revision += 1
        self.board.drop_refusal(origin)
        return True

    def _step_history(self, source: list, target: list, verb: str, origin) -> bool:
        with self.lock:
            if not source:
                self.board.say(f"nothing to {verb}", origin=origin)
                return False
            spec, what = source.pop()
            current = self.spec
            if not self._apply(spec, f"{verb} {what}", origin):
                source.append((spec, what))
                return False
            target.append((current, what))
            self._group = None
            self.board.tell(f"{verb}: {what}", False, origin)
            self.emit("task", origin)
            return True

    def undo(self, *, origin=None) -> bool:
        return self._step_history(self.undo_stack, self.redo_stack, "undo", origin)

    def redo(self, *, origin=None) -> bool:
        return self._step_history(self.redo_stack, self.undo_stack, "redo", origin)

    def end_group(self) -> None:
        """The next edit starts a new undo step (a drag ended)."""
        with self.lock:
            self._group = None

    # ------------------------------------------------------------------ files

    def templates_list(self) -> list[str]:
        return [EMPTY_TEMPLATE] + sorted(p.name for p in self.templates.glob("*.json"))

    def folder_files(self) -> list[str]:
        return sorted(p.name for p in self.folder.glob("*.json")) if self.folder.is_dir() else []

    def parametric_templates(self) -> list[str]:
        """The templates with parameters (``templates/`` inside the task library)."""
        folder = self.templates / "templates"
        return sorted(p.name for p in folder.glob("*.json")) if folder.is_dir() else []

    def install(self, spec: TaskSpec, path: Path | None, what: str, origin, stamp: Stamp | None = None) -> None:
        """Make ``spec`` the task, from t = 0, with a new history (New, Open): Save writes ``path``
        (seen as ``stamp`` when it was read)."""
        task = compile_task(spec)
        sim, history = self.run.prepare(task)
        with self.lock:
            self.spec, self.task = spec, task
            self.run.install(sim, history)
            self.path, self.stamp = path, stamp
            self.baseline = spec
            self.revision += 1
            self.loads += 1
            self.undo_stack.clear()
            self.redo_stack.clear()
            self._group = None
            self.board.clear()
            self.board.tell(what, False, None)
            self.emit("task", origin)

    def open_path(self, path: str | Path, *, origin=None) -> bool:
        """Open any task file; Save writes that file (asking first if it is outside ``folder``)."""
        path = Path(path)
        try:
            path = path.resolve()
            stamp = Stamp.of(path)  # before reading: a change after the read shows as a change
            spec = load_task(path)
            self.install(spec, path, f"opened {path}", origin, stamp)
            return True
        except TaskError as e:
            self.board.say(f"cannot open {path.name}: {describe_error(e)}", error=True, origin=origin)
        except (OSError, ValueError) as e:
            self.board.say(f"cannot open {ascii(path.name)}: {e}", error=True, origin=origin)
        return False

    def open(self, name: str, *, origin=None) -> bool:
        try:
            path = safe_task_path(self.folder, name)
        except (SaveError, OSError, ValueError) as e:
            self.board.say(f"cannot open {ascii(name)}: {e}", error=True, origin=origin)
            return False
        return self.open_path(path, origin=origin)

    def new_from_parameters(self, template: str, values: dict, *, origin=None) -> bool:
        """A new, unnamed task: a parametric template instantiated with ``values`` (checked by the
        core: a bad value is said with its parameter and nothing changes)."""
        try:
            spec = instantiate(safe_task_path(self.templates / "templates", template), values)
            given = ", ".join(f"{k} = {v}" for k, v in values.items()) or "its defaults"
            self.install(spec, None, f"new task from template {template} ({given})", origin)
        except (TaskError, SaveError) as e:
            self.board.say(f"not built: template {template}: {describe_error(e)}", error=True, origin=origin)
            return False
        return True

    def new_from_template(self, template: str, *, origin=None) -> bool:
        """A new, unnamed task: a copy of a library task (or an empty one)."""
        if template == EMPTY_TEMPLATE:
            spec = TaskSpec(format=FORMAT_VERSION, name="untitled")
        else:
            try:
                spec = load_task(safe_task_path(self.templates, template))
            except (TaskError, SaveError) as e:
                self.board.say(f"cannot use template {template}: {describe_error(e)}", error=True, origin=origin)
                return False
        try:
            self.install(spec, None, f"new task from template {template}", origin)
        except TaskError as e:
            self.board.say(f"template {template} does not compile: {describe_error(e)}", error=True, origin=origin)
            return False
        return True

    def save_plan(self, name: str | None) -> tuple[SavePlan | None, str]:
        """(plan, '') for Save (``name`` None: the task's own file) or Save As ``name`` (in
        ``folder``), or (None, why not). The plan's question, if any, names the file: a file that
        exists and is not the task's own file as it was opened or saved, or the task's own file
        outside ``folder``."""
        if not self.spec.name.strip():
            return None, "the task has no name: give it one in the Task tab"
        if name is None:
            if self.path is None:
                return None, "choose a file name (Save As) first"
            path = self.path
        else:
            why = check_file_name(name, self.folder)
            if why:
                return None, why
            try:
                path = safe_task_path(self.folder, name)
            except SaveError as e:
                return None, str(e)
            except (OSError, ValueError) as e:
                return None, f"{ascii(name)}: {e}"
        try:
            stamp = Stamp.of(path)
        except OSError as e:
            return None, f"{path}: {e.strerror or e}"
        own = path == self.path and stamp == self.stamp
        question = title = None
        yes = "Save"
        if stamp is not None and not own:
            why = ("it changed on disk since this task was opened or saved" if path == self.path
                   else "it is another file than the one this task was opened from")
            title, yes = f"Overwrite {path.name}?", "Overwrite"
            question = (f"`{path}` exists and {why}: its contents will be replaced by this task "
                        "(its permissions are kept).")
        elif stamp is not None and _shipped(path):
            title, yes = f"Overwrite {path.name}, a task of the shipped library?", "Overwrite"
            question = (f"`{path}` is a task of the shipped library (saved_tasks/MANIFEST: the tests and the "
                        "golden logs use it): its contents will be replaced by this task. Save As keeps it.")
        elif not self.in_folder(path):
            title = f"Save to {path.name}, outside the task folder?"
            question = (f"This task was opened from `{path}`, outside the task folder `{self.folder}`. Save writes "
                        f"that file{' (its permissions are kept)' if stamp else ''}; Save As writes into the folder.")
        return SavePlan(path, stamp, question, title or "", yes), ""

    def save(self, name: str | None = None, *, origin=None, confirmed: SavePlan | None = None) -> Path | None:
        """Write the task atomically: Save (``name`` None) to its own file, Save As into
        ``folder``. A write the plan asks about (:meth:`save_plan`) goes ahead only if
        ``confirmed`` is that plan, and the file is still as it was when the question was asked."""
        with self.lock:
            plan, why = self.save_plan(name)
            if plan is None:
                self.board.say(f"not saved: {why}", error=True, origin=origin)
                return None
            if plan.question is not None:
                if confirmed is None or confirmed.path != plan.path:
                    self.board.say(f"not saved: {plan.title} (it was not confirmed)", error=True, origin=origin)
                    return None
                if confirmed.stamp != plan.stamp:
                    self.board.say(f"not saved: {plan.path} changed since the question: nothing written; "
                                   "save again to be asked again", error=True, origin=origin)
                    return None
            path = plan.path
            try:
                write_task(self.spec, path, replace=plan.stamp is not None)
                stamp = Stamp.of(path)
            except (SaveError, OSError) as e:
                self.board.say(f"not saved: {e}", error=True, origin=origin)
                return None
            self.path, self.stamp = path, stamp
            self.baseline = self.spec
            self.board.tell(f"saved {path}", False, origin)
            self.emit("task", origin)
            return path
