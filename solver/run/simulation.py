"""A simulation: the task's :class:`~taskspec.solver.tick.controller.Controller`
driving a :class:`~taskspec.solver.plants.base.Plant` (the ``kinematic`` plant
by default: the task's model as the world), tick by tick, with the record of
every tick handed to the attached recorders (the runner's log, the GUI's
rolling history).

    sim = Simulation(spec)            # or Simulation(spec, plant="mujoco")
    rec = sim.step()                  # a TickRecord: z, errors, forces, Status, Flag, the phase, the truth

One tick: the controller senses at the plant's state, the plant's sensors
deliver their samples, the controller estimates, switches phases and solves
its QP, the plant carries out the command; the record holds what the
controller saw and decided and what only the simulation knows (the real
forces, the real coordinates, the estimates' truth and NEES). With the
kinematic plant, whose robot is the model, the plant reads the controller's
kinematics of the same state rather than evaluating them twice; another
plant goes through the :class:`~taskspec.solver.plants.base.Plant` methods.

No wall clock and no unseeded randomness enter the state, so the GUI's run
and ``taskspec run`` of the same file are identical tick by tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..compile.task import CompiledTask, compile_task
from ..control.controller import QPController
from ..control.kinematics import Kinematics
from ..plants.base import Plant
from ..plants.kinematic import KinematicPlant
from ..spec.registry import PLANTS
from ..spec.task import TaskSpec
from ..tick.controller import Controller
from ..tick.record import FLAGS, STATUS, TickRecord

_READING = 32  # Flag.READING


def make_plant(task: CompiledTask, plant: str | Plant | None = None) -> Plant:
    """The plant of a simulation: a Plant given, one named (a registered plant type), else the task file's
    ``plant`` (default ``kinematic``)."""
    if isinstance(plant, Plant):
        return plant
    name = plant if plant is not None else getattr(task.spec, "plant", None) and task.spec.plant.type
    return PLANTS.lookup(name or KinematicPlant.name)(task)


class Simulation:
    """``step()`` runs one tick and returns its :class:`TickRecord`; every callable in ``recorders`` is given it
    too. ``plant``: a Plant, the name of a registered one, or None (the task file's, default kinematic)."""

    def __init__(self, task: CompiledTask | TaskSpec, plant: str | Plant | None = None):
        if isinstance(task, TaskSpec):
            task = compile_task(task)
        self.recorders: list[Callable[[TickRecord], None]] = []
        self.__dict__.update(self._parts(task, plant))
        self.reset()

    @staticmethod
    def _parts(task: CompiledTask, plant: str | Plant | None) -> dict:
        """Everything the simulation of ``task`` is made of, built without touching the simulation."""
        controller = Controller(task)
        plant = make_plant(task, plant)
        estimators = controller.stages.get("estimators")
        sensing = controller.sensing
        return {"task": task, "controller": controller, "plant": plant,
                "_fast": getattr(plant, "shares_kinematics", False), "_world": getattr(plant, "world", None),
                "_samples": getattr(plant, "samples", None),
                "_in_process": sensing is not None and callable(getattr(plant, "samples", None)),
                "_idle": getattr(getattr(plant, "world", None), "idle", False),
                "_estimates": list(zip(sensing.estimators, estimators.index)) if estimators is not None else [],
                "_sensing_rec": sensing.record if sensing is not None else None,
                "_unread": np.zeros(task.n_rows, dtype=bool) if sensing is not None and sensing.measured else None}

    # ------------------------------------------------------------------ what the parts say

    @property
    def mode(self):
        return self.controller.mode

    @property
    def kin(self) -> Kinematics:
        """The controller's kinematics at the last tick (the feature poses, z, J_Z)."""
        return self.controller.kin

    @property
    def sensing(self):
        """The controller's sensing (held readings, estimators), or None."""
        return self.controller.sensing

    @property
    def phases(self):
        return self.controller.phases

    @property
    def stages(self) -> dict:
        return self.controller.stages

    @property
    def qp(self) -> QPController:
        """The QP controller commanding the next tick (the active phase's, in a task with phases)."""
        return self.controller.qp

    @property
    def t(self) -> float:
        return self.n * self.task.dt

    @property
    def q(self) -> np.ndarray:
        """The plant's configuration now."""
        return self.plant.q if self._fast else self.plant.state()[0]

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qdot) of the plant now (one call for both: the run loop's check)."""
        return (self.plant.q, self.plant.qdot) if self._fast else self.plant.state()

    @property
    def qdot(self) -> np.ndarray:
        return self.plant.qdot if self._fast else self.plant.state()[1]

    @property
    def F_m(self) -> np.ndarray | None:
        """The force sensor's last reading [N] per force row (None before the first tick, or without force rows)."""
        return self.controller.F_m

    @property
    def finished(self) -> tuple[str, str] | None:
        """('success' | 'failure', message) once a final or error phase is reached, else None."""
        return self.controller.finished

    @property
    def events(self) -> list[dict]:
        """Phase transitions so far: tick, t, from, to, monitor."""
        return self.controller.events

    # ------------------------------------------------------------------ state

    def reset(self, q: np.ndarray | None = None) -> None:
        """Back to t = 0: the task's initial configuration (or ``q``), at rest, every stage's state
        (sensor queues and filters, estimates, the phase machine) as at the start; the feature poses
        are valid at once."""
        self.n = 0
        self.plant.reset(q)
        self.controller.reset(self.plant.state()[0])
        self._record_truth_of_estimates(0.0)

    def _record_truth_of_estimates(self, t: float) -> None:
        if self._world is not None and self._estimates:
            self._world.record_estimates(self._sensing_rec, t, self._estimates)

    def set_task(self, task: CompiledTask | TaskSpec) -> None:
        """Swap in an edited task, keeping time and state where the robots are unchanged (a GUI edit while
        running). Everything new is built before anything is replaced: a failure leaves the simulation as
        it was."""
        if isinstance(task, TaskSpec):
            task = compile_task(task)
        parts = self._parts(task, None if self._fast else self.plant.name)
        same_robots = task.model.nq == self.task.model.nq and task.spec.robots == self.task.spec.robots
        t, (q, qdot) = self.t, self.plant.state()
        old_sensing, old_world = self.sensing, self._world
        self.__dict__.update(parts)
        self.reset(q if same_robots else None)
        if not same_robots:
            return
        self.n = int(round(t / task.dt))  # the same time, also when dt changed
        if hasattr(self.plant, "restore"):
            self.plant.restore(self.n, q, qdot if self.mode.order == 2 else np.zeros(task.nv))
        if old_world is not None and self._world is not None:
            self._world.adopt(old_world)
        if old_sensing is not None and self.sensing is not None and self.sensing.adopt(old_sensing):
            self.stages["estimators"].place()  # the kept estimates, not the prior
            self.kin.update(self.q)

    # ------------------------------------------------------------------ a tick

    def step(self) -> TickRecord:
        """Run one tick (the controller at the plant's state with its sensors' samples, then the plant), advance
        the state and t by dt, and return the tick's :class:`TickRecord`, also given to every recorder in
        ``recorders``. Never raises for a singular or infeasible QP: the record's status and flags say what
        happened."""
        t0 = time.perf_counter()
        n, controller, plant = self.n, self.controller, self.plant
        t = n * self.task.dt
        if self._fast:
            ctx = controller.begin(n, t, plant.q, plant.qdot)
            controller.finish(ctx, None if self._idle else plant.observe(controller.kin, ctx))
            elapsed = (time.perf_counter() - t0) * 1e6
            qdot_log, qddot = plant.advance(ctx)
        else:
            q, qdot = plant.state()
            ctx = controller.begin(n, t, q, qdot)
            samples = self._samples() if self._in_process else None
            if samples is not None:  # a plant in this process: its samples as they are (see Plant.samples)
                controller.finish(ctx, samples)
            else:
                if controller.sensing is not None and not controller.sensing.accept(plant.readings(), ctx):
                    ctx.flags |= _READING
                controller.finish(ctx)
            elapsed = (time.perf_counter() - t0) * 1e6
            qdot_log = ctx.qdot if self.mode.order == 2 else ctx.x
            qddot = getattr(plant, "qddot", ctx.x if self.mode.order == 2 else None)
            ctx.F_true = getattr(plant, "F_true", ctx.F_true)
        if self._world is not None and self._sensing_rec is not None:
            self._world.record_truth(self._sensing_rec, controller.sensing.layout, ctx, self._estimates)
        out, kin = controller.qp.out, controller.kin
        rec = TickRecord(n, t, ctx.q, qdot_log, kin.z if ctx.z_m is None else ctx.z_m, out.z_d, out.err, ctx.F_m,
                         ctx.F_true, out.F_d, STATUS[ctx.status], FLAGS[ctx.flags], elapsed, ctx.message, list(kin.R),
                         list(kin.p), qddot, ctx.tau, ctx.phase, self._sensing_rec, self._unread_rows())
        if not self._fast:  # the plant carries out the command after the tick's record is built (once)
            plant.apply(controller.command(ctx, elapsed, rec), self.task.dt)
        self.n = n + 1
        for r in self.recorders:
            r(rec)
        return rec

    def _unread_rows(self) -> np.ndarray | None:
        """The record's ``unread``: the measured_by rows whose sensor holds no reading now."""
        unread = self._unread
        if unread is None:
            return None
        sensing = self.controller.sensing
        unread[sensing.measured_rows] = np.isnan(sensing.readings)
        return unread

    def jump_to_phase(self, name: str, label: str = "user jump") -> dict:
        """Switch into phase ``name`` now, as a transition would (the GUI's "jump to phase"): see
        :meth:`PhaseMachine.jump`. ValueError for a task without phases or a phase that is not there."""
        return self.controller.jump_to_phase(name, self.n, self.q, self.qdot, label)

    def feature_poses(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(R, p) in the world of every feature at the current q (after reset or a step's sense)."""
        return list(zip(self.kin.R, self.kin.p))


def feature_poses(task: CompiledTask, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(R, p) in the world of every feature of ``task`` at configuration q."""
    kin = Kinematics(task)
    kin.update(q)
    return list(zip(kin.R, kin.p))


__all__ = ["Simulation", "feature_poses", "make_plant"]
