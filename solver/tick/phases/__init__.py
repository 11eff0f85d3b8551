"""Task phases: the phase machine (:mod:`.machine`) and the monitor kinds that
fire its transitions (:mod:`.monitors`, a registry)."""

from .machine import PhaseMachine, PhasePlan, PhaseProfile
from .monitors import MONITORS, MonitorEnv, MonitorKind, describe, register_monitor

__all__ = ["MONITORS", "MonitorEnv", "MonitorKind", "PhaseMachine", "PhasePlan", "PhaseProfile", "describe",
           "register_monitor"]
