"""Gains that a task may leave to their defaults."""

from __future__ import annotations

import math


def default_kd(kp: float, kd: float | None) -> float:
    """K_D [1/s] of a second-order loop: ``kd`` if given, else critically damped, 2 sqrt(K_P)."""
    return kd if kd is not None else 2.0 * math.sqrt(kp)


__all__ = ["default_kd"]
