"""The robot system and its environment, the other side of the paper's
Fig. 1 from the controller: a :class:`Plant` takes the controller's
:class:`~taskspec.solver.tick.command.Command`, moves the robot, and says
where it is and what its sensors read.

    plant.reset()
    for n in range(T):
        q, qdot = plant.state()
        command = controller.step(n * dt, q, qdot, plant.readings())
        plant.apply(command, dt)

A plant is one file: subclass :class:`Plant` with a ``name`` and a ``spec``
(its task-file model, a :class:`~taskspec.solver.spec.plant.PlantSpec` with
``type: Literal["<name>"]`` and its settings), :func:`register_plant`, and a
task file's ``plant`` (or ``taskspec run --plant``) can name it. The built-in ones: ``kinematic`` (the task's model
as the world: an ideal velocity loop or forward dynamics, the contacts
through the task's stiffness, the simulated sensors), ``mujoco`` (rigid-body
dynamics with friction, contacts and joint stops).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..compile.task import CompiledTask
from ..spec.plant import PlantSpec
from ..spec.registry import PLANTS, check_tagged_model


class Plant:
    """A robot system the controller drives (see the module docstring). ``task`` is the compiled task it
    realises; its state is the model's configuration and velocity (``task.model``: nq, nv)."""

    name: ClassVar[str]
    spec: ClassVar[type[PlantSpec]]
    """its task-file model (``plant`` of a task file: ``type`` and the plant's settings)"""

    def __init__(self, task: CompiledTask, settings: PlantSpec | None = None):
        self.task = task
        own = task.spec.plant if task.spec.plant is not None and task.spec.plant.type == self.name else None
        self.settings = settings if settings is not None else own if own is not None else \
            type(self).spec(type=self.name)
        """the plant's settings: those given, else the task file's ``plant`` if it is this plant, else the defaults"""

    def reset(self, q: np.ndarray | None = None) -> None:
        """Back to the task's initial state (or configuration ``q``), at rest, at t = 0."""
        raise NotImplementedError

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qdot): the measured configuration and velocity now (copies)."""
        raise NotImplementedError

    def readings(self) -> dict:
        """What the sensors deliver now: ``{sensor name: Reading or Wrench}`` (a sensor without a sample at
        this tick is left out)."""
        raise NotImplementedError

    samples = None
    """optional, for a plant in the controller's process: ``samples() -> {sensor index: (tick taken,
    value)} or None``, this tick's readings as the controller takes them, without the checks of
    :meth:`readings` (the simulation then skips those; None: use :meth:`readings` this tick)"""

    def apply(self, command, dt: float) -> None:
        """Carry out ``command`` for dt [s]: the plant's state moves on to the next tick."""
        raise NotImplementedError


def register_plant(cls: type[Plant]) -> type[Plant]:
    """Make a plant available to task files by its ``name`` (usable as a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Plant)):
        raise TypeError(f"{cls!r} is not a Plant")
    check_tagged_model(cls.__name__, getattr(cls, "spec", None), PlantSpec, "type", cls.name)
    PLANTS.add(cls.name, cls)
    return cls


__all__ = ["PLANTS", "Plant", "register_plant"]
