"""The GUI's one simulation of the current task, and its controls: play,
pause, speed, step, reset, jump to a phase, the pause at control.duration,
the plots' rolling history and the last tick (a part of
:class:`app.state.AppState`, under its lock).

A task edit is swapped into the running simulation (:meth:`RunState.adopt`):
time goes on and so does the phase it is in, unless the robots or dt
changed (then time starts again); the history starts again when its rows
mean something else. An edit of the task's ``plant`` type (the
plant chooser in Settings, or its undo) builds a new simulation on the new plant
from t = 0; a plant that cannot realise the task (e.g. MuJoCo and a robot
without collision geometry) refuses the edit and the old simulation runs on.
"""

from __future__ import annotations

from collections.abc import Callable

from taskspec.solver import Flag, Simulation, TaskSpec, TickRecord
from taskspec.solver.inspect import CompiledTask, Recorder

HISTORY_SECONDS = 60.0
"""[s of sim] the plots' rolling history covers (the longest plot window)"""
HISTORY_PERIOD = 0.01
"""[s of sim] between history samples (at least one tick)"""
HISTORY_SAMPLES = int(round(HISTORY_SECONDS / HISTORY_PERIOD))
"""samples the rolling history keeps (60 s at one sample per 10 ms)"""
DEFAULT_PLANT = "kinematic"
"""the plant of a task without ``plant`` (the core's default)"""


def _rows(task: CompiledTask) -> tuple:
    """What the rows of the task's arrays mean (a history is kept while this stays)."""
    return (task.n_rows, task.n_force, [(c.name, c.chart.name, tuple(c.coords)) for c in task.constraints])


def _recorder(task: CompiledTask) -> Recorder:
    """The plots' rolling history: the core's recorder, sampled by simulated time."""
    return Recorder(task, HISTORY_SAMPLES, period=max(HISTORY_PERIOD, task.dt), ring=True)


def plant_name(spec: TaskSpec) -> str:
    """The plant ``spec`` runs on: its ``plant.type``, or the default (kinematic)."""
    return spec.plant.type if getattr(spec, "plant", None) is not None else DEFAULT_PLANT


def _issues(err: Exception) -> str:
    """What a plant that could not be built said (a TaskError's issues, each with its JSON path)."""
    issues = getattr(err, "issues", None)
    return "; ".join(str(i) for i in issues) if issues else (str(err) or type(err).__name__)


def _resume(sim: Simulation, snapshot: dict | None) -> None:
    """The phase a running simulation was in, back after an edit (when the phase is still there)."""
    if sim.phases is not None:
        sim.phases.resume(snapshot)


class RunState:
    """``emit(what, origin)`` tells the listeners ('sim'), ``say`` is the message board's, and
    ``revision()`` the document's revision (what ``last`` was computed for)."""

    def __init__(self, task: CompiledTask, lock, emit: Callable[[str, object], None], say: Callable[..., None],
                 revision: Callable[[], int]):
        self.lock, self.emit, self.say, self.revision = lock, emit, say, revision
        self.sim, self.history = self.prepare(task)
        self.last: TickRecord | None = None
        self.last_revision = -1
        """the task revision ``last`` was computed for (its feature poses are current only then)"""
        self.playing = False
        self.speed = 1.0
        self.epoch = 0
        """bumped whenever simulated time jumps (reset, open, robot change) or pacing changes: the
        simulation thread re-anchors its real-time pacing on it"""
        self.duration_armed = True
        """the run pauses at control.duration once; Reset, Open, New and a new duration re-arm it"""
        self.flags_seen = Flag.NONE
        self.tick_us_sum = 0.0
        self.ticks_seen = 0

    # ------------------------------------------------------------------ the task

    @staticmethod
    def prepare(task: CompiledTask) -> tuple[Simulation, Recorder]:
        """A simulation of ``task`` with its rolling history attached (built outside the lock)."""
        sim = Simulation(task)
        history = _recorder(task)
        sim.recorders.append(history)
        return sim, history

    def install(self, sim: Simulation, history: Recorder) -> None:
        """A new task from t = 0 (opened, made new): a running simulation keeps running, the plots and
        the scene show it at once."""
        self.sim, self.history = sim, history
        self.last = None
        self.epoch += 1
        self.duration_armed = True

    def adopt(self, task: CompiledTask, old_task: CompiledTask, old: TaskSpec, new: TaskSpec) -> None:
        """Swap the edited task into the running simulation (``old`` -> ``new``: the spec before and
        after). Raises if the simulation cannot take it (e.g. a QP solver that is not installed),
        with the old task back in place."""
        if plant_name(new) != plant_name(old):
            self._new_plant(task, plant_name(old), plant_name(new))
            return
        robots_changed = new.robots != old.robots
        mode_changed = new.control.mode != old.control.mode
        phases = self.sim.phases  # set_task starts the phases again: an edit keeps the phase it is in
        phase = phases.snapshot() if phases is not None else None
        try:
            self.sim.set_task(task)
        except Exception:
            self.sim.set_task(old_task)
            _resume(self.sim, phase)
            raise
        dt_changed = new.control.dt != old.control.dt
        if dt_changed:  # t = n dt: keeping n would make time jump
            self.sim.reset()
        elif not robots_changed:  # time went on: so does the phase (else it starts again with time)
            _resume(self.sim, phase)
        if new.control.duration != old.control.duration:
            self.duration_armed = self.sim.t < new.control.duration
        if robots_changed or dt_changed:
            self.epoch += 1
            self.last = None
        if _rows(task) != _rows(old_task) or robots_changed or dt_changed or mode_changed:
            self._new_history(task)  # old samples would be plotted as the new rows

    def _new_plant(self, task: CompiledTask, old: str, new: str) -> None:
        """A new simulation of ``task`` on its plant ``new``, from t = 0 (a running one keeps running).
        Raises (a ValueError saying why) if the plant cannot be built: the old simulation stays."""
        try:
            sim, history = self.prepare(task)
        except Exception as e:
            raise ValueError(f"the {new} plant cannot run this task ({_issues(e)}); "
                             f"the simulation stays on the {old} plant") from e
        self.install(sim, history)
        self.say(f"plant: {sim.plant.name} (was {old}); the run starts again at t = 0")

    def _new_history(self, task: CompiledTask) -> None:
        """Replace the rolling history (attached to ``self.sim``) by an empty one for ``task``."""
        history = _recorder(task)
        self.sim.recorders = [r for r in self.sim.recorders if r is not self.history] + [history]
        self.history = history

    def feature_poses(self) -> tuple[list, list]:
        """(R, p): world pose of every feature as the core computed it - the
        last tick's when it belongs to the current task, else the
        simulation's at its current state (before the first tick, after a
        reset or an edit)."""
        with self.lock:
            last = self.last
            if last is not None and self.last_revision == self.revision():
                return last.feature_R, last.feature_p
            poses = self.sim.feature_poses()
            return [R for R, _ in poses], [p for _, p in poses]

    # ------------------------------------------------------------------ ticks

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
            self.last_revision = self.revision()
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

    def take_tick_stats(self) -> tuple[Flag, float | None]:
        """(flags of every tick since the last call OR-ed, their mean time [us]):
        a warning that lasted one tick still reaches the status line."""
        with self.lock:
            out = (self.flags_seen, self.tick_us_sum / self.ticks_seen if self.ticks_seen else None)
            self.flags_seen, self.tick_us_sum, self.ticks_seen = Flag.NONE, 0.0, 0
            return out

    def duration_reached(self) -> bool:
        """Called by the simulation thread before each tick: True (and
        disarmed) when this tick is the one at control.duration."""
        sim = self.sim
        if self.duration_armed and sim.t + 0.5 * sim.task.dt >= sim.task.spec.control.duration:
            self.duration_armed = False
            return True
        return False

    # ------------------------------------------------------------------ the controls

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
            self.emit("sim", origin)
            return True

    def step_once(self, *, origin=None) -> None:
        """The Step button: pause, one tick, show it."""
        with self.lock:
            self.set_playing(False, origin=origin)
            self.step()
            self.emit("sim", origin)

    def reset(self, *, origin=None) -> None:
        with self.lock:
            self.sim.reset()
            self.last = None
            self.history.clear()
            self.epoch += 1
            self.duration_armed = True
            self.emit("sim", origin)

    def set_playing(self, playing: bool, *, origin=None) -> None:
        with self.lock:
            if playing != self.playing:
                self.playing = playing
                self.epoch += 1
                self.emit("sim", origin)

    def set_speed(self, speed: float) -> None:
        with self.lock:
            self.speed = max(1e-3, float(speed))
            self.epoch += 1
