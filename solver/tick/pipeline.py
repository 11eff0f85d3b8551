"""One control tick as a pipeline of stages (the paper's Fig. 1 loop).

Each stage has ``reset()`` (back to t = 0) and ``step(ctx)``; they run in
this order and meet in one :class:`TickContext`:

=============  ==========================================  ===========================================
stage          reads                                       writes
=============  ==========================================  ===========================================
sense          q, qdot                                     kin (feature poses, z, J_Z), zdot, drift, flags
environment    kin, t                                      real (the simulated truth), F_true (contacts)
sensors        real, F_true, n                             F_m, samples, z_m (seeded noise, rate, delay)
estimators     samples, kin                                placed features (z, J_Z), zdot_u (feedforward)
phases         t, errors, forces                           phase (task phases; none yet)
controller     kin, zdot, drift, F_m, t                    x, tau, status, flags, message
integrate      q, qdot, x, tau                             q_next, qdot_next, qdot_log, qddot
record         everything above                            the TickRecord, every attached recorder
=============  ==========================================  ===========================================

A stage with nothing to do is not in the list (a task without force rows
has no environment and sensors stage), so it costs nothing. A task with
sensing (truth, sensors, uncertainties, estimators, measured_by) gets the
stages of :mod:`taskspec.solver.tick.sensing_stages` instead. The tick is a
pure function of (compiled task, state, t): no wall clock and no unseeded
randomness enter it.
"""

from __future__ import annotations

import numpy as np

from ..compile.task import CompiledTask
from ..control.controller import Controller
from ..sensing.contact import Environment
from ..control.kinematics import Kinematics
from ..control.modes import Mode
from ..sensing.legacy_force import ForceSensor

_EMPTY = np.zeros(0)


class TickContext:
    """What the stages of one tick read and write (see the module docstring).
    A plain slotted class: one is made per tick."""

    __slots__ = ("n", "t", "q", "qdot", "kin", "zdot", "drift", "F_true", "F_m", "estimates", "phase", "x", "tau",
                 "status", "flags", "message", "q_next", "qdot_next", "qdot_log", "qddot", "real", "samples", "z_m",
                 "zdot_u")

    def __init__(self, n: int, t: float, q: np.ndarray, qdot: np.ndarray, F_true: np.ndarray = _EMPTY,
                 F_m: np.ndarray = _EMPTY):
        self.n, self.t, self.q, self.qdot = n, t, q, qdot
        self.kin: Kinematics | None = None
        self.zdot: np.ndarray | None = None
        """J_Z qdot per row (second order)"""
        self.drift: np.ndarray | None = None
        """Jdot_Z qdot per row (second order)"""
        self.F_true, self.F_m = F_true, F_m
        self.estimates: dict = {}
        self.phase = 0
        self.x: np.ndarray = _EMPTY
        """the command: joint velocities (first order) or accelerations (second order)"""
        self.tau: np.ndarray | None = None
        self.status = 0
        self.flags = 0
        self.message = ""
        self.q_next = self.qdot_next = self.qdot_log = _EMPTY
        self.qddot: np.ndarray | None = None
        self.real = self.samples = self.z_m = self.zdot_u = None
        """sensing: the real world (a View), the samples delivered this tick, z_m per row
        (measured_by; NaN: no reading), the feedforward J_u chi_hat' per row"""


class Stage:
    name = "stage"

    def reset(self) -> None:
        """Back to the state at t = 0."""

    def step(self, ctx: TickContext) -> None:
        raise NotImplementedError


class SenseStage(Stage):
    """Kinematics once: joint Jacobians, feature placements, z and J_Z; then
    what the mode needs besides (zdot and Jdot_Z qdot in second order)."""

    name = "sense"

    def __init__(self, kin: Kinematics, mode: Mode):
        self.kin, self.mode = kin, mode
        self.update = kin.update
        """kin.update_partial when the estimators stage evaluates some rows itself"""

        self._second = mode.order == 2

    def step(self, ctx):
        kin = self.kin
        self.update(ctx.q)
        ctx.kin = kin
        if self._second:
            mode = self.mode
            mode.sense(kin, ctx.q, ctx.qdot)
            ctx.zdot, ctx.drift = mode.zdot, mode.drift
        ctx.flags = 2 if kin.singular else 0  # Flag.SINGULAR


class EnvironmentStage(Stage):
    name = "environment"

    def __init__(self, env: Environment):
        self.env = env

    def step(self, ctx):
        ctx.F_true = self.env.true_force(ctx.kin.z, ctx.kin.R, ctx.kin.p)


class SensorsStage(Stage):
    """The force sensor; its previous reading is part of the simulation's state."""

    name = "sensors"

    def __init__(self, sensor: ForceSensor):
        self.sensor = sensor
        self.last: np.ndarray | None = None

    def reset(self):
        self.last = None

    def step(self, ctx):
        self.last = ctx.F_m = self.sensor.measure(ctx.F_true, ctx.n, self.last)


class EstimatorsStage(Stage):
    """On-line estimation of uncertain geometry (reads sensor readings, writes
    ctx.estimates and moves uncertain features). No estimator yet: never in
    the pipeline."""

    name = "estimators"

    def step(self, ctx):
        pass


class PhasesStage(Stage):
    """Task phases (:mod:`taskspec.solver.tick.phases`): applies a pending
    transition (the monitors ran after the previous tick's controller) and
    writes ctx.phase. Only in the pipeline of a task with phases."""

    name = "phases"

    def __init__(self, machine):
        self.machine = machine
        self.step = machine.step

    def reset(self):
        self.machine.reset()


class PhasedControllerStage(Stage):
    """The controller stage of a task with phases: the active phase's plan."""

    name = "controller"

    def __init__(self, machine):
        self.machine = machine

    def step(self, ctx):
        self.machine.controller.step(ctx)


class ControllerStage(Stage):
    name = "controller"

    def __init__(self, controller: Controller):
        self.controller = controller
        self.step = controller.step  # one call less per tick


class IntegrateStage(Stage):
    name = "integrate"

    def __init__(self, mode: Mode):
        self.mode = mode

    def step(self, ctx):
        ctx.q_next, ctx.qdot_next, ctx.qdot_log, ctx.qddot = self.mode.integrate(ctx.q, ctx.qdot, ctx.x, ctx.tau)


def build_stages(task: CompiledTask, kin: Kinematics, mode: Mode, controller: Controller,
                 phases=None) -> dict[str, Stage]:
    """The stages this task needs, in tick order (record is the simulation's own).
    With ``phases`` (a :class:`taskspec.solver.tick.phases.PhaseMachine`) the phases
    stage applies transitions and the controller stage runs the active phase's plan."""
    stages: dict[str, Stage] = {"sense": SenseStage(kin, mode)}
    from ..sensing.layout import has_sensing

    if has_sensing(task.spec):
        from .sensing_stages import sensing_stages

        stages.update(sensing_stages(task, kin, mode.order))
        if "estimators" in stages and mode.order == 1:  # it places the estimated features, then evaluates their rows
            kin.defer(stages["estimators"].system.estimated_features)
            stages["sense"].update = kin.update_partial
    elif task.n_force:
        stages["environment"] = EnvironmentStage(Environment(task))
        stages["sensors"] = SensorsStage(ForceSensor(task))
    if phases is not None:
        if "sensors" in stages and hasattr(stages["sensors"], "system"):  # monitors on readings and estimates
            phases.attach_sensing(stages["sensors"].system, stages["sensors"])
        stages["phases"] = PhasesStage(phases)
        stages["controller"] = PhasedControllerStage(phases)
    else:
        stages["controller"] = ControllerStage(controller)
    stages["integrate"] = IntegrateStage(mode)
    return stages


STAGE_ORDER = ("sense", "environment", "sensors", "estimators", "phases", "controller", "integrate", "record")

__all__ = ["STAGE_ORDER", "ControllerStage", "EnvironmentStage", "EstimatorsStage", "IntegrateStage", "PhasesStage",
           "SenseStage", "SensorsStage", "Stage", "TickContext", "build_stages"]
