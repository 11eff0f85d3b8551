"""What every simulated sensor shares: rate, delay, seeded noise, and the
two functions an estimator needs.

A sensor with ``rate`` f [Hz] samples every P = (1/dt) / f ticks (at the
ticks n with n mod P = 0); a sample taken at tick n is delivered at tick
n + ``delay``. A sample is ``y = read(real world) + noise(n)`` with the
noise of :mod:`.noise`; NaN entries mean "no reading" (a range sensor that
saw nothing). With a delay, the sample keeps a snapshot of the robot-carried
feature poses of its tick, so an estimator can predict it as it was taken.

Subclasses give ``dim``, ``features`` (the features the reading depends on),
``read(world, ctx)`` (the noise-free reading of a :class:`~.view.View`) and
``predict(view)`` -> (h, H): the reading the estimated world predicts and
its Jacobian w.r.t. the view's chi columns (dim x n_chi), from the same
kinematics as J_Z.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..compile.task import CompiledTask
from .noise import SeededNoise
from .view import View


@dataclass(slots=True)
class Sample:
    n: int
    """the tick it was taken at"""
    y: np.ndarray
    """the noisy reading (NaN: none)"""
    snapshot: dict[int, tuple[np.ndarray, np.ndarray]] | None
    """robot-carried feature poses at tick n (delayed samples only)"""


def per_reading(v, dim: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return np.full(dim, float(a)) if a.ndim == 0 else a.copy()


class SensorModel:
    kind: ClassVar[str]
    needs_world: ClassVar[bool] = True
    """it reads the scene (a ray, a pose): the real world is built for it each tick"""
    dim: int
    features: list[int]
    logged: bool = True
    """its readings go into the log (``S/<name>/y``); the implicit force sensor's do not"""

    def __init__(self, spec, index: int, task: CompiledTask):
        self.spec = spec
        self.name = spec.name
        self.index = index
        self.task = task
        self.period = 1 if spec.rate is None else max(1, int(round(1.0 / (task.dt * spec.rate))))
        self.delay = int(spec.delay)
        self.sigma = per_reading(spec.sigma, self.dim)
        self.angular = np.zeros(self.dim, dtype=bool)
        """readings that are angles (innovations wrap)"""
        self.any_angular = False
        self.noise = SeededNoise(spec.seed, spec.name, self.sigma)
        self._pending: deque[Sample] = deque()

    @property
    def robot_features(self) -> list[int]:
        return [f for f in self.features if self.task.features[f].frame_id is not None]

    def reset(self) -> None:
        self._pending.clear()

    def adopt(self, old: SensorModel) -> None:
        """Take over the state of the same sensor before an edit of the task (its filter; a
        subclass with state of its own adds it). Pending samples are not carried over."""

    def read(self, world: View, ctx) -> np.ndarray:
        raise NotImplementedError

    def predict(self, view: View) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def raw(self, n: int, world: View, ctx) -> np.ndarray:
        """The noisy reading of tick n (subclasses may filter it)."""
        return self.read(world, ctx) + self.noise.at(n)

    def tick(self, n: int, world: View, ctx) -> Sample | None:
        """Sample if n is a sample tick; return the sample delivered at n, if any."""
        if n % self.period == 0:
            y = self.raw(n, world, ctx)
            if self.delay == 0:
                return Sample(n, y, None)
            kin = ctx.kin
            snap = {f: (kin.R[f].copy(), kin.p[f].copy()) for f in self.robot_features}
            self._pending.append(Sample(n, y, snap))
        if self._pending and self._pending[0].n + self.delay <= n:
            return self._pending.popleft()
        return None


__all__ = ["Sample", "SensorModel", "per_reading"]
