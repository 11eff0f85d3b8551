"""What every simulated sensor shares: rate, delay, seeded noise, and the
two functions an estimator needs.

A sensor with ``rate`` f [Hz] samples every P = (1/dt) / f ticks (at the
ticks n with n mod P = 0); a sample taken at tick n is delivered at tick
n + ``delay``. A simulated sample is ``y = read(real world) + noise(n)``
with the noise of :mod:`.noise`; NaN entries mean "no reading" (a range
sensor that saw nothing). The same class serves both sides of the loop: a
plant's instance samples its world (:meth:`SensorModel.tick`), the
controller's checks what a loop hands it (:meth:`SensorModel.accept`) and
predicts it in the estimated world (:meth:`SensorModel.predict`); a delayed
sample is predicted with the robot poses of the tick it was taken at.

A sensor kind is one file: its task-file model (a subclass of
:class:`~taskspec.solver.spec.sensing.SensorSpec` with ``kind:
Literal["<kind>"]``) and its runtime model, a subclass of
:class:`SensorModel` with ``kind``, ``spec`` (that model), ``dim``,
``features`` (the features the reading depends on), ``read(world, ctx)``
(the noise-free reading of a :class:`~.view.View`) and ``predict(view)`` ->
(h, H): the reading the estimated world predicts and its Jacobian w.r.t. the
view's chi columns (dim x n_chi), from the same kinematics as J_Z; then
:func:`register_sensor`. ``sensors[]`` of a task file accepts the kind from
then on, the log has its readings, the estimators fuse it, and the
finite-difference test checks its Jacobian (``example``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..compile.task import CompiledTask
from ..spec.registry import SENSORS, check_tagged_model
from ..spec.sensing import SensorSpec
from .noise import SeededNoise
from .readings import ReadingError, Wrench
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
    """The runtime model of one sensor of a task (a subclass per kind): it samples the real world at its
    rate with its noise and delay (:meth:`tick`), and predicts its reading and Jacobian in an estimated
    world (:meth:`predict`)."""

    kind: ClassVar[str]
    spec: ClassVar[type[SensorSpec]]
    """its task-file model"""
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
        self._pending: deque[tuple[int, np.ndarray]] = deque()

    @property
    def robot_features(self) -> list[int]:
        return [f for f in self.features if self.task.features[f].frame_id is not None]

    def reset(self) -> None:
        """Back to t = 0: no pending sample (a subclass with state of its own resets it too)."""
        self._pending.clear()

    def adopt(self, old: SensorModel) -> None:
        """Take over the state of the same sensor before an edit of the task (its filter; a
        subclass with state of its own adds it). Pending samples are not carried over."""

    def read(self, world: View, ctx) -> np.ndarray:
        """The noise-free reading of ``world`` at this tick (dim values; NaN: no reading)."""
        raise NotImplementedError

    def predict(self, view: View) -> tuple[np.ndarray, np.ndarray]:
        """(h, H): the reading ``view`` (an estimated world) predicts, and its Jacobian w.r.t. the view's
        chi columns (dim x n_chi), from the twist closure of the uncertainty coordinates."""
        raise NotImplementedError

    no_return: ClassVar[bool] = False
    """NaN readings mean "nothing seen" (a range sensor's no return), not a broken sample"""

    def due(self, n: int) -> bool:
        """A sample is to be delivered at tick n (one taken at tick n - delay, a multiple of the period)."""
        return n >= self.delay and (n - self.delay) % self.period == 0

    def accept(self, reading, kin) -> np.ndarray | None:
        """The values of a loop's ``reading`` (:class:`~.readings.Reading`) as this sensor's ``dim`` readings;
        None if unusable (a NaN the kind does not allow, an infinity). ReadingError for a wrong shape or type."""
        if isinstance(reading, Wrench):
            raise ReadingError(f"reading '{self.name}': a {self.kind} sensor reads {self.dim} value(s), not a wrench")
        y = np.array(reading.value, dtype=float).reshape(-1)
        if y.shape != (self.dim,):
            raise ReadingError(f"reading '{self.name}': {self.dim} value(s) expected "
                               f"({', '.join(self.spec.readings(self.task.spec)) if self.task else ''}), got {y.size}")
        finite = np.isfinite(y)
        if not finite.all() and (not self.no_return or np.isinf(y).any()):
            return None
        return y

    def record_truth(self, world: View, ctx, record, rows: slice) -> None:
        """Log the noise-free reading of the real world at this tick (``S/<name>/y_true``) into
        ``record.y_true[rows]`` (a kind with more to show, a beam, adds it to the record)."""
        record.y_true[rows] = self.read(world, ctx)

    def gate(self, estimator) -> float | None:
        """Readings at or below this are not used by ``estimator`` (its spec), None: every reading is."""
        return None

    @classmethod
    def example(cls, name: str) -> dict:
        """A sensor of this kind, as a task file writes it, in the scene of the measurement-Jacobian
        finite-difference test (``tests/test_sensors.py``): features ``beam`` (on the robot's tool,
        +z towards the scene), ``lens`` (a camera on the tool) and ``marker`` (on the uncertain
        object), force rows on the tool's ``tip``. The test checks every registered kind with it."""
        raise NotImplementedError(f"sensor kind '{cls.kind}' gives no example (SensorModel.example)")

    def raw(self, n: int, world: View, ctx, clean: np.ndarray | None = None) -> np.ndarray:
        """The noisy reading of tick n: ``clean`` (the noise-free reading a plant measured itself, e.g. by
        MuJoCo's ray casting) or :meth:`read` of ``world``, plus the seeded noise (subclasses may filter it)."""
        return (self.read(world, ctx) if clean is None else clean) + self.noise.at(n)

    def tick(self, n: int, world: View, ctx, clean: np.ndarray | None = None) -> tuple[int, np.ndarray] | None:
        """The simulated sensor at tick n: sample ``world`` (or take the plant's ``clean`` reading) if n is a sample
        tick; return the sample delivered at n, if any, as (the tick it was taken at, its noisy value)."""
        if n % self.period == 0:
            y = self.raw(n, world, ctx) if clean is None else self.raw(n, world, ctx, clean)
            if self.delay == 0:
                return n, y
            self._pending.append((n, y))
        if self._pending and self._pending[0][0] + self.delay <= n:
            return self._pending.popleft()
        return None


def register_sensor(model: type[SensorModel]) -> type[SensorModel]:
    """Make a sensor kind available to task files (usable as a class decorator): ``model.kind`` is
    what ``sensors[].kind`` says, ``model.spec`` its task-file model. Registering a kind again
    replaces it."""
    check_tagged_model(model.__name__, getattr(model, "spec", None), SensorSpec, "kind", model.kind)
    SENSORS.add(model.kind, model)
    return model


__all__ = ["Sample", "SensorModel", "per_reading", "register_sensor"]
