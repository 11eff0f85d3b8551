"""The ``kinematic`` plant: the task's model as the world, the default.

The robot is the controller's model: in velocity mode it tracks the
commanded qdot exactly (an ideal inner velocity loop); in acceleration mode
``qdot <- qdot + qddot dt``, then ``q <- q (+) qdot dt`` (semi-implicit
Euler); in torque mode the same with qddot from forward dynamics,
``pin.aba(q, qdot, tau - J_Z,F^T (s F_true))`` (each mode's ``integrate``, the real contacts pushing
back: :class:`~taskspec.solver.control.modes.torque.ContactTorque`), and in every mode
the URDF's position limits are end stops (:mod:`.stops`). The world is the
task's :class:`~.world.RealWorld`: the objects where their truth puts them,
compliant contacts through the real stiffness, the simulated sensors with
their seeded noise, rates and delays. No wall clock and no unseeded
randomness enter its state.

Its robot being the model, a simulation in the same process gives it the
controller's kinematics of the same state instead of evaluating them twice
(:meth:`KinematicPlant.observe`, :meth:`KinematicPlant.advance`); a loop
that only has the :class:`~.base.Plant` methods gets the same numbers from
the plant's own kinematics (tested bit for bit).
"""

from __future__ import annotations

import numpy as np

from ..compile.task import CompiledTask
from ..control.kinematics import Kinematics
from ..control.modes.torque import ContactTorque
from ..sensing.readings import Reading
from ..spec.plant import KinematicPlantSpec, PlantSpec
from ..tick.context import TickContext
from .base import Plant, register_plant
from .stops import JointStops
from .world import RealWorld


@register_plant
class KinematicPlant(Plant):
    """The task's model as the world (see the module docstring)."""

    name = "kinematic"
    spec = KinematicPlantSpec
    shares_kinematics = True
    """a simulation hands it the controller's kinematics of its own state (:meth:`observe`)"""

    def __init__(self, task: CompiledTask, settings: PlantSpec | None = None):
        super().__init__(task, settings)
        self.mode = task.mode(task)
        self.world = RealWorld(task)
        self.stops = JointStops(task)
        # the controller's own first-order command cannot pass a stop (its bounds close at most
        # limit_gain <= 1 of the distance per tick): only second-order ticks, and any command given
        # from outside (apply), are stopped
        self._own_stops = self.mode.order == 2
        self._kin: Kinematics | None = None
        self._contacts = ContactTorque(task) if self.mode.name == "torque" else None
        """torque mode with force rows: the real contacts push on the robot (their joint torque in aba)"""
        if self._contacts is not None and not self._contacts:
            self._contacts = None
        self.reset()

    def reset(self, q: np.ndarray | None = None) -> None:
        self.n = 0
        self.q = (self.task.q0 if q is None else q).copy()
        self.qdot = np.zeros(self.task.nv)
        self.world.reset()

    def restore(self, n: int, q: np.ndarray, qdot: np.ndarray) -> None:
        """Put the robot at tick n in state (q, qdot) (a GUI edit keeps time and state)."""
        self.n, self.q, self.qdot = n, q.copy(), qdot.copy()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.qdot.copy()

    # ------------------------------------------------------------------ the world of a tick

    def observe(self, kin: Kinematics, ctx: TickContext) -> dict[int, tuple[int, np.ndarray]]:
        """The world at this tick with the robot where ``kin`` says (updated at the plant's state): ctx.F_true,
        and the samples delivered ``{sensor index: (tick taken, value)}``."""
        return self.world.observe(kin, ctx)

    def readings(self) -> dict:
        kin = self._kin
        if kin is None:
            kin = self._kin = Kinematics(self.task)
        kin.update(self.q)
        ctx = TickContext(self.n, self.n * self.task.dt, self.q, self.qdot)
        ctx.kin = kin
        samples = self.world.observe(kin, ctx)
        dt, sensors = self.task.dt, self.world.sensors
        return {sensors[i].name: Reading(y, m * dt) for i, (m, y) in samples.items()}

    # ------------------------------------------------------------------ the command

    def advance(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray | None]:
        """Integrate the tick's command (ctx.x, ctx.tau) from ctx's state: (the qdot and qddot to log)."""
        tau = ctx.tau
        if self._contacts is not None and tau is not None:  # the contacts' push, F_true at this state
            tau = tau - self._contacts.torque(ctx.kin.J, ctx.F_true)
        q, qdot, qdot_log, qddot = self.mode.integrate(ctx.q, ctx.qdot, ctx.x, tau)
        self.q, self.qdot = self.stops.apply(ctx.q, q, qdot) if self._own_stops else (q, qdot)
        self.n += 1
        return qdot_log, qddot

    def apply(self, command, dt: float) -> None:
        if abs(dt - self.task.dt) > 1e-12:
            raise ValueError(f"the kinematic plant steps at the task's control.dt = {self.task.dt:g} s, not {dt:g} s")
        tau = command.tau
        if self._contacts is not None and tau is not None:  # the contacts' push: F_true of readings() at this state
            kin = self._kin
            if kin is None:
                kin = self._kin = Kinematics(self.task)
            kin.update(self.q)
            tau = tau - self._contacts.torque(kin.J, self.world.F_true)
        q, qdot, _, _ = self.mode.integrate(self.q, self.qdot, command.x, tau)
        self.q, self.qdot = self.stops.apply(self.q, q, qdot)
        self.n += 1


__all__ = ["KinematicPlant"]
