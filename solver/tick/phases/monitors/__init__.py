"""Monitor kinds (see :mod:`.base`); the built-in ones register themselves on import."""

from ....spec.registry import batch
from .base import MONITORS, Check, MonitorEnv, MonitorKind, describe, register_monitor

with batch():  # the built-in kinds register themselves (in the order the GUI lists them); one rebuild
    from . import time, error_below, threshold, all_of, any_of  # noqa: F401,I001

__all__ = ["Check", "MONITORS", "MonitorEnv", "MonitorKind", "describe", "register_monitor"]
