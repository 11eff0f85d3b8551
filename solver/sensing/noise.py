"""Seeded sensor noise: the noise of tick n is a pure function of (seed, sensor name, n).

Blocks of BLOCK ticks are drawn at once from
``numpy.random.default_rng([seed, crc32(name), n // BLOCK])`` (standard
normal, one row per tick, one column per reading) and scaled by sigma, so a
run restarted at any tick, headless or in the GUI, sees the same noise, and
two sensors with the same seed do not share it.
"""

from __future__ import annotations

import zlib

import numpy as np

BLOCK = 4096


class SeededNoise:
    def __init__(self, seed: int, name: str, sigma: np.ndarray):
        self.seed = int(seed) & 0xFFFFFFFFFFFFFFFF  # default_rng takes non-negative integers
        self.key = zlib.crc32(name.encode("utf-8"))
        self.sigma = np.asarray(sigma, dtype=float)
        self._block = -1
        self._noise: np.ndarray | None = None

    def at(self, n: int) -> np.ndarray:
        """[sensor units] the noise of tick n (one value per reading)."""
        b = n // BLOCK
        if b != self._block:
            rng = np.random.default_rng([self.seed, self.key, b])
            self._noise = rng.standard_normal((BLOCK, len(self.sigma))) * self.sigma
            self._block = b
        return self._noise[n % BLOCK]



class FormatOneNoise:
    """The noise stream of ``simulation.force_sensor`` (the implicit force
    sensor of a task without ``sensors``), kept as it always was so every
    format-1 log stays the same: blocks from
    ``default_rng([seed, n // BLOCK])`` (no sensor name in the key), and no
    noise at all (the scalar 0.0) when its standard deviation is 0."""

    def __init__(self, seed: int, sigma: float, n: int):
        self.seed, self.sigma, self.n = seed, float(sigma), n
        self._block = -1
        self._noise: np.ndarray | None = None

    def at(self, n: int) -> np.ndarray | float:
        if self.sigma == 0.0 or self.n == 0:
            return 0.0
        b = n // BLOCK
        if b != self._block:
            rng = np.random.default_rng([self.seed, b])
            self._noise = rng.standard_normal((BLOCK, self.n)) * self.sigma
            self._block = b
        return self._noise[n % BLOCK]


__all__ = ["BLOCK", "FormatOneNoise", "SeededNoise"]
