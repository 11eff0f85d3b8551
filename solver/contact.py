"""The simulated environment and force sensor of force constraints.

Compliant, unilateral contact along each force row (paper VI: the compliance
sits in the contact points):

    F_true = k_real * max(0, sign * (z - offset))       [N]

with ``k_real`` and ``offset`` (the real surface position along the
coordinate) from ``simulation.contacts``, so the real environment can differ
from the controller's model (robustness studies). The sensor adds seeded
Gaussian noise and an optional first-order filter:

    F_m[n] = F_m[n-1] + dt / (tau + dt) * (F_true[n] + noise[n] - F_m[n-1])

The noise at tick n is a pure function of (seed, n): blocks of samples are
drawn from ``default_rng([seed, n // BLOCK])``, so a run restarted at any
tick, headless or in the GUI, sees the same noise.
"""

from __future__ import annotations

import numpy as np

from .compile import CompiledTask

BLOCK = 4096


class ContactModel:
    def __init__(self, task: CompiledTask):
        self.task = task
        m = task.n_force
        self.k_real = np.zeros(m)
        self.sign = np.zeros(m)
        self.offset = np.zeros(m)
        self.rows = np.zeros(m, dtype=int)
        for c in task.constraints:
            if c.force_slice is None:
                continue
            s = c.force_slice
            self.k_real[s] = c.k_real
            self.sign[s] = np.sign(c.stiffness)
            self.offset[s] = c.offset
            self.rows[s] = np.arange(c.rows.start, c.rows.stop)
        sensor = task.spec.simulation.force_sensor
        self.noise_std = sensor.noise_std
        self.seed = sensor.seed
        self.alpha = task.dt / (sensor.filter_time_constant + task.dt)
        self._block = -1
        self._noise = None

    def true_force(self, z: np.ndarray) -> np.ndarray:
        pen = self.sign * (z[self.rows] - self.offset)
        return self.k_real * np.maximum(pen, 0.0)

    def noise(self, n: int) -> np.ndarray:
        if self.noise_std == 0.0 or len(self.rows) == 0:
            return 0.0
        b = n // BLOCK
        if b != self._block:
            rng = np.random.default_rng([self.seed, b])
            self._noise = rng.standard_normal((BLOCK, len(self.rows))) * self.noise_std
            self._block = b
        return self._noise[n % BLOCK]

    def measure(self, F_true: np.ndarray, n: int, previous: np.ndarray | None) -> np.ndarray:
        raw = F_true + self.noise(n)
        if previous is None or self.alpha >= 1.0:
            return np.asarray(raw, dtype=float).copy()
        return previous + self.alpha * (raw - previous)
