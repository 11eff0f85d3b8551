"""What the controller knows of sensing, built once per compiled task.

- the sensors' measurement models: what each reading is (its size, which
  readings are angles), how the estimated world predicts it and its
  Jacobian (the task's ``sensors``, and the implicit force sensor of a task
  with force rows but none in ``sensors``);
- the latest reading of each, held between samples: the force sensor's is
  the force law's F_m, the ``measured_by`` sensors' give z_m;
- the estimators, and the world they believe in (model (+) estimate);
- the record the log and viewers read (readings, estimates, sigmas,
  estimator status).

Nothing of the truth: where the readings come from (the simulated world, a
physics engine, a robot) is the plant's, and a simulation writes what it
knows of the real world (``y_true``, rays, ``z_true``, the estimates' truth
and NEES) into the same record (:mod:`taskspec.solver.plants`).

Readings arrive as ``{sensor name: Reading}`` (:meth:`ControllerSensing.accept`:
checked, then delivered) or, from a plant in the same process, as
``{sensor index: (tick, value)}`` (:meth:`ControllerSensing.deliver`). A
delayed sample is predicted with the robot poses of the tick it was taken at,
which the controller keeps (:class:`PoseHistory`).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..compile.task import CompiledTask
from ..estimation.estimator import Estimator
from ..sensing.base import Sample, SensorModel
from ..sensing.force import ForceSensorModel
from ..sensing.layout import SensingRecord, sensing_layout
from ..sensing.scene import Displaced, SceneGeometry
from ..sensing.view import View
from ..spec.registry import SENSORS
from ..sensing.readings import Reading, ReadingError, Wrench


class PoseHistory:
    """The robot-carried feature poses of the last ``depth`` ticks, for the samples delivered late."""

    def __init__(self, features: list[int], depth: int):
        self.features, self.depth = features, depth
        self._ticks: deque[tuple[int, dict]] = deque()

    def clear(self) -> None:
        self._ticks.clear()

    def keep(self, n: int, kin) -> None:
        """Remember tick n's poses (after the kinematics at its state)."""
        ticks = self._ticks
        ticks.append((n, {f: (kin.R[f].copy(), kin.p[f].copy()) for f in self.features}))
        while ticks and ticks[0][0] < n - self.depth:
            ticks.popleft()

    def at(self, n: int) -> dict | None:
        for m, poses in self._ticks:
            if m == n:
                return poses
        return None


class ControllerSensing:
    """The controller's side of sensing for one compiled task (see the module docstring)."""

    def __init__(self, task: CompiledTask):
        spec = task.spec
        self.task = task
        self.layout = sensing_layout(spec)
        """the log's sensing keys; None: the task file has no sensing (nothing of it is logged)"""
        self.record = SensingRecord(self.layout, task.n_rows) if self.layout is not None else None
        self.scene = SceneGeometry(task) if self.layout is not None else None
        self.sensors: list[SensorModel] = [SENSORS.lookup(s.kind)(s, i, task) for i, s in enumerate(spec.sensors)]
        self.by_name = {s.name: s for s in self.sensors}
        self.force_sensor = next((s for s in self.sensors if s.spec.measures_force), None)
        if task.n_force and self.force_sensor is None:
            self.force_sensor = ForceSensorModel.implicit(task, len(self.sensors))
            self.sensors.append(self.force_sensor)
            self.by_name[self.force_sensor.name] = self.force_sensor
        self.model_shapes = [so.shape for so in self.scene.objects] if self.scene is not None else []
        self.estimators = [Estimator(e, i, task, self.scene, [self.by_name[n] for n in e.sensors])
                           for i, e in enumerate(spec.estimators)]
        self.estimated_features = sorted({f for e in self.estimators for f in e.features})
        """the world-fixed features the estimators move (model (+) estimate)"""
        self.measured: list[tuple[int, SensorModel, int]] = []
        """measured_by: (row, sensor, reading) of every row whose z_m is a sensor's reading"""
        for c in task.constraints:
            cs = next(x for x in spec.constraints if x.name == c.name)
            if cs.measured_by is None or c.force_slice is not None:
                continue
            s = self.by_name[cs.measured_by]
            for r, coord in zip(range(c.rows.start, c.rows.stop), c.coords):
                self.measured.append((r, s, s.spec.reading_of(coord)))
        self.measured_rows = np.array([r for r, _, _ in self.measured], dtype=int)
        delayed = [s for s in self.sensors if s.delay]
        self.history = PoseHistory(sorted({f for s in delayed for f in s.robot_features}),
                                   max((s.delay for s in delayed), default=0)) if delayed else None
        self._zero_F = np.zeros(task.n_force)
        if self.record is not None:
            self._fill_priors()
        self.reset_readings()

    # ------------------------------------------------------------------ state

    def reset_readings(self) -> None:
        """Back to t = 0: no sample yet, no force reading."""
        self.held: dict[int, np.ndarray] = {}
        """sensor index -> its latest delivered sample (held until the next one)"""
        self.stamp: dict[int, int] = {}
        """sensor index -> the tick its held sample was taken at"""
        self.F_m: np.ndarray | None = None
        """the force reading the force law sees [N] per force row (None before the first tick)"""
        self.readings = np.full(len(self.measured), math.nan)
        if self.history is not None:
            self.history.clear()

    def _fill_priors(self) -> None:
        """Uncertainties no estimator estimates stay at their prior."""
        rec, lay = self.record, self.layout
        estimated = {u.name for e in self.estimators for u in e.uncertainties}
        for item, u in zip(lay.uncertainties, self.task.spec.uncertainties):
            if u.name in estimated:
                continue
            rec.chi[item.slice] = u.mean
            rec.chi_sigma[item.slice] = u.sigma
            if item.rate_slice is not None:
                rec.rate[item.rate_slice] = u.rate_mean
                rec.rate_sigma[item.rate_slice] = u.rate_sigma

    # ------------------------------------------------------------------ readings

    def accept(self, readings: dict, ctx) -> bool:
        """Check a loop's readings ``{sensor name: Reading or Wrench}`` of this tick and deliver them.
        ReadingError names an unknown sensor, a wrong shape or a stamp from the future. Returns False
        if a reading was unusable (a NaN the kind does not allow, older than the one held) or one that
        was due is missing: the tick is then flagged, and the sensor's last reading stays held."""
        dt = self.task.dt
        samples, ok = {}, True
        for name, reading in readings.items():
            s = self.by_name.get(name)
            if s is None:
                raise ReadingError(f"reading '{name}': no such sensor in the task "
                                   f"(sensors: {', '.join(self.by_name) or 'none'})")
            if not isinstance(reading, (Reading, Wrench)):
                raise ReadingError(f"reading '{name}': a Reading or a Wrench, not {type(reading).__name__}")
            if reading.t > ctx.t + 0.5 * dt:
                raise ReadingError(f"reading '{name}': taken at t = {reading.t:g} s, after the tick's t = {ctx.t:g} s")
            value = s.accept(reading, ctx.kin)
            n = int(round(reading.t / dt))
            if (value is None or (self.stamp.get(s.index, -1) > n)):
                ok = False  # unusable or older than what is held: keep the held one
                continue
            samples[s.index] = (n, value)
        for s in self.sensors:
            if s.index not in samples and s.due(ctx.n):
                ok = False
        self.deliver(samples, ctx)
        return ok

    def deliver(self, samples: dict[int, tuple[int, np.ndarray]], ctx) -> None:
        """This tick's samples ``{sensor index: (tick taken, value)}``: held, the force reading F_m, the
        measured rows' z_m, the record's ``y``, and ``ctx.samples`` for the estimators."""
        held, rec = self.held, self.record
        if self.history is not None:
            self.history.keep(ctx.n, ctx.kin)
        out = {}
        if rec is not None:
            rec.y[:] = math.nan
        for i, (n, y) in samples.items():
            s = self.sensors[i]
            snapshot = None
            if n != ctx.n and self.history is not None:  # a delayed sample: the robot poses of its own tick
                poses = self.history.at(n)
                snapshot = {f: poses[f] for f in s.robot_features} if poses is not None else None
            out[i] = Sample(n, y, snapshot)
            held[i], self.stamp[i] = y, n
            if s.logged:
                rec.y[self.layout.sensors[i].slice] = y
        ctx.samples = out
        fs = self.force_sensor
        if fs is not None:
            F = held.get(fs.index)
            self.F_m = ctx.F_m = F if F is not None else self._zero_F
        if self.measured:
            self.readings = np.array([held[s.index][k] if s.index in held else math.nan
                                      for _, s, k in self.measured])
            self.assemble_z_m(ctx)

    def assemble_z_m(self, ctx) -> None:
        """z_m: the model's z with the measured_by rows' held readings (NaN: none)."""
        zm = ctx.kin.z.copy()
        zm[self.measured_rows] = self.readings
        ctx.z_m = zm

    # ------------------------------------------------------------------ edits

    def adopt(self, old: ControllerSensing) -> bool:
        """Keep what ``old`` (the sensing before a GUI edit of the same task) had: every sensor with the
        same name, kind and size keeps its held sample (the force reading F_m with it), every estimator
        with the same name, uncertainties and state size its estimate. True if an estimator did (its
        features must then be placed again)."""
        old_sensors = {(s.name, s.kind, s.dim): s for s in old.sensors}
        for s in self.sensors:
            o = old_sensors.get((s.name, s.kind, s.dim))
            if o is not None and o.index in old.held:
                self.held[s.index], self.stamp[s.index] = old.held[o.index], old.stamp[o.index]
        if self.force_sensor is not None and old.F_m is not None and len(old.F_m) == len(self._zero_F):
            self.F_m = old.F_m
        return self._adopt_estimates(old)

    def _adopt_estimates(self, old: ControllerSensing) -> bool:
        if not self.estimators:
            return False
        spec_old = {u.name: u for u in old.task.spec.uncertainties}
        by_name = {e.name: e for e in old.estimators}
        kept = False
        for e in self.estimators:
            o = by_name.get(e.name)
            if o is None or o.n_state != e.n_state or not e.enabled or not o.enabled:
                continue
            if any(spec_old.get(u.name) != u.spec for u in e.uncertainties) or \
                    [u.name for u in o.uncertainties] != [u.name for u in e.uncertainties]:
                continue
            e.filter.x, e.filter.P, e.filter.frozen = o.filter.x.copy(), o.filter.P.copy(), o.filter.frozen
            e.filter.version += 1
            e.status = o.status
            kept = True
        return kept

    # ------------------------------------------------------------------ the believed world

    def estimated_view(self, kin) -> View:
        """The world the controller believes in (every estimator's objects at model (+) estimate)."""
        return View(self.scene, list(kin.R), list(kin.p), _merged(self.estimators), self._estimated_shapes(),
                    kin.data)

    def _estimated_shapes(self) -> list:
        shapes = list(self.model_shapes)
        for e in self.estimators:
            extra = e.geometry(e.x).shapes
            if extra:
                for j, s in extra.items():
                    shapes[j] = s
        return shapes


def _merged(estimators) -> Displaced:
    """One Displaced with every estimator's objects (for drawing and rays)."""
    out = Displaced({}, {}, {}, {})
    for e in estimators:
        d = e.geometry(e.x).disp
        out.objects.update(d.objects)
        out.features.update(d.features)
        out.A.update(d.A)
        out.B.update(d.B)
    return out


def build_sensing(task: CompiledTask) -> ControllerSensing | None:
    """The controller's sensing of a task, or None when it senses nothing (no force rows, no sensing)."""
    return ControllerSensing(task) if (task.n_force or sensing_layout(task.spec) is not None) else None


__all__ = ["ControllerSensing", "PoseHistory", "build_sensing"]
