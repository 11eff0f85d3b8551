"""The GUI's one shared state: a task, its compiled form, one simulation.

It lives on the server, not per browser tab, so every tab sees the same task
and the same simulation (each tab has its own selection and camera: see
:mod:`app.session`). viser runs callbacks in a thread pool and the
simulation runs in its own thread, so everything here is guarded by one
re-entrant lock (re-entrant because assigning a handle's value from the
server runs its callbacks synchronously, in the same thread).

Every change of the task goes through :meth:`AppState.edit`: the edit is
applied to a copy (a JSON dict of the whole spec), re-validated with
``parse_task`` and compiled with ``compile_task``; only if both succeed does
it replace the task (and swap it into the running simulation). Otherwise the
task stays exactly as it was and the reason, with its JSON path, is
returned and said to the tab that made the edit. Nothing is held that the
task file does not hold: Save writes ``self.spec``.

Undo and redo: every accepted edit pushes the task it replaced (up to
:data:`UNDO_STEPS`); edits of one *group* (the updates of one gizmo drag,
the keystrokes typed into one field within :data:`TYPING_MERGE` seconds)
are one step. New and Open start a new history.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from taskspec.solver import (FORMAT_VERSION, Flag, SaveError, Simulation, TaskError, TaskSpec, TickRecord, instantiate,
                             load_task, parse_task, save_task)
from taskspec.solver.inspect import CompiledTask, Recorder, compile_task, safe_task_path

EMPTY_TEMPLATE = "(empty)"
HISTORY_SAMPLES = 1500
"""samples the plots' rolling history keeps (15 s at one sample per 10 ms)"""
HISTORY_PERIOD = 0.01
"""[s of sim] between history samples (at least one tick)"""
UNDO_STEPS = 200
"""task edits that can be undone (the issue asks for at least 100)"""
TYPING_MERGE = 1.5
"""[s] edits of one field closer together than this are one undo step (typing '0.25' is one edit)"""


def describe_error(err: Exception) -> str:
    """One line per problem, each starting with the JSON path of the bad value."""
    if isinstance(err, TaskError):
        return "; ".join(str(i) for i in err.issues)
    if isinstance(err, ValidationError):
        return "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in err.errors())
    return f"{err}" if str(err) else type(err).__name__


def _rows(task: CompiledTask) -> tuple:
    """What the rows of the task's arrays mean (a history is kept while this stays)."""
    return (task.n_rows, task.n_force, [(c.name, c.chart.name, tuple(c.coords)) for c in task.constraints])


def robots_signature(spec: TaskSpec) -> tuple:
    """What the camera framing depends on: which robots there are and where
    they stand (not their joint positions: moving a slider must not re-frame)."""
    return tuple((r.name, r.source, r.base, r.mount, r.base_pose) for r in spec.robots)


def check_file_name(name: str) -> str | None:
    """Why a Save As name is refused (None: fine). The folder check is the core's."""
    stem = name[:-5] if name.endswith(".json") else name
    if not name.strip():
        return "give a file name"
    if not stem or stem.startswith("."):
        return f"'{name}' is only an extension or a hidden file: give the file a name"
    return None


@dataclass
class Message:
    text: str
    error: bool
    origin: object | None
    """the session (tab) it is for; None: every tab"""
    at: float
    """time.monotonic() when said"""


class AppState:
    def __init__(self, *, folder: str | Path, templates: str | Path):
        self.lock = threading.RLock()
        self.folder = Path(folder)
        self.templates = Path(templates)
        self.spec: TaskSpec = TaskSpec(format=FORMAT_VERSION, name="untitled")
        self.task: CompiledTask = compile_task(self.spec)
        self.sim = Simulation(self.task)
        self.filename: str | None = None
        """name of the task file in ``folder`` that Save writes (None: not chosen yet)"""
        self.baseline: TaskSpec = self.spec
        """the task as last opened, made new or saved: unsaved changes are the difference"""
        self.playing = False
        self.speed = 1.0
        self.revision = 0
        """bumped on every accepted change of the task"""
        self.loads = 0
        """bumped when a task is opened or made new"""
        self.epoch = 0
        """bumped whenever simulated time jumps (reset, open, robot change) or pacing changes: the
        simulation thread re-anchors its real-time pacing on it"""
        self.duration_armed = True
        """the run pauses at control.duration once; Reset, Open, New and a new duration re-arm it"""
        self.messages: dict[object, Message] = {}
        """the latest message per tab (key: its session; None: for every tab)"""
        self.history = self._recorder(self.task)
        self.sim.recorders.append(self.history)
        self.last: TickRecord | None = None
        self.last_revision = -1
        """the task revision ``last`` was computed for (its feature poses are current only then)"""
        self.flags_seen = Flag.NONE
        self.tick_us_sum = 0.0
        self.ticks_seen = 0
        self.undo_stack: list[tuple[TaskSpec, str]] = []
        self.redo_stack: list[tuple[TaskSpec, str]] = []
        self._group: object = None
        self._group_at = 0.0
        self.last_error = ""
        """why the last refused edit was refused"""
        self.listeners: list[Callable[[str, object], None]] = []
        """called under the lock after a change with (what, origin): 'task' (spec or file changed),
        'message', 'sim' (reset/step/play); origin is the session that caused it (None: the server)"""

    @property
    def dirty(self) -> bool:
        return self.spec != self.baseline

    @staticmethod
    def _recorder(task: CompiledTask) -> Recorder:
        """The plots' rolling history: the core's recorder, sampled by simulated time."""
        return Recorder(task, HISTORY_SAMPLES, period=max(HISTORY_PERIOD, task.dt), ring=True)

    def _new_history(self, task: CompiledTask) -> None:
        """Replace the rolling history (attached to ``self.sim``) by an empty one for ``task``."""
        history = self._recorder(task)
        self.sim.recorders = [r for r in self.sim.recorders if r is not self.history] + [history]
        self.history = history

    def feature_poses(self) -> tuple[list, list]:
        """(R, p): world pose of every feature as the core computed it - the
        last tick's when it belongs to the current task, else the
        simulation's at its current state (before the first tick, after a
        reset or an edit)."""
        with self.lock:
            last = self.last
            if last is not None and self.last_revision == self.revision:
                return last.feature_R, last.feature_p
            poses = self.sim.feature_poses()
            return [R for R, _ in poses], [p for _, p in poses]

    # ------------------------------------------------------------------ notify

    def _emit(self, what: str, origin=None) -> None:
        for cb in list(self.listeners):
            try:
                cb(what, origin)
            except Exception as e:  # a view that fails to update must not undo or block an edit
                traceback.print_exc()
                self._tell(f"display update failed: {type(e).__name__}: {e}", True, None)

    def _tell(self, text: str, error: bool, origin) -> None:
        self.messages[origin] = Message(text, error, origin, time.monotonic())

    def say(self, text: str, *, error: bool = False, origin=None) -> None:
        """A message for one tab (``origin``) or for every tab (None)."""
        with self.lock:
            self._tell(text, error, origin)
            self._emit("message", origin)

    def message_for(self, origin) -> Message | None:
        """The newest message a tab shows: its own or one for every tab."""
        with self.lock:
            mine, everyone = self.messages.get(origin), self.messages.get(None)
            if mine is None or (everyone is not None and everyone.at > mine.at):
                return everyone
            return mine

    @property
    def message(self) -> Message | None:
        """The newest message of all."""
        with self.lock:
            return max(self.messages.values(), key=lambda m: m.at, default=None)

    def forget_tab(self, origin) -> None:
        with self.lock:
            self.messages.pop(origin, None)

    # ------------------------------------------------------------------ files

    def templates_list(self) -> list[str]:
        return [EMPTY_TEMPLATE] + sorted(p.name for p in self.templates.glob("*.json"))

    def folder_files(self) -> list[str]:
        return sorted(p.name for p in self.folder.glob("*.json")) if self.folder.is_dir() else []

    def _install(self, spec: TaskSpec, filename: str | None, what: str, origin) -> None:
        task = compile_task(spec)
        sim = Simulation(task)
        history = self._recorder(task)
        sim.recorders.append(history)
        with self.lock:
            self.spec, self.task, self.sim, self.history = spec, task, sim, history
            self.filename = filename
            self.baseline = spec
            # a running simulation keeps running (the new task from t = 0): plots and scene show it at once
            self.last = None
            self.revision += 1
            self.epoch += 1
            self.loads += 1
            self.duration_armed = True
            self.undo_stack.clear()
            self.redo_stack.clear()
            self._group = None
            self.messages.clear()
            self._tell(what, False, None)
            self._emit("task", origin)

    def open_path(self, path: str | Path, *, origin=None) -> bool:
        """Open any task file; Save will write it into ``folder`` under its name."""
        path = Path(path)
        try:
            spec = load_task(path)
            self._install(spec, path.name, f"opened {path}", origin)
            return True
        except TaskError as e:
            self.say(f"cannot open {path.name}: {describe_error(e)}", error=True, origin=origin)
            return False

    def open(self, name: str, *, origin=None) -> bool:
        try:
            path = safe_task_path(self.folder, name)
        except SaveError as e:
            self.say(str(e), error=True, origin=origin)
            return False
        return self.open_path(path, origin=origin)

    def parametric_templates(self) -> list[str]:
        """The templates with parameters (``templates/`` inside the task library)."""
        folder = self.templates / "templates"
        return sorted(p.name for p in folder.glob("*.json")) if folder.is_dir() else []

    def new_from_parameters(self, template: str, values: dict, *, origin=None) -> bool:
        """A new, unnamed task: a parametric template instantiated with ``values`` (checked by the
        core: a bad value is said with its parameter and nothing changes)."""
        try:
            spec = instantiate(safe_task_path(self.templates / "templates", template), values)
            given = ", ".join(f"{k} = {v}" for k, v in values.items()) or "its defaults"
            self._install(spec, None, f"new task from template {template} ({given})", origin)
        except (TaskError, SaveError) as e:
            self.say(f"not built: template {template}: {describe_error(e)}", error=True, origin=origin)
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
                self.say(f"cannot use template {template}: {describe_error(e)}", error=True, origin=origin)
                return False
        try:
            self._install(spec, None, f"new task from template {template}", origin)
        except TaskError as e:
            self.say(f"template {template} does not compile: {describe_error(e)}", error=True, origin=origin)
            return False
        return True

    def save_target(self, name: str | None) -> tuple[Path | None, str]:
        """(path, '') where Save (As) ``name`` would write, or (None, why not)."""
        name = name if name is not None else self.filename
        if not name:
            return None, "choose a file name (Save As) first"
        why = check_file_name(name)
        if why:
            return None, why
        if not self.spec.name.strip():
            return None, "the task has no name: give it one in the Task tab"
        try:
            return safe_task_path(self.folder, name), ""
        except SaveError as e:
            return None, str(e)

    def save(self, name: str | None = None, *, origin=None) -> Path | None:
        """Write the task atomically into ``folder`` (as ``name``, or the
        current file), readable by others (0644 under the usual umask)."""
        with self.lock:
            path, why = self.save_target(name)
            if path is None:
                self.say(f"not saved: {why}", error=True, origin=origin)
                return None
            try:
                save_task(self.spec, path)
            except (SaveError, OSError) as e:
                self.say(f"not saved: {e}", error=True, origin=origin)
                return None
            self.filename = path.name
            self.baseline = self.spec
            self._tell(f"saved {path}", False, origin)
            self._emit("task", origin)
            return path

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
            except (TaskError, ValidationError, ValueError, KeyError, IndexError, TypeError) as e:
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
            self._emit("task", origin)
            return True

    def _refuse(self, what: str, reason: str, origin) -> bool:
        self.last_error = reason
        self.say(f"refused ({what}): {reason}", error=True, origin=origin)
        return False

    def _apply(self, spec: TaskSpec, what: str, origin) -> bool:
        """Compile ``spec`` and swap it into the simulation (False, and said, if it cannot)."""
        try:
            task = compile_task(spec)
        except (TaskError, ValidationError, ValueError, KeyError, IndexError, TypeError) as e:
            return self._refuse(what, describe_error(e), origin)
        except Exception as e:
            return self._refuse(what, f"internal error {type(e).__name__}: {e}", origin)
        old_task = self.task
        robots_changed = spec.robots != self.spec.robots
        mode_changed = spec.control.mode != self.spec.control.mode
        phases = self.sim.phases  # set_task starts the phases again: an edit keeps the phase it is in
        phase = phases.snapshot() if phases is not None else None
        try:
            self.sim.set_task(task)
        except Exception as e:  # e.g. a QP solver that is not installed
            self.sim.set_task(old_task)
            _resume(self.sim, phase)
            return self._refuse(what, describe_error(e), origin)
        dt_changed = spec.control.dt != self.spec.control.dt
        if dt_changed:  # t = n dt: keeping n would make time jump
            self.sim.reset()
        elif not robots_changed:  # time went on: so does the phase (else it starts again with time)
            _resume(self.sim, phase)
        if spec.control.duration != self.spec.control.duration:
            self.duration_armed = self.sim.t < spec.control.duration
        self.spec, self.task = spec, task
        self.revision += 1
        if robots_changed or dt_changed:
            self.epoch += 1
            self.last = None
        if _rows(task) != _rows(old_task) or robots_changed or dt_changed or mode_changed:
            self._new_history(task)  # old samples would be plotted as the new rows
        msg = self.messages.get(origin)
        if msg is not None and msg.error:
            del self.messages[origin]  # the refusal is history
        return True

    def _step_history(self, source: list, target: list, verb: str, origin) -> bool:
        with self.lock:
            if not source:
                self.say(f"nothing to {verb}", origin=origin)
                return False
            spec, what = source.pop()
            current = self.spec
            if not self._apply(spec, f"{verb} {what}", origin):
                source.append((spec, what))
                return False
            target.append((current, what))
            self._group = None
            self._tell(f"{verb}: {what}", False, origin)
            self._emit("task", origin)
            return True

    def undo(self, *, origin=None) -> bool:
        return self._step_history(self.undo_stack, self.redo_stack, "undo", origin)

    def redo(self, *, origin=None) -> bool:
        return self._step_history(self.redo_stack, self.undo_stack, "redo", origin)

    def end_group(self) -> None:
        """The next edit starts a new undo step (a drag ended)."""
        with self.lock:
            self._group = None

    # ------------------------------------------------------------------ simulation

    def step(self) -> TickRecord | None:
        """One control tick. Never raises: a failure pauses and becomes the message. Reaching a
        final or error phase pauses too, where ``taskspec run`` stops (Play runs on in the last phase)."""
        with self.lock:
            finished = self.sim.finished
            try:
                rec = self.sim.step()
            except Exception as e:
                self.playing = False
                self.say(f"simulation stopped: {type(e).__name__}: {e}", error=True)
                return None
            self.last = rec  # the history (a recorder of self.sim) has it already
            self.last_revision = self.revision
            self.flags_seen |= rec.flags
            self.tick_us_sum += rec.time_us
            self.ticks_seen += 1
            if finished is None and self.sim.finished is not None:
                self._ended()
            return rec

    def _ended(self) -> None:
        """The run reached a final or error phase: pause, and say how it ended."""
        outcome, why = self.sim.finished
        event = self.sim.events[-1] if self.sim.events else {"to": "?", "t": self.sim.t}
        self.set_playing(False)
        self.say(f"run ended in phase '{event['to']}' at t = {event['t']:.3f} s: {outcome} ({why}); "
                 "paused where taskspec run stops: Play runs on, Reset starts again", error=outcome == "failure")

    def jump_to_phase(self, name: str, *, origin=None) -> bool:
        """The Phases tab's "jump to phase": the simulation switches into ``name`` at once (an event
        'user jump'); a final or error phase ends the run. Not a task edit (nothing to undo)."""
        with self.lock:
            try:
                event = self.sim.jump_to_phase(name)
            except ValueError as e:
                self.say(str(e), error=True, origin=origin)
                return False
            if self.sim.finished is not None:
                self._ended()
            else:
                self.say(f"jumped from phase '{event['from']}' to '{name}' at t = {event['t']:.3f} s", origin=origin)
            self._emit("sim", origin)
            return True

    def take_tick_stats(self) -> tuple[Flag, float | None]:
        """(flags of every tick since the last call OR-ed, their mean time [us]):
        a warning that lasted one tick still reaches the status line."""
        with self.lock:
            out = (self.flags_seen, self.tick_us_sum / self.ticks_seen if self.ticks_seen else None)
            self.flags_seen, self.tick_us_sum, self.ticks_seen = Flag.NONE, 0.0, 0
            return out

    def step_once(self, *, origin=None) -> None:
        """The Step button: pause, one tick, show it."""
        with self.lock:
            self.set_playing(False, origin=origin)
            self.step()
            self._emit("sim", origin)

    def reset(self, *, origin=None) -> None:
        with self.lock:
            self.sim.reset()
            self.last = None
            self.history.clear()
            self.epoch += 1
            self.duration_armed = True
            self._emit("sim", origin)

    def set_playing(self, playing: bool, *, origin=None) -> None:
        with self.lock:
            if playing != self.playing:
                self.playing = playing
                self.epoch += 1
                self._emit("sim", origin)

    def set_speed(self, speed: float) -> None:
        with self.lock:
            self.speed = max(1e-3, float(speed))
            self.epoch += 1

    def duration_reached(self) -> bool:
        """Called by the simulation thread before each tick: True (and
        disarmed) when this tick is the one at control.duration."""
        sim, duration = self.sim, self.spec.control.duration
        if self.duration_armed and sim.t + 0.5 * sim.task.dt >= duration:
            self.duration_armed = False
            return True
        return False


def _resume(sim: Simulation, snapshot: dict | None) -> None:
    """The phase a running simulation was in, back after an edit (when the phase is still there)."""
    if sim.phases is not None:
        sim.phases.resume(snapshot)
