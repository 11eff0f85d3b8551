"""The GUI's one shared state: a task, its compiled form, one simulation.

It lives on the server, not per browser tab, so every tab sees the same task
and the same simulation (each tab has its own selection and camera: see
:mod:`app.session`). viser runs callbacks in a thread pool and the
simulation runs in its own thread, so everything here is guarded by one
re-entrant lock (re-entrant because assigning a handle's value from the
server runs its callbacks synchronously, in the same thread).

:class:`AppState` is the one name the rest of the GUI holds, a thin facade
over three parts that share the lock and the listeners:

- :class:`app.document.Document`: the task, its file, its edits (validated
  and compiled, or refused with the reason) and their undo / redo;
- :class:`app.runstate.RunState`: the simulation of the task and its
  controls (play, step, reset, speed, jump to a phase), the last tick, the
  plots' history, the tick statistics;
- :class:`app.messages.MessageBoard`: what each tab is told.

Its attributes and methods are the parts' (``state.spec`` is
``state.document.spec``, ``state.step()`` is ``state.run.step()``, ...).
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable
from pathlib import Path

from taskspec.solver import FORMAT_VERSION, TaskSpec
from taskspec.solver.inspect import compile_task

from .document import Document
from .messages import MessageBoard
from .runstate import RunState


def robots_signature(spec: TaskSpec) -> tuple:
    """What the camera framing depends on: which robots there are and where
    they stand (not their joint positions: moving a slider must not re-frame)."""
    return tuple((r.name, r.source, r.base, r.mount, r.base_pose) for r in spec.robots)


def _part(part: str, name: str) -> property:
    """An attribute (or method) of AppState that is ``name`` of its part ``part``."""
    return property(lambda self: getattr(getattr(self, part), name),
                    lambda self, value: setattr(getattr(self, part), name, value),
                    doc=f"``{part}.{name}``")


_DOCUMENT = ("spec", "task", "filename", "path", "stamp", "in_folder", "baseline", "revision", "loads", "undo_stack",
             "redo_stack", "last_error",
             "folder", "templates", "dirty", "edit", "undo", "redo", "end_group", "templates_list", "folder_files",
             "parametric_templates", "open_path", "open", "new_from_parameters", "new_from_template", "save_plan",
             "save")
_RUN = ("sim", "history", "last", "last_revision", "playing", "speed", "epoch", "duration_armed", "flags_seen",
        "feature_poses", "step", "take_tick_stats", "duration_reached", "jump_to_phase", "step_once", "reset",
        "set_playing", "set_speed")
_BOARD = ("message", "message_for", "forget_tab", "say")


def _facade(**parts: tuple[str, ...]):
    """A class decorator: each name in ``parts[part]`` becomes an attribute of the class that is the part's."""
    def wrap(cls):
        for part, names in parts.items():
            for name in names:
                setattr(cls, name, _part(part, name))
        return cls
    return wrap


@_facade(document=_DOCUMENT, run=_RUN, board=_BOARD)
class AppState:
    """The shared state of every tab: its parts ``document``, ``run`` and ``board`` (see above), the
    lock they share, and the listeners of their changes."""

    def __init__(self, *, folder: str | Path, templates: str | Path):
        self.lock = threading.RLock()
        self.listeners: list[Callable[[str, object], None]] = []
        """called under the lock after a change with (what, origin): 'task' (spec or file changed),
        'message', 'sim' (reset/step/play); origin is the session that caused it (None: the server)"""
        self.board = MessageBoard(self.lock, self._emit)
        spec = TaskSpec(format=FORMAT_VERSION, name="untitled")
        task = compile_task(spec)
        self.run = RunState(task, self.lock, self._emit, self.board.say, lambda: self.document.revision)
        self.document = Document(spec, task, folder=folder, templates=templates, lock=self.lock, run=self.run,
                                 board=self.board, emit=self._emit)

    def _emit(self, what: str, origin=None) -> None:
        for cb in list(self.listeners):
            try:
                cb(what, origin)
            except Exception as e:  # a view that fails to update must not undo or block an edit
                traceback.print_exc()
                self.board.tell(f"display update failed: {type(e).__name__}: {e}", True, None)

    def _install(self, spec: TaskSpec, path: Path | None, what: str, origin) -> None:
        """A task installed as Open and New do (tests)."""
        self.document.install(spec, path, what, origin)

