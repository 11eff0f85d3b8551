"""The force sensor of ``simulation.force_sensor`` (format-1 tasks). The
sensor kinds of ``sensors[]`` (force, distance, pose) are in
:mod:`taskspec.solver.sensing`.

It adds seeded Gaussian noise and an optional first-order filter:

    F_m[n] = F_m[n-1] + dt / (tau + dt) * (F_true[n] + noise[n] - F_m[n-1])      [N]

The noise at tick n is a pure function of (seed, n): blocks of samples are
drawn from ``default_rng([seed, n // BLOCK])``, so a run restarted at any
tick, headless or in the GUI, sees the same noise.
"""

from __future__ import annotations

import numpy as np

from ..compile.task import CompiledTask

BLOCK = 4096


class ForceSensor:
    def __init__(self, task: CompiledTask):
        sensor = task.spec.simulation.force_sensor
        self.n_rows = task.n_force
        self.noise_std = sensor.noise_std
        self.seed = sensor.seed
        self.alpha = task.dt / (sensor.filter_time_constant + task.dt)
        self._block = -1
        self._noise = None

    def noise(self, n: int) -> np.ndarray | float:
        if self.noise_std == 0.0 or self.n_rows == 0:
            return 0.0
        b = n // BLOCK
        if b != self._block:
            rng = np.random.default_rng([self.seed, b])
            self._noise = rng.standard_normal((BLOCK, self.n_rows)) * self.noise_std
            self._block = b
        return self._noise[n % BLOCK]

    def measure(self, F_true: np.ndarray, n: int, previous: np.ndarray | None) -> np.ndarray:
        """[N] the reading at tick n, given the true force and the previous reading."""
        raw = F_true + self.noise(n)
        if previous is None or self.alpha >= 1.0:
            # raw is a new array (the sum): a copy of it would only cost time
            return raw if isinstance(raw, np.ndarray) and raw.dtype == float else np.asarray(raw, dtype=float).copy()
        return previous + self.alpha * (raw - previous)
