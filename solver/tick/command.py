"""What crosses the paper's Fig. 1 boundary between the controller and the
robot system: the readings a loop hands the controller, and the command it
gets back.

A :class:`Reading` is one sensor's sample: its value in the sensor's units
and the time it was taken, on the controller's clock (a sample taken at tick
n is stamped t = n dt; one delivered ``delay`` ticks later keeps its stamp,
and the controller predicts it with the robot poses of that tick). Its value
is what the sensor kind reads (``SensorModel.dim`` numbers: one per force
row for the force sensor, one range for a distance sensor, the measured
coordinates for a pose sensor); a force sensor also takes a :class:`Wrench`
at a frame, which the controller resolves into its force rows.

A :class:`Command` is what the control mode asks for: joint velocities
(velocity mode), joint accelerations (acceleration mode) or joint torques
with the accelerations they realise (torque mode), with the tick's record
(z, errors, forces, status, flags, phase) and the estimator state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sensing.readings import Reading, ReadingError, Wrench


@dataclass
class Command:
    """The controller's answer for one tick. ``x`` is what the control mode solves for: the joint velocities
    [rad/s, m/s] in velocity mode, the joint accelerations [rad/s^2, m/s^2] in acceleration and torque mode;
    ``tau`` the joint torques [N m, N] in torque mode (saturated at the torque limits). Arrays are views valid
    until the controller's next step: copy what you keep."""

    mode: str
    """the control mode's name: how a plant realises the command"""
    order: int
    """1: ``x`` is a velocity; 2: an acceleration"""
    x: np.ndarray
    tau: np.ndarray | None
    record: object
    """the tick's :class:`~.record.TickRecord` (what the controller saw and decided)"""
    estimates: dict = field(default_factory=dict)
    """per estimator: (state estimate, covariance), the estimator's own state"""

    @property
    def qdot(self) -> np.ndarray | None:
        """The commanded joint velocities (velocity mode), else None."""
        return self.x if self.order == 1 else None

    @property
    def qddot(self) -> np.ndarray | None:
        """The commanded joint accelerations (acceleration and torque modes), else None."""
        return self.x if self.order == 2 else None


__all__ = ["Command", "Reading", "ReadingError", "Wrench"]
