"""Plants: the robot system and its environment (:mod:`.base`); the built-in
ones register themselves on import: ``kinematic`` (:mod:`.kinematic`, the
task's model as the world, over :mod:`.world`)."""

from ..spec.registry import PLANTS
from . import kinematic  # noqa: F401  (it registers itself)
from .base import Plant, register_plant

__all__ = ["PLANTS", "Plant", "register_plant"]
