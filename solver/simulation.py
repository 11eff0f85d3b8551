"""A deterministic kinematic simulation of the controlled robot.

State: tick counter n (t = n dt), configuration q, the force sensor's filter
output. One :meth:`Simulation.step`:

1. kinematics at q (features, z, J_Z);
2. contact model: true and measured forces from z;
3. controller: commanded qdot from (t, q, F_m);
4. integrate. Velocity mode: ``q <- pin.integrate(q, qdot dt)`` (the robot
   tracks qdot exactly: an ideal inner velocity loop). Acceleration mode:
   ``qdot <- qdot + qddot dt``, then ``q <- pin.integrate(q, qdot dt)``
   (semi-implicit Euler). Torque mode: the same with qddot from forward
   dynamics, ``pin.aba(q, qdot, tau)``.

No wall clock and no unseeded randomness enter the state, so the GUI's run
and ``taskspec run`` of the same file are identical tick by tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .compile import CompiledTask, compile_task
from .contact import ContactModel
from .controller import Controller, TickResult
from .spec import TaskSpec


@dataclass
class TickRecord:
    """What one tick saw and did (views into the simulation's arrays: copy to keep)."""

    n: int
    t: float
    q: np.ndarray
    qdot: np.ndarray
    z: np.ndarray
    z_d: np.ndarray
    F: np.ndarray
    F_true: np.ndarray
    F_d: np.ndarray
    status: int
    flags: int
    time_us: float
    message: str
    qddot: np.ndarray | None = None
    tau: np.ndarray | None = None


class Simulation:
    def __init__(self, task: CompiledTask | TaskSpec):
        if isinstance(task, TaskSpec):
            task = compile_task(task)
        self.task = task
        self.controller = Controller(task)
        self.contact = ContactModel(task)
        self._data = task.model.createData()
        self.reset()

    @property
    def t(self) -> float:
        return self.n * self.task.dt

    def reset(self, q: np.ndarray | None = None) -> None:
        self.n = 0
        self.q = (self.task.q0 if q is None else q).copy()
        self.qdot = np.zeros(self.task.nv)
        self.F_m: np.ndarray | None = None
        self.last: TickRecord | None = None
        self.controller.sense(self.q, self.qdot)  # feature poses are valid before the first step

    def set_task(self, task: CompiledTask | TaskSpec) -> None:
        """Swap in an edited task, keeping time and state where the robots
        are unchanged (a GUI edit while running). Everything new is built
        before anything is replaced: a failure leaves the simulation as it was."""
        if isinstance(task, TaskSpec):
            task = compile_task(task)
        controller, contact = Controller(task), ContactModel(task)
        same_robots = task.model.nq == self.task.model.nq and task.spec.robots == self.task.spec.robots
        t, q, qdot, F_m = self.t, self.q, self.qdot, self.F_m
        self.task, self.controller, self.contact = task, controller, contact
        self._data = task.model.createData()
        self.reset(q if same_robots else None)
        if same_robots:
            self.n = int(round(t / task.dt))  # the same time, also when dt changed
            if task.spec.control.mode != "velocity":
                self.qdot = qdot.copy()
            if F_m is not None and len(F_m) == task.n_force:
                self.F_m = F_m

    def step(self) -> TickRecord:
        t0 = time.perf_counter()
        ctrl = self.controller
        second_order = ctrl.second_order
        ctrl.sense(self.q, self.qdot if second_order else None)
        z = ctrl.kin.z
        F_true = self.contact.true_force(z)
        self.F_m = self.contact.measure(F_true, self.n, self.F_m)
        res: TickResult = ctrl.control(self.t, self.q, self.F_m, self.qdot if second_order else None)
        elapsed = (time.perf_counter() - t0) * 1e6
        model, dt = self.task.model, self.task.dt
        if not second_order:
            rec = TickRecord(self.n, self.t, self.q, res.qdot, z, ctrl.z_d, self.F_m, F_true, ctrl.F_d,
                             res.status, res.flags, elapsed, res.message)
            self.qdot = res.qdot
        else:
            qddot = res.qdot
            if res.tau is not None:
                qddot = pin.aba(model, self._data, self.q, self.qdot, res.tau).copy()
            rec = TickRecord(self.n, self.t, self.q, self.qdot, z, ctrl.z_d, self.F_m, F_true, ctrl.F_d,
                             res.status, res.flags, elapsed, res.message, qddot=qddot, tau=res.tau)
            self.qdot = self.qdot + qddot * dt
        self.q = pin.integrate(model, self.q, self.qdot * dt)
        self.n += 1
        self.last = rec
        return rec
