"""The controller on its own, for any robot loop: the controller side of the
paper's Fig. 1 (sense, estimators, phases, laws, the QP hierarchy), and
nothing that moves the robot or invents its world.

    controller = Controller(task)                 # a TaskSpec or a compiled task
    controller.reset()                            # at the task's q0 (controller.q0)
    while running:                                # at the task's rate, 1 / control.dt
        q, qdot = robot.state()
        command = controller.step(t, q, qdot, {"ft": Reading(wrench_rows, t)})
        robot.send(command.x if command.mode != "torque" else command.tau)

``step`` takes the measured configuration q (``controller.model.nq``) and
velocity qdot (``nv``) at time t [s] (the tick n = t / dt), and the readings
the sensors delivered since the last tick (``{sensor name: Reading}``; a
force sensor may give a :class:`~taskspec.solver.sensing.readings.Wrench`);
it returns the :class:`~.command.Command` of the task's control mode, with
the tick's :class:`~.record.TickRecord`. A reading that cannot be used
raises :class:`~taskspec.solver.sensing.readings.ReadingError` (an unknown
sensor, a wrong shape, a stamp from the future) or flags the tick
(``Flag.READING``: a due reading missing, a NaN, one older than the one
held); the sensor's last reading is then held. A singular or infeasible QP
never raises: the command is the mode's safe one and the record says why.

A :class:`~taskspec.solver.run.simulation.Simulation` is this controller and
a plant; in the same process it hands the plant's samples over without the
checks (:meth:`Controller.begin`, :meth:`Controller.finish`).
"""

from __future__ import annotations

import time

import numpy as np

from ..compile.task import CompiledTask, compile_task
from ..control.controller import QPController
from ..control.kinematics import Kinematics
from ..sensing.readings import ReadingError
from ..spec.task import TaskSpec
from .command import Command
from .context import TickContext
from .phases import PhaseMachine
from .pipeline import build_stages
from .record import FLAGS, STATUS, TickRecord
from .sensing_system import build_sensing

_READING = 32  # Flag.READING


class Controller:
    """The controller side of one task (see the module docstring)."""

    def __init__(self, task: CompiledTask | TaskSpec):
        if isinstance(task, TaskSpec):
            task = compile_task(task)
        self.task = task
        self.model = task.model
        """the Pinocchio model it controls (every robot of the task in one: nq, nv, joint and frame names)"""
        self.q0 = task.q0.copy()
        """the task's initial configuration"""
        self.mode = task.mode(task)
        self.kin = Kinematics(task)
        self.sensing = build_sensing(task)
        """the controller's sensing (held readings, estimators, their record), or None"""
        self.phases = PhaseMachine(task, self.mode, self.sensing) if task.spec.phases else None
        self._qp = None if self.phases else QPController(task, self.mode)
        self.stages = build_stages(task, self.kin, self.mode, self._qp, self.phases, self.sensing)
        self._sense = self.stages["sense"].step
        self._after = [s.step for k, s in self.stages.items() if k != "sense"]
        self._none = np.zeros(task.n_force)
        self.n = 0
        self.reset()

    # ------------------------------------------------------------------ state

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Back to t = 0: every stage's state (estimates, the phase machine, held readings) as at the start,
        the feature poses at ``q0`` (default the task's)."""
        self.n = 0
        for s in self.stages.values():
            s.reset()
        if self.sensing is not None:
            self.sensing.reset_readings()
        self.kin.update(self.q0 if q0 is None else q0)

    @property
    def tick_path(self) -> dict:
        """Which code runs this controller's tick: ``kinematics`` (the stage's :meth:`Kinematics.describe`:
        native or python, and why), ``hierarchy`` (per plan: the whole task, or each phase: 'native'
        where its one level's closed form is compiled, the ticks with an active bound then still run
        the QP in Python; or 'python' and why; with ``laws``: 'native' where the first-order laws, the
        bounds and the posture rate run in the same call, else 'python' and ``why_laws_python``) and
        ``rest`` (the targets' profiles, sensing, estimators, phases: 'python', the reference
        implementation, until they have compiled twins)."""
        qps = [self._qp] if self.phases is None else [pl.controller for pl in self.phases.plans]
        names = ["task"] if self.phases is None else [pl.name for pl in self.phases.plans]
        hier = {n: ({"path": q.path, **q.laws_path, **q.qp_path} if q.path == "native" else
                    {"path": "python", "why_python": q.why_python}) for n, q in zip(names, qps)}
        return {"kinematics": self.kin.describe(), "hierarchy": hier, "rest": "python"}

    @property
    def qp(self) -> QPController:
        """The QP controller commanding the next tick (the active phase's, in a task with phases)."""
        return self.phases.controller if self.phases is not None else self._qp

    @property
    def F_m(self) -> np.ndarray | None:
        """The force reading the force law sees [N] per force row (None before the first tick, or without force
        rows)."""
        return self.sensing.F_m if self.sensing is not None else None

    # ------------------------------------------------------------------ a tick

    def step(self, t: float, q: np.ndarray, qdot: np.ndarray, readings: dict | None = None) -> Command:
        """One tick at time t [s] from the measured state (q, qdot) and the readings delivered since the
        last tick: the command, with the tick's record (see the module docstring)."""
        t0 = time.perf_counter()
        q, qdot = _state(q, self.model.nq, "q"), _state(qdot, self.model.nv, "qdot")
        ctx = self.begin(int(round(t / self.task.dt)), t, q, qdot)
        if self.sensing is not None and not self.sensing.accept(readings or {}, ctx):
            ctx.flags |= _READING
        elif self.sensing is None and readings:
            raise ReadingError(f"readings {sorted(readings)}: the task has no sensors")
        self.finish(ctx)
        return self.command(ctx, (time.perf_counter() - t0) * 1e6)

    def begin(self, n: int, t: float, q: np.ndarray, qdot: np.ndarray) -> TickContext:
        """The sense stage of tick n at t: kinematics once at q (and what the mode needs of qdot)."""
        ctx = TickContext(n, t, q, qdot, self._none, self._none)
        self._sense(ctx)
        return ctx

    def finish(self, ctx: TickContext, samples: dict | None = None) -> None:
        """The rest of the tick, from the readings on: ``samples`` ``{sensor index: (tick taken, value)}`` from a
        plant in the same process (delivered as they are), else those :meth:`step` accepted; then the
        estimators, the phases, the controller, and the monitors of the phase's transitions."""
        if samples is not None and self.sensing is not None:
            self.sensing.deliver(samples, ctx)
        for step in self._after:
            step(ctx)
        if self.phases is not None:
            self.phases.monitor(ctx)
        self.n = ctx.n + 1

    def command(self, ctx: TickContext, time_us: float = 0.0, record: TickRecord | None = None) -> Command:
        """The Command of a finished tick, with its record: what the controller knows of it, or ``record`` (a
        simulation's, which adds what only it knows, built once)."""
        out, kin = self.qp.out, self.kin
        second = self.mode.order == 2
        rec = record if record is not None else TickRecord(ctx.n, ctx.t, ctx.q, ctx.qdot if second else ctx.x, kin.z if ctx.z_m is None else ctx.z_m,
                         out.z_d, out.err, ctx.F_m, ctx.F_true, out.F_d, STATUS[ctx.status], FLAGS[ctx.flags],
                         time_us, ctx.message, list(kin.R), list(kin.p), ctx.x if second else None, ctx.tau,
                         ctx.phase, self.sensing.record if self.sensing is not None else None)
        estimates = {e.name: (e.x, e.P) for e in self.sensing.estimators} if self.sensing is not None else {}
        return Command(self.task.spec.control.mode, self.mode.order, ctx.x, ctx.tau, rec, estimates)

    # ------------------------------------------------------------------ phases

    @property
    def finished(self) -> tuple[str, str] | None:
        """('success' | 'failure', message) once a final or error phase is reached, else None."""
        return self.phases.finished if self.phases is not None else None

    @property
    def events(self) -> list[dict]:
        """Phase transitions so far: tick, t, from, to, monitor."""
        return self.phases.events if self.phases is not None else []

    def jump_to_phase(self, name: str, n: int, q: np.ndarray, qdot: np.ndarray, label: str = "user jump") -> dict:
        """Switch into phase ``name`` at tick n (state q, qdot), as a transition would: see
        :meth:`PhaseMachine.jump`. ValueError for a task without phases or a phase that is not there."""
        if self.phases is None:
            raise ValueError(f"phase: this task has no phases (cannot jump to '{name}')")
        F_m = self.F_m
        ctx = TickContext(n, n * self.task.dt, q, qdot, F_m=F_m if F_m is not None else self._none)
        ctx.kin = self.kin
        return self.phases.jump(name, ctx, label)


def _state(a, size: int, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape != (size,):
        raise ValueError(f"{what}: {size} numbers expected (the model's {'nq' if what == 'q' else 'nv'}), got shape "
                         f"{a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{what}: not finite ({a})")
    return a


__all__ = ["Controller"]
