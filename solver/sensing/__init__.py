"""Sensing (the paper's Fig. 1: sensors feeding the controller and the
estimators): the sensor kinds (:mod:`.force`, :mod:`.distance`,
:mod:`.pose`, each one file registered with :func:`register_sensor` on
:mod:`.base` with :mod:`.noise`), the tree of objects and the world displaced
by uncertainty coordinates (:mod:`.frames`, :mod:`.scene`, :mod:`.view`),
ray casting (:mod:`.raycast`), the contacts (:mod:`.contact`), the simulated
truth (:mod:`.truth`) and the log layout (:mod:`.layout`)."""

from ..spec.registry import batch
from .base import SensorModel, register_sensor

with batch():  # the built-in kinds register themselves; the document's union is rebuilt once
    from . import distance, force, pose  # noqa: F401

__all__ = ["SensorModel", "register_sensor"]
