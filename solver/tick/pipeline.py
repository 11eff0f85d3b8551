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
phases         t, errors, forces, readings, estimates      phase (a pending transition applied)
controller     kin, zdot, drift, F_m, t                    x, tau, status, flags, message
integrate      q, qdot, x, tau                             q_next, qdot_next, qdot_log, qddot
record         everything above                            the TickRecord, every attached recorder
=============  ==========================================  ===========================================

A stage with nothing to do is not in the list (a task without force rows
or sensing has no environment and sensors stage; one without estimators no
estimators stage), so it costs nothing. Environment, sensors and
estimators are :mod:`.sensing_stages`, over the task's one
:class:`~.sensing_system.SensingSystem`. The tick is a pure function of
(compiled task, state, t): no wall clock and no unseeded randomness enter it.
"""

from __future__ import annotations

from ..compile.task import CompiledTask
from ..control.controller import Controller
from ..control.kinematics import Kinematics
from ..control.modes import Mode
from .context import Stage, TickContext
from .sensing_stages import sensing_stages
from .sensing_system import SensingSystem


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


def build_stages(task: CompiledTask, kin: Kinematics, mode: Mode, controller: Controller | None,
                 phases=None, sensing: SensingSystem | None = None) -> dict[str, Stage]:
    """The stages this task needs, in tick order (record is the simulation's own).
    ``sensing`` (the task's :class:`~.sensing_system.SensingSystem`, None when it
    senses nothing) adds environment, sensors and estimators; ``phases`` (a
    :class:`~.phases.PhaseMachine`) the phases stage, whose active plan the
    controller stage runs."""
    stages: dict[str, Stage] = {"sense": SenseStage(kin, mode)}
    if sensing is not None:
        stages.update(sensing_stages(sensing, kin, mode.order))
        if "estimators" in stages and mode.order == 1:  # it places the estimated features, then evaluates their rows
            kin.defer(sensing.estimated_features)
            stages["sense"].update = kin.update_partial
    if phases is not None:
        stages["phases"] = PhasesStage(phases)
        stages["controller"] = PhasedControllerStage(phases)
    else:
        stages["controller"] = ControllerStage(controller)
    stages["integrate"] = IntegrateStage(mode)
    return stages


STAGE_ORDER = ("sense", "environment", "sensors", "estimators", "phases", "controller", "integrate", "record")

__all__ = ["STAGE_ORDER", "ControllerStage", "IntegrateStage", "PhasedControllerStage", "PhasesStage", "SenseStage",
           "Stage", "TickContext", "build_stages"]
