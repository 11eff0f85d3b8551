"""What one tick saw and did, for the log, the GUI's plots and a robot loop:
a :class:`TickRecord`. Small integers in the hot loop, enums here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.status import Flag, Status
from ..sensing.layout import SensingRecord

STATUS = {int(s): s for s in Status}
"""the status enum of each small integer the tick reports"""
FLAGS = [Flag(i) for i in range(64)]
"""the flag set of each small integer the tick reports"""


@dataclass(slots=True)
class TickRecord:
    """What one tick saw and did. Arrays are views into the controller's and the plant's
    buffers, valid until the next step: copy what you keep (a Recorder does). A controller on its
    own fills what it knows; a simulation adds the plant's (F_true, the actual qddot, the truth)."""

    n: int
    t: float
    q: np.ndarray
    """configuration at t"""
    qdot: np.ndarray
    """velocity mode: the commanded joint velocity; second order: the velocity at t"""
    z: np.ndarray
    """every constraint row's coordinate (the task's flat row order)"""
    z_d: np.ndarray
    error: np.ndarray
    """per row: z - z_d [m, rad], F_m - F_d [N] for force rows, the violation of an inequality"""
    F: np.ndarray
    """measured force per force row [N]"""
    F_true: np.ndarray
    F_d: np.ndarray
    status: Status
    flags: Flag
    time_us: float
    message: str
    feature_R: list[np.ndarray]
    """world orientation of every feature (the task's feature order)"""
    feature_p: list[np.ndarray]
    """world position of every feature [m]"""
    qddot: np.ndarray | None = None
    tau: np.ndarray | None = None
    phase: int = 0
    sensing: SensingRecord | None = None
    """estimates, sigmas, truth, sensor readings, estimator status, z_true, rays (tasks with sensing)"""
    unread: np.ndarray | None = None
    """per constraint row (the task's flat row order), True where the row is ``measured_by`` a sensor
    that holds no reading for it (none delivered yet, or no value in its latest sample): the row's z
    and error are then the target's, not a measurement. None when no row is measured_by a sensor
    (or the record's maker does not say). Not part of the log arrays."""


__all__ = ["FLAGS", "STATUS", "TickRecord"]
