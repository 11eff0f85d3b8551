"""``plant``: what carries out the controller's commands when a task is run
(the robot side of the paper's Fig. 1). A task file may name one; without
it, ``taskspec run`` and the GUI use the ``kinematic`` plant (the task's
model as the world). ``taskspec run --plant NAME`` overrides the file.

Every plant kind is registered (:func:`taskspec.solver.register_plant`) with
its model here: a subclass of :class:`PlantSpec` with ``type:
Literal["<name>"]`` and the plant's own settings, so that a task file's
``plant`` is checked (JSON paths such as ``plant.timestep``) and written
like every other part of it.
"""

from __future__ import annotations

from typing import Literal

from .base import _Model


class PlantSpec(_Model):
    """What every plant of a task file has: its ``type`` (a registered plant's name)."""

    type: str


class KinematicPlantSpec(PlantSpec):
    """The task's model as the world (the default): an ideal velocity loop, or forward dynamics of the
    model in torque mode; the contacts through the task's stiffness; the simulated sensors."""

    type: Literal["kinematic"]


__all__ = ["KinematicPlantSpec", "PlantSpec"]
