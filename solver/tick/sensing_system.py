"""Sensing and estimation of one compiled task, built once: the scene tree,
the truth, the sensors, the estimators, and the record they fill.

:func:`build_sensing` returns None for a task without truth, sensors,
uncertainties, estimators or ``measured_by``: such a task keeps the
pipeline it always had (:mod:`taskspec.solver.tick.pipeline`).
"""

from __future__ import annotations

import math

import numpy as np

from ..compile.task import CompiledTask
from ..sensing.contact import Contacts
from ..compile.poses import euler_zyx
from ..estimation.estimator import Estimator
from ..sensing.truth import Truth
from ..sensing.base import SensorModel
from ..sensing.force import ForceSensorModel
from ..sensing.layout import SensingRecord, sensing_layout
from ..sensing.scene import Displaced, SceneGeometry
from ..sensing.view import View
from ..spec.registry import SENSORS
from ..spec.sensing import POSE_COORDS



class TruePlans:
    """Every constraint's coordinates in another world (the real one): z only.

    Per feature pair d = R1^T (p2 - p1), R = R1^T R2 and the chart's values;
    the pose chart (most rows) is written out: positions from d, angles from
    the ZYX Euler angles of R (:func:`~taskspec.solver.compile.poses.euler_zyx`)."""

    def __init__(self, task: CompiledTask):
        groups: dict = {}
        for c in task.constraints:
            chart, coords, rows = groups.setdefault((c.f1, c.f2, c.chart.name), (c.chart, [], []))
            coords.extend(int(s) for s in c.sel)
            rows.extend(range(c.rows.start, c.rows.stop))
        self.groups = []
        for (f1, f2, name), (chart, coords, rows) in groups.items():
            pos = [(r, k) for k, r in zip(coords, rows) if k < 3]
            ang = [(r, k - 3) for k, r in zip(coords, rows) if k >= 3]
            self.groups.append((f1, f2, chart if name != "pose" else None, np.array(coords), np.array(rows),
                                np.array([r for r, _ in pos], dtype=int), np.array([k for _, k in pos], dtype=int),
                                [(int(r), k) for r, k in ang]))

    def evaluate(self, R, p, z: np.ndarray) -> None:
        for f1, f2, chart, coords, rows, pos_rows, pos, ang in self.groups:
            R1t = R[f1].T
            d = R1t @ (p[f2] - p[f1])
            if chart is None:  # the pose chart
                if len(pos):
                    z[pos_rows] = d[pos]
                if ang:
                    a = euler_zyx(R1t @ R[f2])
                    for r, k in ang:
                        z[r] = a[k]
            else:
                z[rows] = chart.values(d, R1t @ R[f2])[coords]


class SensingSystem:
    """Everything a tick senses with, built once per compiled task: the
    contacts (F_true), the sensors (the task's ``sensors``, and the implicit
    force sensor of a task with force rows but none in ``sensors``), and for
    a task with sensing (truth, sensors, uncertainties, estimators,
    ``measured_by``) the scene, the truth, the estimators and the record that
    the log and viewers read. Its state (held readings, the last force
    reading, the sensors' queues and filters, the estimators) is reset by
    :meth:`reset`."""

    def __init__(self, task: CompiledTask):
        spec = task.spec
        self.task = task
        self.contacts = Contacts(task)
        self.layout = sensing_layout(spec)
        """the log's sensing keys; None: the task file has no sensing (nothing of it is logged)"""
        self.record = SensingRecord(self.layout, task.n_rows) if self.layout is not None else None
        self.scene = SceneGeometry(task) if self.layout is not None else None
        self.truth = Truth(task, self.scene) if self.scene is not None else None
        self.sensors: list[SensorModel] = [SENSORS.lookup(s.kind)(s, i, task) for i, s in enumerate(spec.sensors)]
        self.by_name = {s.name: s for s in self.sensors}
        self.logged_sensors = list(zip(self.sensors, self.layout.sensors)) if self.layout is not None else []
        self.force_sensor = next((s for s in self.sensors if s.spec.measures_force), None)
        if task.n_force and self.force_sensor is None:
            self.force_sensor = ForceSensorModel.implicit(task, len(self.sensors))
            self.sensors.append(self.force_sensor)
        self.model_shapes = [so.shape for so in self.scene.objects] if self.scene is not None else []
        self.estimators = [Estimator(e, i, task, self.scene, self.truth, [self.by_name[n] for n in e.sensors])
                           for i, e in enumerate(spec.estimators)]
        # the world-fixed features the estimators move (their model pose is the compiled one)
        self.estimated_features = sorted({f for e in self.estimators for f in e.features})
        moved = self.truth is not None and not self.truth.empty
        # the real world's coordinates, when it differs from what the controller sees
        self.true_plans = TruePlans(task) if (moved or self.estimated_features) else None
        self.world_needed = moved or bool(self.estimated_features) or any(s.needs_world for s in self.sensors)
        """the real world is built each tick (a truth, an estimate, or a sensor that looks at the scene);
        else it is the model's, and F_true comes straight from the controller's z"""
        self.z_real = self.record.z_true if (self.record is not None and self.record.z_true is not None) \
            else np.zeros(task.n_rows)
        estimated = {u.name for e in self.estimators for u in e.uncertainties}
        self.unestimated = [(item, self.scene.index[u.object], list(u.coords))
                            for item, u in zip(self.layout.uncertainties, spec.uncertainties) if u.name not in estimated] \
            if self.layout is not None else []
        self.model_R = [f.R_off for f in task.features]
        self.model_p = [f.p_off for f in task.features]
        # measured_by: rows whose z_m is a sensor's reading
        self.measured: list[tuple[int, SensorModel, int]] = []
        for c in task.constraints:
            cs = next(x for x in spec.constraints if x.name == c.name)
            if cs.measured_by is None or c.force_slice is not None:
                continue
            s = self.by_name[cs.measured_by]
            for r, coord in zip(range(c.rows.start, c.rows.stop), c.coords):
                self.measured.append((r, s, s.spec.reading_of(coord)))
        self.measured_rows = np.array([r for r, _, _ in self.measured], dtype=int)
        self._zero_F = np.zeros(task.n_force)
        if self.record is not None:
            self._fill_priors()
        self.reset_readings()

    def reset_readings(self) -> None:
        """The sensors back at t = 0: no sample yet, no force reading."""
        for s in self.sensors:
            s.reset()
        self.held: dict[int, np.ndarray] = {}
        """sensor index -> its latest delivered sample (held until the next one)"""
        self.F_m: np.ndarray | None = None
        """the force reading the force law sees (None before the first tick)"""
        self.readings = np.full(len(self.measured), math.nan)
        self.view = None
        """the real world of this tick (None where it is the model's)"""

    def assemble_z_m(self, ctx) -> None:
        """z_m: the model's z with the measured_by rows' held readings (NaN: none)."""
        zm = ctx.kin.z.copy()
        zm[self.measured_rows] = self.readings
        ctx.z_m = zm

    # ------------------------------------------------------------------ record

    def _fill_priors(self) -> None:
        """Uncertainties no estimator estimates stay at their prior (and their truth)."""
        rec, lay = self.record, self.layout
        spec = self.task.spec
        estimated = {u.name for e in self.estimators for u in e.uncertainties}
        for item, u in zip(lay.uncertainties, spec.uncertainties):
            if u.name in estimated:
                continue
            rec.chi[item.slice] = u.mean
            rec.chi_sigma[item.slice] = u.sigma
            if item.rate_slice is not None:
                rec.rate[item.rate_slice] = u.rate_mean
                rec.rate_sigma[item.rate_slice] = u.rate_sigma

    def truth_coordinates(self, j: int, coords: list[str], t: float) -> np.ndarray:
        """The true value of uncertainty coordinates of object j at t."""
        chi = self.truth.chi(j, t)
        out = np.zeros(len(coords))
        for i, c in enumerate(coords):
            if c == "radius":
                out[i] = (getattr(self.truth.shapes[j], "radius", 0.0) or 0.0) \
                    - (getattr(self.scene.objects[j].shape, "radius", 0.0) or 0.0)
            else:
                out[i] = chi[POSE_COORDS.index(c)]
        return out

    def adopt(self, old: SensingSystem) -> bool:
        """Keep what ``old`` (the system before a GUI edit of the same task) had
        sensed: every sensor with the same name, kind and size keeps its held
        sample and its filter (the force reading F_m with it), every estimator
        with the same name, uncertainties and state size its estimate.
        True if an estimator did (its features must then be placed again)."""
        old_sensors = {(s.name, s.kind, s.dim): s for s in old.sensors}
        for s in self.sensors:
            o = old_sensors.get((s.name, s.kind, s.dim))
            if o is not None:
                s.adopt(o)
                if o.index in old.held:
                    self.held[s.index] = old.held[o.index]
        if self.force_sensor is not None and old.F_m is not None and len(old.F_m) == len(self._zero_F):
            self.F_m = old.F_m
        return self._adopt_estimates(old)

    def _adopt_estimates(self, old: SensingSystem) -> bool:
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

    # ------------------------------------------------------------------ worlds

    def real_view(self, kin, t: float) -> View:
        """The real world at t: robot poses from the tick's kinematics, the
        estimated features back at their model pose, truth displacements on top."""
        R, p = list(kin.R), list(kin.p)
        mR, mp = self.model_R, self.model_p
        for f in self.estimated_features:
            R[f], p[f] = mR[f], mp[f]
        disp = None
        if not self.truth.empty:
            disp = self.truth.world(t, kin.data)
            for f, (Rf, pf) in disp.features.items():
                R[f], p[f] = Rf, pf
        return View(self.scene, R, p, disp, self.truth.shapes, kin.data)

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


def _merged(estimators):
    """One Displaced with every estimator's objects (for drawing and rays)."""
    out = Displaced({}, {}, {}, {})
    for e in estimators:
        d = e.geometry(e.x).disp
        out.objects.update(d.objects)
        out.features.update(d.features)
        out.A.update(d.A)
        out.B.update(d.B)
    return out


def build_sensing(task: CompiledTask) -> SensingSystem | None:
    """The task's sensing system, or None when it senses nothing (no force rows, no sensing)."""
    return SensingSystem(task) if (task.n_force or sensing_layout(task.spec) is not None) else None


__all__ = ["SensingSystem", "TruePlans", "build_sensing"]
