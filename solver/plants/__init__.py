"""Plants: the robot system and its environment (:mod:`.base`); the built-in
ones register themselves on import: ``kinematic`` (:mod:`.kinematic`, the
task's model as the world, over :mod:`.world`) and ``mujoco``
(:mod:`.mujoco`, rigid-body physics)."""

from ..spec.registry import PLANTS
from . import kinematic, mujoco  # noqa: F401  (they register themselves)
from .base import Plant, register_plant

__all__ = ["PLANTS", "Plant", "register_plant"]
