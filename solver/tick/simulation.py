"""A deterministic simulation of the controlled robot: the tick pipeline of
:mod:`taskspec.solver.tick.pipeline` run on a state (tick counter n, t = n dt,
configuration q, velocity qdot, the force sensor's last reading).

Velocity mode: the robot tracks the commanded qdot exactly (an ideal inner
velocity loop). Acceleration mode: ``qdot <- qdot + qddot dt``, then
``q <- q (+) qdot dt`` (semi-implicit Euler). Torque mode: the same with
qddot from forward dynamics, ``pin.aba(q, qdot, tau)``.

No wall clock and no unseeded randomness enter the state, so the GUI's run
and ``taskspec run`` of the same file are identical tick by tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..compile.task import CompiledTask, compile_task
from ..control.controller import Controller
from ..control.kinematics import Kinematics
from .phases import PhaseMachine
from .pipeline import TickContext, build_stages
from .sensing_system import build_sensing
from ..spec.task import TaskSpec
from ..sensing.layout import SensingRecord
from ..control.status import Flag, Status

_STATUS = {int(s): s for s in Status}
_FLAGS = [Flag(i) for i in range(32)]


@dataclass(slots=True)
class TickRecord:
    """What one tick saw and did. Arrays are views into the simulation's
    buffers, valid until the next step: copy what you keep (a Recorder does)."""

    n: int
    t: float
    q: np.ndarray
    """configuration at t"""
    qdot: np.ndarray
    """velocity mode: the commanded joint velocity; second order: the velocity at t"""
    z: np.ndarray
    """every constraint row's coordinate (the task's flat row order)"""
    z_d: np.ndarray
    error: np.ndarray
    """per row: z - z_d [m, rad], F_m - F_d [N] for force rows, the violation of an inequality"""
    F: np.ndarray
    """measured force per force row [N]"""
    F_true: np.ndarray
    F_d: np.ndarray
    status: Status
    flags: Flag
    time_us: float
    message: str
    feature_R: list[np.ndarray]
    """world orientation of every feature (the task's feature order)"""
    feature_p: list[np.ndarray]
    """world position of every feature [m]"""
    qddot: np.ndarray | None = None
    tau: np.ndarray | None = None
    phase: int = 0
    sensing: SensingRecord | None = None
    """estimates, sigmas, truth, sensor readings, estimator status, z_true, rays (tasks with sensing)"""


class Simulation:
    """``step()`` runs one tick and returns its :class:`TickRecord`; every
    callable in ``recorders`` is given it too (the runner's log, the GUI's
    rolling history)."""

    def __init__(self, task: CompiledTask | TaskSpec):
        if isinstance(task, TaskSpec):
            task = compile_task(task)
        self.recorders: list[Callable[[TickRecord], None]] = []
        self._build(task)
        self.reset()

    def _build(self, task: CompiledTask) -> None:
        self.__dict__.update(self._parts(task))

    @staticmethod
    def _parts(task: CompiledTask) -> dict:
        """Everything the simulation of ``task`` is made of, built without touching the simulation."""
        mode = task.mode(task)
        kin = Kinematics(task)
        sensing = build_sensing(task)
        phases = PhaseMachine(task, mode, sensing) if task.spec.phases else None
        controller = None if phases else Controller(task, mode)
        stages = build_stages(task, kin, mode, controller, phases, sensing)
        return {"task": task, "mode": mode, "kin": kin, "sensing": sensing, "phases": phases,
                "_controller": controller, "stages": stages,
                "_timed": [s.step for k, s in stages.items() if k != "integrate"],
                "_integrate": stages["integrate"], "_none": np.zeros(task.n_force),
                "_sensing_rec": sensing.record if sensing is not None else None}

    @property
    def t(self) -> float:
        return self.n * self.task.dt

    @property
    def F_m(self) -> np.ndarray | None:
        """The force sensor's last reading [N] per force row (None before the first tick, or without force rows)."""
        return self.sensing.F_m if self.sensing is not None else None

    def reset(self, q: np.ndarray | None = None) -> None:
        """Back to t = 0: the task's initial configuration (or ``q``), at rest, every stage's state
        (sensor queues and filters, estimates, the phase machine) as at the start; the feature poses
        are valid at once."""
        self.n = 0
        self.q = (self.task.q0 if q is None else q).copy()
        self.qdot = np.zeros(self.task.nv)
        for s in self.stages.values():
            s.reset()
        self.kin.update(self.q)  # feature poses are valid before the first step

    def set_task(self, task: CompiledTask | TaskSpec) -> None:
        """Swap in an edited task, keeping time and state where the robots
        are unchanged (a GUI edit while running). Everything new is built
        before anything is replaced: a failure leaves the simulation as it was."""
        if isinstance(task, TaskSpec):
            task = compile_task(task)
        parts = self._parts(task)
        same_robots = task.model.nq == self.task.model.nq and task.spec.robots == self.task.spec.robots
        t, q, qdot = self.t, self.q, self.qdot
        old_sensing = self.sensing
        self.__dict__.update(parts)
        self.reset(q if same_robots else None)
        if same_robots:
            self.n = int(round(t / task.dt))  # the same time, also when dt changed
            if self.mode.order == 2:
                self.qdot = qdot.copy()
            if old_sensing is not None and self.sensing is not None and self.sensing.adopt(old_sensing):
                self.stages["estimators"].place()  # the kept estimates, not the prior
                self.kin.update(self.q)

    def step(self) -> TickRecord:
        """Run one tick (sense, environment, sensors, estimators, phases, controller, integrate) from the
        current state, advance the state and t by dt, and return the tick's :class:`TickRecord`, also
        given to every recorder in ``recorders``. Never raises for a singular or infeasible QP: the
        record's status and flags say what happened."""
        t0 = time.perf_counter()
        ctx = TickContext(self.n, self.n * self.task.dt, self.q, self.qdot, self._none, self._none)
        for step in self._timed:
            step(ctx)
        elapsed = (time.perf_counter() - t0) * 1e6
        self._integrate.step(ctx)
        out, kin = (self.phases.controller if self.phases else self._controller).out, self.kin
        if self.phases is not None:
            self.phases.monitor(ctx)
        rec = TickRecord(ctx.n, ctx.t, ctx.q, ctx.qdot_log, kin.z if ctx.z_m is None else ctx.z_m, out.z_d, out.err,
                         ctx.F_m, ctx.F_true, out.F_d, _STATUS[ctx.status], _FLAGS[ctx.flags], elapsed, ctx.message,
                         list(kin.R), list(kin.p), ctx.qddot, ctx.tau, ctx.phase, self._sensing_rec)
        self.q, self.qdot = ctx.q_next, ctx.qdot_next
        self.n += 1
        for r in self.recorders:
            r(rec)
        return rec

    @property
    def controller(self) -> Controller:
        """The controller commanding the next tick (the active phase's, in a task with phases)."""
        return self.phases.controller if self.phases is not None else self._controller

    @property
    def finished(self) -> tuple[str, str] | None:
        """('success' | 'failure', message) once a final or error phase is reached, else None."""
        return self.phases.finished if self.phases is not None else None

    @property
    def events(self) -> list[dict]:
        """Phase transitions so far: tick, t, from, to, monitor."""
        return self.phases.events if self.phases is not None else []

    def jump_to_phase(self, name: str, label: str = "user jump") -> dict:
        """Switch into phase ``name`` now, as a transition would (the GUI's "jump to phase"): see
        :meth:`PhaseMachine.jump`. ValueError for a task without phases or a phase that is not there."""
        if self.phases is None:
            raise ValueError(f"phase: this task has no phases (cannot jump to '{name}')")
        F_m = self.F_m
        ctx = TickContext(self.n, self.t, self.q, self.qdot, F_m=F_m if F_m is not None else self._none)
        ctx.kin = self.kin
        return self.phases.jump(name, ctx, label)

    def feature_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(R, p) in the world of every feature at the current q (after reset or a step's sense)."""
        return list(zip(self.kin.R, self.kin.p))


def feature_poses(task: CompiledTask, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(R, p) in the world of every feature of ``task`` at configuration q."""
    kin = Kinematics(task)
    kin.update(q)
    return list(zip(kin.R, kin.p))
