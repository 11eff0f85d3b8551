"""The controller's side of one tick as a pipeline of stages (the paper's
Fig. 1 loop, less the robot and its world, which are the plant's).

Each stage has ``reset()`` (back to t = 0) and ``step(ctx)``; they run in
this order and meet in one :class:`TickContext`:

=============  ==========================================  ===========================================
stage          reads                                       writes
=============  ==========================================  ===========================================
sense          q, qdot                                     kin (feature poses, z, J_Z), zdot, drift, flags
(readings)     the plant's samples of this tick            F_m, samples, z_m (held between samples)
estimators     samples, kin                                placed features (z, J_Z), zdot_u (feedforward)
phases         t, errors, forces, readings, estimates      phase (a pending transition applied)
controller     kin, zdot, drift, F_m, t                    x, tau, status, flags, message
=============  ==========================================  ===========================================

The readings are delivered between sense and the estimators by the
:class:`~.controller.Controller` (checked when they come from a loop,
as they are when they come from a plant in the same process); the plant then
carries out the command. A stage with nothing to do is not in the list (a
task without estimators has no estimators stage, one without phases no
phases stage), so it costs nothing. The tick is a pure function of
(compiled task, state, t, readings): no wall clock and no unseeded randomness
enter it.
"""

from __future__ import annotations

from ..compile.task import CompiledTask
from ..control.controller import QPController
from ..control.kinematics import Kinematics
from ..control.modes import Mode
from .context import Stage, TickContext
from .sensing_stages import EstimatorsStage
from .sensing_system import ControllerSensing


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

    def __init__(self, controller: QPController):
        self.controller = controller
        self.step = controller.step  # one call less per tick


def build_stages(task: CompiledTask, kin: Kinematics, mode: Mode, controller: QPController | None,
                 phases=None, sensing: ControllerSensing | None = None) -> dict[str, Stage]:
    """The controller's stages this task needs, in tick order. ``sensing`` (the task's
    :class:`~.sensing_system.ControllerSensing`, None when it senses nothing) adds the estimators,
    if it has any; ``phases`` (a :class:`~.phases.PhaseMachine`) the phases stage, whose active plan
    the controller stage runs."""
    stages: dict[str, Stage] = {"sense": SenseStage(kin, mode)}
    if sensing is not None and sensing.estimators:
        stages["estimators"] = EstimatorsStage(sensing, kin, mode.order)
        if mode.order == 1:  # it places the estimated features, then evaluates their rows
            kin.defer(sensing.estimated_features)
            stages["sense"].update = kin.update_partial
    if phases is not None:
        stages["phases"] = PhasesStage(phases)
        stages["controller"] = PhasedControllerStage(phases)
    else:
        stages["controller"] = ControllerStage(controller)
    return stages


STAGE_ORDER = ("sense", "estimators", "phases", "controller")

__all__ = ["STAGE_ORDER", "ControllerStage", "PhasedControllerStage", "PhasesStage", "SenseStage",
           "Stage", "TickContext", "build_stages"]
