"""``constant``: chi' = 0 (a fixed but unknown geometry); with process noise
q > 0 it drifts as a random walk, chi[k+1] = chi[k] + w, E[w^2] = q^2 dt
(q = 0: the prediction changes nothing)."""

from __future__ import annotations

import numpy as np

from .base import ProcessModel, register_process_model


@register_process_model
class Constant(ProcessModel):
    name = "constant"
    description = "a fixed but unknown geometry (chi' = 0; process_noise: a slow drift)"

    def blocks(self, q, dt):
        q2 = np.asarray(q, dtype=float) ** 2
        return np.eye(len(q2)), np.diag(q2 * dt)


__all__ = ["Constant"]
