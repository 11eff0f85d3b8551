"""The ``mujoco`` plant: rigid-body physics (MuJoCo) built from the task, driven by the controller's commands
through the robot's joint servo (:mod:`.plant`)."""

from .contacts import ContactPoint
from .model import MujocoSystem, build
from .plant import MujocoPlant
from .spec import MujocoPlantSpec

__all__ = ["ContactPoint", "MujocoPlant", "MujocoPlantSpec", "MujocoSystem", "build"]
