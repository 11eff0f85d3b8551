"""The background simulation thread: real time x a speed factor.

It runs independently of any browser (no client needs to be connected, and a
slow client never slows it). Pacing: at every (re)anchor it notes the wall
clock and the simulated time; it then steps until

    t_sim >= t_sim(anchor) + speed * (wall - wall(anchor))

a few ticks per lock hold, so gizmo drags and panel edits get the lock
within a millisecond or two. It wakes once a scene frame (:attr:`SimLoop.wake`,
the GUI's frame period) and calls :attr:`SimLoop.after_round` after each round: the
GUI draws its frame then, in this thread, so every frame sees the
simulation move and one thread wakes once a frame, not two (on this
kind of machine a wake-up costs as much CPU as a tick). If the machine cannot keep up (more than
``MAX_LAG`` seconds of sim behind) it re-anchors instead of trying to catch
up in a burst; :attr:`rate` reports the achieved sim seconds per wall second.
When ``control.duration`` is reached it pauses, like ``taskspec run`` stops
(once: Play runs on past it; Reset, Open and New arm it again).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from .state import AppState

BATCH = 8
"""ticks per lock hold"""
MAX_LAG = 0.25
"""[s of sim] behind schedule before giving up on catching up"""
WAKE = 0.025
"""[s of wall time] between wake-ups while on schedule, by default (the GUI sets :attr:`SimLoop.wake` to its
frame period, 1 / server.SCENE_HZ; each frame follows a round: :attr:`SimLoop.after_round`); a thread that
wakes more often costs more CPU per tick (cold caches)"""
IDLE_MAX = 0.05
"""[s] the longest the thread sleeps while playing (a speed change is seen this soon)"""
PAUSED_WAIT = 0.02
"""[s] how often the thread looks whether Play was pressed, while paused"""
RATE_WINDOW = 1.0
"""[s of wall time] over which the achieved rate is measured"""
FIRST_RATE = 0.2
"""[s of wall time] after Play before the first rate is reported (None before)"""


class SimLoop:
    def __init__(self, state: AppState):
        self.state = state
        self.rate: float | None = None
        """achieved simulated seconds per wall-clock second (over ~1 s, or since Play
        if that was more than FIRST_RATE ago); None while paused or not measured yet"""
        self.wake = WAKE
        """[s of wall time] between wake-ups while on schedule (the GUI sets its frame period)"""
        self.after_round: Callable[[bool], None] | None = None
        """called after each round of steps, outside the lock, with whether it caught up with the
        clock (the GUI draws its frame then: :meth:`app.server.TaskspecApp._after_round`)"""
        self.clock: Callable[[], float] = time.perf_counter
        """[s] the wall clock the schedule follows (a test gives one it moves itself)"""
        self.anchor: tuple[float, float] | None = None
        """(clock, t_sim) the schedule counts from: set at Play, a task swap, a reset or a re-anchor"""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="taskspec-sim", daemon=True)
        self._rate_wall = self.clock()
        self._rate_t = 0.0

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        state = self.state
        epoch = None
        anchor_wall = anchor_t = 0.0
        while not self._stop.is_set():
            try:
                with state.lock:
                    playing, speed, sim = state.playing, state.speed, state.sim
                    if state.epoch != epoch:
                        epoch = state.epoch
                        anchor_wall, anchor_t = self.clock(), sim.t
                        self.anchor = (anchor_wall, anchor_t)
                        self._rate_wall, self._rate_t = anchor_wall, sim.t
                if not playing:
                    self.rate = None
                    self._stop.wait(PAUSED_WAIT)
                    continue
                target = anchor_t + speed * (self.clock() - anchor_wall)
                stepped = self._step_until(target)
                self._measure()
                caught_up = state.sim.t + 0.5 * sim.task.dt > target
                if stepped and self.after_round is not None:
                    self.after_round(caught_up)
                if not stepped or caught_up:
                    # on schedule: sleep until the next wake-up of a fixed grid, WAKE seconds apart (or
                    # BATCH ticks of sim at low speeds): a wake-up that came late does not delay the
                    # next ones (the scene's frames follow them). A thread that wakes for every tick or
                    # two costs twice the CPU per tick (cold caches).
                    every = max(self.wake, BATCH * sim.task.dt / speed)
                    now = self.clock()
                    due = anchor_wall + (math.floor((now - anchor_wall) / every) + 1) * every
                    self._stop.wait(min(IDLE_MAX, max(0.0, due - now)))
                elif target - state.sim.t > MAX_LAG:
                    epoch = None  # re-anchor: run as fast as possible from here
            except Exception as e:  # the loop never dies
                state.set_playing(False)
                state.say(f"simulation thread: {type(e).__name__}: {e}", error=True)
                self._stop.wait(0.05)

    def _step_until(self, target: float) -> bool:
        state = self.state
        with state.lock:
            sim = state.sim
            dt = sim.task.dt
            duration = state.spec.control.duration
            k = 0
            while k < BATCH and sim.t + 0.5 * dt <= target and state.playing:
                if state.duration_reached():
                    state.set_playing(False)
                    state.say(f"paused at control.duration = {duration:g} s: Play runs on, Reset starts again")
                    break
                if state.step() is None:
                    break
                k += 1
            return k > 0

    def _measure(self) -> None:
        now = self.clock()
        span = now - self._rate_wall
        if span >= RATE_WINDOW or (self.rate is None and span >= FIRST_RATE):
            t = self.state.sim.t
            self.rate = (t - self._rate_t) / span
            if span >= RATE_WINDOW:
                self._rate_wall, self._rate_t = now, t
