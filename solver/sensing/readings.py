"""What a sensor's sample is when a robot loop hands it to the controller
(:meth:`taskspec.solver.Controller.step`): a :class:`Reading` (the sensor
kind's values, and when they were taken), or for a force sensor a
:class:`Wrench` at a frame, which the force sensor resolves into its force
rows. A reading the controller cannot use raises :class:`ReadingError`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class ReadingError(ValueError):
    """A reading the controller cannot use: an unknown sensor, a wrong shape, a value out of range, a time
    stamp from the future. The message names the sensor and what was expected."""


@dataclass(frozen=True)
class Reading:
    """One sensor's sample: ``value`` [the sensor's units], taken at time ``t`` [s] on the controller's clock."""

    value: np.ndarray
    t: float


@dataclass(frozen=True)
class Wrench:
    """A force/torque sensor's sample: ``force`` [N] and ``torque`` [N m] (3 each) acting on the tool at the origin
    of ``frame`` (a feature name or ``<robot>/<frame>``), expressed in that frame's axes, taken at time ``t``."""

    force: np.ndarray
    torque: np.ndarray
    frame: str
    t: float


__all__ = ["Reading", "ReadingError", "Wrench"]
