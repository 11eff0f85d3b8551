"""``random_walk``: chi' = w, white noise of spectral density q^2
[unit^2/s]: chi[k+1] = chi[k] + w, E[w^2] = q^2 dt (the discretisation of
``constant`` with process noise, named for what it means: a geometry that
wanders)."""

from __future__ import annotations

from .base import register_process_model
from .constant import Constant


@register_process_model
class RandomWalk(Constant):
    name = "random_walk"
    description = "a geometry that wanders (chi' = w, process_noise q [unit/sqrt(s)])"


__all__ = ["RandomWalk"]
