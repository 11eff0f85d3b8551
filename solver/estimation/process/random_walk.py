"""``random_walk``: chi' = w, white noise of spectral density q^2
[unit^2/s]: chi[k+1] = chi[k] + w, E[w^2] = q^2 dt."""

from __future__ import annotations

import numpy as np

from .base import ProcessModel, register_process_model


@register_process_model
class RandomWalk(ProcessModel):
    name = "random_walk"
    description = "a geometry that wanders (chi' = w, process_noise q [unit/sqrt(s)])"

    def blocks(self, q, dt):
        q2 = np.asarray(q, dtype=float) ** 2
        return np.eye(len(q2)), np.diag(q2 * dt)


__all__ = ["RandomWalk"]
