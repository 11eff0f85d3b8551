"""``constant_velocity``: chi'' = w (a white acceleration of spectral
density q^2 [unit^2/s^3]); the state is (chi, chi') and over one tick

    F = [[1, dt], [0, 1]],    Q = q^2 [[dt^3/3, dt^2/2], [dt^2/2, dt]]

per coordinate. The rate chi' is estimated (prior N(rate_mean,
rate_sigma^2)) and the controller adds the feedforward -J_u chi_hat' to the
rows of the constraints on the object (IJRR 2007, a conveyor)."""

from __future__ import annotations

import numpy as np

from ...spec.errors import Issue
from .base import ProcessModel, register_process_model


@register_process_model
class ConstantVelocity(ProcessModel):
    name = "constant_velocity"
    has_rate = True
    description = "a moving geometry (chi'' = w: the rate is estimated too, and fed forward)"

    def blocks(self, q, dt):
        k = len(q)
        q2 = np.asarray(q, dtype=float) ** 2
        F = np.eye(2 * k)
        F[:k, k:] = dt * np.eye(k)
        Q = np.zeros((2 * k, 2 * k))
        Q[:k, :k] = np.diag(q2 * dt ** 3 / 3.0)
        Q[:k, k:] = Q[k:, :k] = np.diag(q2 * dt ** 2 / 2.0)
        Q[k:, k:] = np.diag(q2 * dt)
        return F, Q

    def check(self, uncertainty, path):
        if "radius" in uncertainty.coords:
            return [Issue(f"{path}.model", "a radius does not move: use 'constant' or 'random_walk'")]
        return []


__all__ = ["ConstantVelocity"]
