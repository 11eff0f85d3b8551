"""The headless runner: simulate a task file and write what happened.

Outputs in ``out_dir`` (written by :mod:`.outputs`, described by :mod:`.summary`):

- ``log.npz``: ``t`` (T,), ``q`` (T, nq), ``qdot`` (T, nv) (and ``qddot``, and
  ``tau`` in torque mode); per constraint C
  ``C/z``, ``C/z_d``, ``C/error`` (T, k) in the order of its coordinates; per
  force constraint ``C/F``, ``C/F_true``, ``C/F_d`` (T, k); ``solver/time_us``,
  ``solver/status``, ``solver/flags`` (T,); per ``measured_by`` constraint
  ``C/no_reading`` (T, k) bool, the ticks its sensor held no reading.
- ``log.csv``: the same columns for spreadsheets.
- ``summary.json``: ``outcome`` ('ok', 'failure', 'error' or 'interrupted',
  with ``exit_code``, ``outcome_line`` and the ``reason``); per constraint its
  status and final and max absolute error; forces; solver statistics
  (median/p99 tick time, non-optimal ticks); real-time factor; ``files`` and
  ``complete``.
- PNG plots (:mod:`.plots`): ``<C>.png`` (z against z_d), ``forces.png`` (the
  paper's Fig. 4 for force tasks), ``estimator_<E>.png``; names never collide.

Row n of the log is tick n: the state q at t = n dt, what the controller saw
(z, F_m) and what it commanded (qdot).

A run that cannot finish still leaves a valid log of what it did: a
non-finite command or state stops it (outcome 'error', the tick, t and the
cause in ``reason``; the log holds the finite ticks before it), and so does
a signal (SIGINT, SIGTERM, SIGHUP: outcome 'interrupted', with the signal).
Every file is written atomically.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..compile.task import CompiledTask, compile_task
from ..spec.errors import Issue, TaskError
from .outputs import OutputError, coordinate_names as _coordinate_names, set_aside, write_outputs
from .plots import phase_spans, shade_phases
from .recorder import Recorder
from .signals import Interrupted, NoGuard, interrupt_signal, signal_name
from .summary import phase_summary, summarize, verdict
from .simulation import Simulation
from ..plants.base import Plant
from ..spec.task import TaskSpec


@dataclass
class RunLog:
    """Arrays of a run, one row per tick (see module docstring)."""

    task: CompiledTask
    arrays: dict[str, np.ndarray]
    wall_s: float
    messages: list[tuple[float, str]]
    events: list[dict] = field(default_factory=list)
    """phase transitions: tick, t, from, to, monitor"""
    finished: tuple[str, str] | None = None
    """('success' | 'failure', message) if the run ended in a final or error phase"""
    outcome: str = "ok"
    """'ok' (every tick ran), 'error' (stopped: a non-finite command or state) or 'interrupted' (Ctrl-C);
    the arrays hold the ticks done before it stopped, all finite"""
    reason: str = ""
    """why the run stopped early: the tick, t and the cause"""
    plant: str = "kinematic"
    """the name of the plant it ran on"""
    unread: np.ndarray | None = None
    """(T, rows) bool: the measured_by rows without a reading at each tick (None: no such rows); beside
    the arrays, not in them (log.npz holds it as ``C/no_reading``)"""
    signal: int | None = None
    """the signal that interrupted the run (outcome 'interrupted')"""
    tick_path: dict | None = None
    """which code ran the controller's tick (:attr:`Controller.tick_path`: the compiled or the Python path)"""

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    @property
    def realtime_factor(self) -> float:
        t = self.arrays["t"]
        sim_s = len(t) * self.task.dt
        return sim_s / self.wall_s if self.wall_s > 0 else math.inf


def run_ticks(task: CompiledTask, duration: float | None = None) -> int:
    """The number of ticks of a run of ``duration`` seconds (default: the task's)."""
    duration = task.spec.control.duration if duration is None else duration
    return max(1, int(round(duration / task.dt)))


def log_bytes_per_tick(task: CompiledTask) -> int:
    """What one tick of the runner's log takes in memory (the Recorder preallocates every row)."""
    nq, nv, nr, nf = task.model.nq, task.nv, task.n_rows, task.n_force
    floats = 2 + nq + nv * (1 + len(task.mode.logs)) + 3 * nr + 3 * nf
    return 8 * floats + 4


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_run_length(task: CompiledTask, duration: float | None = None, *, where: str = "control.duration",
                     max_ticks: int | None = None) -> list[Issue]:
    """A run is at most control.max_ticks ticks, and its log must fit in memory."""
    T = run_ticks(task, duration)
    limit = task.spec.control.max_ticks if max_ticks is None else max_ticks
    shown = task.spec.control.duration if duration is None else duration
    if T > limit:
        return [Issue(where, f"{shown:g} s at dt = {task.dt:g} s is {T:.4g} ticks, more than the maximum of {limit} "
                             "(control.max_ticks, or `taskspec run --max-ticks`)")]
    need, avail = T * log_bytes_per_tick(task), _available_memory()
    if avail is not None and need > 0.8 * avail:
        return [Issue(where, f"{shown:g} s is {T:.4g} ticks: their log needs {need / 2**30:.3g} GiB, more than the "
                             f"{avail / 2**30:.3g} GiB of memory available; run a shorter duration")]
    return []


_CHECK_EVERY = 1024
"""ticks between two finiteness checks of the whole log rows (the state is checked every tick)"""


def _first_bad(rec: Recorder, lo: int, hi: int, names: dict[str, list[str]]) -> tuple[int, str] | None:
    """The first row in [lo, hi) of the recorder with a non-finite number, and what it is."""
    if hi <= lo:
        return None
    found = None
    for key in ("q", "qdot", "qddot", "tau", "z", "z_d", "error", "F", "F_true", "F_d"):
        a = getattr(rec, key, None)
        if a is None or not a.size:
            continue
        seg = a[lo:hi]
        ok = np.isfinite(seg)
        if ok.all():
            continue
        rows = np.flatnonzero(~ok.reshape(len(seg), -1).all(axis=1))
        n = lo + int(rows[0])
        if found is None or n < found[0]:
            col = int(np.flatnonzero(~np.isfinite(a[n]))[0])
            label = names.get(key, [])
            label = label[col] if col < len(label) else str(col)
            found = (n, f"{key} is {a[n, col]} at {label}")
    return found


def _labels(task: CompiledTask) -> dict[str, list[str]]:
    qn, vn = _coordinate_names(task.model)
    rows = [""] * task.n_rows
    for c in task.constraints:
        for j, x in zip(range(c.rows.start, c.rows.stop), c.coords):
            rows[j] = f"constraint '{c.name}', {x}"
    forces = [""] * task.n_force
    for c in task.constraints:
        if c.force_slice is not None:
            for j, x in zip(range(c.force_slice.start, c.force_slice.stop), c.coords):
                forces[j] = f"constraint '{c.name}', {x}"
    return {"q": qn, "qdot": vn, "qddot": vn, "tau": vn, "z": rows, "z_d": rows, "error": rows, "F": forces,
            "F_true": forces, "F_d": forces}


class LineProgress:
    """Progress as plain lines on stderr (logs, pipes): one each 5 % of the ticks, after they are done."""

    STEP = 0.05

    def __init__(self, total: int, dt: float, name: str):
        self.total, self.dt, self.name = total, dt, name
        self.done = 0
        self.next = max(1, int(total * self.STEP))

    def update(self, k: int) -> None:
        """``k`` more ticks done."""
        self.done += k
        if self.done >= self.next and self.done < self.total:
            print(f"progress: {self.name}: tick {self.done} of {self.total} (t = {self.done * self.dt:.6g} s, "
                  f"{100 * self.done / self.total:.0f} %)", file=sys.stderr, flush=True)
            self.next = self.done + max(1, int(self.total * self.STEP))

    def close(self) -> None:
        """Nothing to clear."""


def simulate(task: CompiledTask | TaskSpec, *, duration: float | None = None, progress: bool | None = None,
             plant: str | Plant | None = None, guard=None) -> RunLog:
    """Run ``duration`` seconds (default: the task's) on ``plant`` (a Plant, the name of a registered one, or
    None: the task file's ``plant``, default kinematic) and collect the log.

    ``progress``: a tqdm bar (True; None: when stderr is a terminal), plain lines on stderr
    ('lines', :class:`LineProgress`) or nothing (False).

    Every tick's next state (q, qdot) is checked for finiteness, and the
    logged rows (commands, coordinates, forces) every few hundred ticks: a
    non-finite value stops the run with ``outcome`` 'error' and the log of
    the ticks before it. Ctrl-C (with a :class:`~.signals.SignalGuard`
    ``guard``, SIGTERM and SIGHUP too) stops it with ``outcome``
    'interrupted' and the log of the ticks done; from the end of the loop on,
    the guard holds further signals (the log is not lost to a second one).
    Raises :class:`TaskError` if the run is longer than control.max_ticks or
    its log cannot fit in memory."""
    if isinstance(task, TaskSpec):
        task = compile_task(task)
    issues = check_run_length(task, duration)
    if issues:
        raise TaskError(issues)
    guard = guard if guard is not None else NoGuard()
    sim = Simulation(task, plant=plant)
    T = run_ticks(task, duration)
    rec = Recorder(task, T)
    sim.recorders.append(rec)
    if progress is None:
        progress = sys.stderr.isatty()
    bar = None
    if progress == "lines":
        bar = LineProgress(T, task.dt, task.spec.name)
    elif progress:
        from tqdm import tqdm

        bar = tqdm(total=T, unit="tick", desc=task.spec.name, unit_scale=True, leave=False)
    wall0 = time.perf_counter()
    outcome, reason, keep, signum = "ok", "", None, None
    checked = 0
    try:
        guard.release()  # a caller may hold signals until here (taskspec run, while it moves old outputs aside)
        if guard.first is not None:  # one came before the first tick
            raise Interrupted(guard.first)
        outcome, reason, keep = _loop(task, sim, rec, T, bar)
        guard.hold()
    except KeyboardInterrupt as e:
        guard.hold()
        outcome, signum = "interrupted", interrupt_signal(e)
        bad = _first_bad(rec, checked, rec.count, _labels(task))
        keep = bad[0] if bad else rec.count
        name = signal_name(signum)
        reason = (f"interrupted by {name}{' (Ctrl-C)' if name == 'SIGINT' else ''} at tick {keep} "
                  f"(t = {keep * task.dt:.6g} s); the log of the ticks done is kept")
    wall = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    arrays = rec.arrays()
    unread = rec.unread_rows()
    if keep is not None and keep < len(arrays["t"]):
        arrays = {k: v[:keep] for k, v in arrays.items()}
        unread = None if unread is None else unread[:keep]
    return RunLog(task, arrays, wall, list(rec.messages), list(sim.events), sim.finished, outcome, reason,
                  sim.plant.name, unread, signum, sim.controller.tick_path)


def _loop(task: CompiledTask, sim: Simulation, rec: Recorder, T: int, bar) -> tuple[str, str, int | None]:
    """The ticks of a run: (outcome 'ok' or 'error', the reason, the ticks to keep or None: all)."""
    chunk = max(1, T // 200)
    step = sim.step
    dot, finite = np.dot, math.isfinite
    checked = shown = 0
    phased = sim.phases is not None
    for n in range(T):
        r = step()
        q, v = sim.state()
        if not (finite(dot(q, q)) and finite(dot(v, v))):  # NaN, inf, or beyond 1e154: stop here
            keep, reason = _diverged(task, rec, checked, n, q, v, r)
            return "error", reason, keep
        if rec.count - checked >= _CHECK_EVERY:
            bad = _first_bad(rec, checked, rec.count, _labels(task))
            if bad is not None:
                return "error", _reason(task, bad[0], bad[1], None), bad[0]
            checked = rec.count
        if bar is not None and n % chunk == 0:
            bar.update(n + 1 - shown)  # the ticks done since the last update
            shown = n + 1
        if phased and sim.finished is not None:  # a final or error phase ends the run
            break
    bad = _first_bad(rec, checked, rec.count, _labels(task))  # the rows since the last check
    if bad is not None:
        return "error", _reason(task, bad[0], bad[1], None), bad[0]
    return "ok", "", None


def _diverged(task: CompiledTask, rec: Recorder, checked: int, n: int, q, v, r) -> tuple[int, str]:
    """(the ticks to keep, the reason) when tick n's next state is not finite: the first non-finite
    logged row since the last check, else the state itself, named by its joint."""
    labels = _labels(task)
    bad = _first_bad(rec, checked, rec.count, labels)
    if bad:
        return bad[0], _reason(task, bad[0], bad[1], r)
    cause = f"the state diverged (|q| = {np.linalg.norm(q):.3g}, |qdot| = {np.linalg.norm(v):.3g})"
    for key, a in (("q", q), ("qdot", v)):
        nonfinite = np.flatnonzero(~np.isfinite(a))
        if len(nonfinite):
            j = int(nonfinite[0])
            name = labels[key][j] if j < len(labels[key]) else str(j)
            cause = (f"integrating its command gives a non-finite {key}: {a[j]} at {name}"
                     + (f" (and {len(nonfinite) - 1} more)" if len(nonfinite) > 1 else ""))
            break
    return rec.count, _reason(task, n, cause, r)


def _reason(task: CompiledTask, n: int, cause: str, rec) -> str:
    msg = f"tick {n} (t = {n * task.dt:.6g} s): {cause}"
    if rec is not None and rec.message:
        msg += f"; the controller said: {rec.message}"
    return msg + "; stopped there"


def run_task(task: TaskSpec | CompiledTask, out_dir: str | Path, *, duration: float | None = None,
             progress: bool | None = None, plots: bool = True, plant: str | Plant | None = None) -> dict:
    """Simulate (on ``plant``, see :func:`simulate`) and write every output (see
    :func:`~.outputs.write_outputs`); returns the summary."""
    if isinstance(task, TaskSpec):
        task = compile_task(task)
    aside = set_aside(out_dir, task=task) if Path(out_dir).is_dir() else None  # no stale file while it runs
    log = simulate(task, duration=duration, progress=progress, plant=plant)
    return write_outputs(log, out_dir, plots=plots, aside=aside)


__all__ = ["OutputError", "RunLog", "check_run_length", "log_bytes_per_tick", "phase_spans", "phase_summary",
           "run_task", "run_ticks", "set_aside", "shade_phases", "simulate", "summarize", "verdict", "write_outputs"]
