"""The simulated real world of a task: where the objects really are
(:mod:`taskspec.solver.sensing.truth`), what the real surfaces push back
(:mod:`taskspec.solver.sensing.contact`), and the simulated sensors that
sample it at their rates, with their noise and delays.

At every tick, given the robot's feature poses at the plant's state,
:meth:`RealWorld.observe` builds the real world (the model's, when nothing
differs from it: no truth, no estimate, no sensor that looks at the scene),
the contact forces F_true = k_real max(0, sign (z_real - offset)) (plus a
damping c_real sign J_Z qdot while in contact, where a contact has one), and the
samples the sensors deliver. It also writes what only a simulation knows
into the tick's sensing record: every sensor's noise-free reading
(``y_true``), the real beams, every constraint's real coordinates
(``z_true``), the true value of every uncertainty and the NEES of every
estimate (:meth:`RealWorld.record_truth`).
"""

from __future__ import annotations

import math

import numpy as np

from ..compile.poses import euler_zyx
from ..compile.task import CompiledTask
from ..sensing.base import SensorModel
from ..sensing.contact import Contacts
from ..sensing.force import ForceSensorModel
from ..sensing.layout import sensing_layout
from ..sensing.scene import SceneGeometry
from ..sensing.truth import Truth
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


def estimated_features(task: CompiledTask, scene: SceneGeometry) -> list[int]:
    """The world-fixed features an estimator places at model (+) estimate: those of the uncertain objects
    (and what hangs on them) that some estimator estimates."""
    spec = task.spec
    names = {u.name: u.object for u in spec.uncertainties}
    objects = {scene.index[names[n]] for e in spec.estimators for n in e.uncertainties if n in names}
    return scene.below(objects)[1] if objects else []


class RealWorld:
    """The task's simulated world and sensors (see the module docstring)."""

    def __init__(self, task: CompiledTask):
        spec = task.spec
        self.task = task
        self.contacts = Contacts(task)
        self.layout = sensing_layout(spec)
        self.scene = SceneGeometry(task) if self.layout is not None else None
        self.truth = Truth(task, self.scene) if self.scene is not None else None
        self.sensors: list[SensorModel] = [SENSORS.lookup(s.kind)(s, i, task) for i, s in enumerate(spec.sensors)]
        force = next((s for s in self.sensors if s.spec.measures_force), None)
        if task.n_force and force is None:
            self.sensors.append(ForceSensorModel.implicit(task, len(self.sensors)))
        self.moved = estimated_features(task, self.scene) if self.scene is not None else []
        """features the controller's kinematics may hold at model (+) estimate: back at their model pose here"""
        moving = self.truth is not None and not self.truth.empty
        self.true_plans = TruePlans(task) if (moving or self.moved) else None
        self.needed = moving or bool(self.moved) or any(s.needs_world for s in self.sensors)
        """the real world is built each tick (a truth, an estimate, or a sensor that looks at the scene);
        else it is the model's, and F_true comes straight from the kinematics' z"""
        self.model_R = [f.R_off for f in task.features]
        self.model_p = [f.p_off for f in task.features]
        self.z_real = np.zeros(task.n_rows)
        self.view: View | None = None
        self.F_true = np.zeros(task.n_force)
        self._forces = not self.contacts.empty
        self._static: dict[int, np.ndarray] = {}
        """estimator index -> its true state, when the truth does not move"""
        self.idle = not self._forces and not self.sensors and not self.needed
        """nothing to observe: no contact, no sensor, no world of its own (a task of geometry alone)"""

    def reset(self) -> None:
        """The sensors back at t = 0: no pending sample, no filter state."""
        for s in self.sensors:
            s.reset()
        self.view = None

    def adopt(self, old: RealWorld) -> None:
        """Keep the sensors' filters of the world before an edit of the same task (same name, kind, size)."""
        old_sensors = {(s.name, s.kind, s.dim): s for s in old.sensors}
        for s in self.sensors:
            o = old_sensors.get((s.name, s.kind, s.dim))
            if o is not None:
                s.adopt(o)

    # ------------------------------------------------------------------ a tick

    def real_view(self, kin, t: float) -> View:
        """The real world at t: robot poses from ``kin``, the estimated features back at their model
        pose, truth displacements on top."""
        R, p = list(kin.R), list(kin.p)
        mR, mp = self.model_R, self.model_p
        for f in self.moved:
            R[f], p[f] = mR[f], mp[f]
        disp = None
        if not self.truth.empty:
            disp = self.truth.world(t, kin.data)
            for f, (Rf, pf) in disp.features.items():
                R[f], p[f] = Rf, pf
        return View(self.scene, R, p, disp, self.truth.shapes, kin.data)

    def observe(self, kin, ctx) -> dict[int, tuple[int, np.ndarray]]:
        """The real world at ctx.t with the robot where ``kin`` says (its update at the plant's state):
        ``ctx.F_true`` and ``self.F_true`` the contact forces [N], the samples delivered this tick
        ``{sensor index: (tick taken, value)}``."""
        if not self.needed:  # the real world is the model's: F_true from the kinematics' own z
            self.view = None
            if self._forces:
                ctx.F_true = self.F_true = self.contacts.force(kin.z, kin.R, kin.p, self._zdot(kin, ctx))
        else:
            self.view = view = self.real_view(kin, ctx.t)
            ctx.real = view
            z = kin.z
            if self.true_plans is not None:  # the real world differs from the model's (truth, or estimates)
                z = self.z_real
                self.true_plans.evaluate(view.R, view.p, z)
            if self._forces:
                ctx.F_true = self.F_true = self.contacts.force(z, view.R, view.p, self._zdot(kin, ctx))
        samples = {}
        view = self.view
        for s in self.sensors:
            got = s.tick(ctx.n, view, ctx)
            if got is not None:
                samples[s.index] = got
        return samples

    def _zdot(self, kin, ctx) -> np.ndarray | None:
        """J_Z qdot [m/s, rad/s] at the plant's state, for damped contacts only (else None: not computed)."""
        if not self.contacts.damped or ctx.qdot is None:
            return None
        return kin.J @ ctx.qdot

    # ------------------------------------------------------------------ what only a simulation knows

    def record_truth(self, record, layout, ctx, estimators) -> None:
        """Into the tick's sensing ``record``: every logged sensor's noise-free reading and beam, every
        constraint's real coordinates, and :meth:`record_estimates`."""
        view = self.view
        for s, item in zip(self.sensors, layout.sensors):  # the implicit force sensor is never logged
            s.record_truth(view, ctx, record, item.slice)
        if record.z_true is not None and self.true_plans is not None:
            record.z_true[:] = self.z_real
        self.record_estimates(record, ctx.t, estimators)

    def record_estimates(self, record, t: float, estimators) -> None:
        """The true value of every uncertainty at t, and each estimate's NEES (after an update; NaN on ticks
        without one). ``estimators``: (estimator, its record indices) of the controller's estimators."""
        for e, (ci, si, ri, sr) in estimators:
            xt = self._static.get(e.index) if not self.truth.moving else None
            if xt is None:
                xt = self._static[e.index] = self.estimate_truth(e, t)
            record.chi_truth[ci] = xt[si]
            if ri is not None:
                record.rate_truth[ri] = xt[sr]
            record.nees[e.index] = e.nees(xt) if (e.enabled and (e.rows or t == 0.0)) else math.nan
        if self.truth.moving or t == 0.0:  # a truth that does not move: written once
            estimated = {u.name for e, _ in estimators for u in e.uncertainties}
            for item, u in zip(self.layout.uncertainties, self.task.spec.uncertainties):
                if u.name not in estimated:
                    record.chi_truth[item.slice] = self.truth_coordinates(self.scene.index[u.object], u.coords, t)

    def estimate_truth(self, estimator, t: float) -> np.ndarray:
        """The state ``estimator`` would have if it knew this world at t."""
        chi, rate, radius = {}, {}, {}
        for u in estimator.uncertainties:
            j = u.object
            chi[j] = self.truth.chi(j, t)
            if u.cv:
                rate[j] = self.truth.rate(j, t)
            real = self.truth.shapes[j]
            radius[j] = (getattr(real, "radius", u.model_radius) or 0.0) - (u.model_radius or 0.0)
        return estimator.true_state(chi, rate, radius)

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


__all__ = ["RealWorld", "TruePlans", "estimated_features"]
