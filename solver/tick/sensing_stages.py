"""The environment, sensors and estimators stages of a task with sensing
(:mod:`taskspec.solver.tick.pipeline` runs them in this order, after sense):

- **environment**: the real world at t (:mod:`taskspec.solver.sensing.truth`):
  every constraint's real coordinates z_true (logged when some object has a
  truth) and the contact forces F_true = k_real max(0, sign (z_true - offset));
- **sensors**: every sensor samples the real world at its rate, with its
  noise and delay; the force sensor's held reading is F_m, the readings of
  ``measured_by`` sensors are z_m;
- **estimators**: every EKF predicts and fuses this tick's samples, the
  uncertain objects' features are placed at model (+) estimate (their z and
  J_Z rows re-evaluated), and constant-velocity uncertainties give the
  feedforward J_u chi_hat' (ctx.zdot_u, subtracted by the controller; in
  second order added to zdot).

Their state (pending samples, filters, held readings, the EKFs) is reset by
``reset()``: the tick stays a pure function of (compiled task, state, t).
"""

from __future__ import annotations

import math

import numpy as np

from .pipeline import Stage
from .sensing_system import SensingSystem


class RealWorldStage(Stage):
    name = "environment"

    def __init__(self, system: SensingSystem):
        self.system = system
        self.view = None

    def step(self, ctx):
        s = self.system
        kin = ctx.kin
        self.view = view = s.real_view(kin, ctx.t)
        ctx.real = view
        z = kin.z
        if s.true_plans is not None:  # the real world differs from the controller's (truth, or estimates)
            z = s.z_real
            s.true_plans.evaluate(view.R, view.p, z)
        if len(s.force_rows):
            pen = s.sign * (z[s.force_rows] - s.offset)
            ctx.F_true = s.k_real * np.maximum(pen, 0.0)
            if s.openings.items:  # holes in the real surfaces, at the real poses
                s.openings.apply(ctx.F_true, view.R, view.p)


class SensorSuiteStage(Stage):
    name = "sensors"

    def __init__(self, system: SensingSystem, environment: RealWorldStage):
        self.system = system
        self.environment = environment
        self.held: dict[int, np.ndarray] = {}
        self.last: np.ndarray | None = None
        """the force reading F_m the force law sees (held between samples)"""
        n = system.task.n_force
        self._zero_F = np.zeros(n)
        self.readings = np.full(len(system.measured), math.nan)

    def reset(self):
        for s in self.system.sensors:
            s.reset()
        self.held = {}
        self.last = None
        self.readings = np.full(len(self.system.measured), math.nan)

    def step(self, ctx):
        sysm = self.system
        rec = sysm.record
        lay = sysm.layout
        view = self.environment.view
        samples = {}
        rec.y[:] = math.nan
        for s, item in zip(sysm.sensors, lay.sensors):
            sample = s.tick(ctx.n, view, ctx)
            if s.kind == "force":
                rec.y_true[item.slice] = ctx.F_true
            elif s.kind == "distance":
                t, _, _, _, x = s.cast(view)
                hit = s.in_range(t)
                rec.y_true[item.slice] = t if hit else math.nan
                rec.rays[s.name] = (view.p[s.feature], x, hit)
            else:
                rec.y_true[item.slice] = s.read(view, ctx)
            if sample is not None:
                samples[s.index] = sample
                rec.y[item.slice] = sample.y
                self.held[s.index] = sample.y
        ctx.samples = samples
        fs = sysm.force_sensor
        if fs is not None:
            held = self.held.get(fs.index)
            self.last = held if held is not None else self._zero_F
            ctx.F_m = self.last
        elif sysm.legacy_force is not None:
            self.last = ctx.F_m = sysm.legacy_force.measure(ctx.F_true, ctx.n, self.last)
        if sysm.measured:
            self.readings = np.array([self.held[s.index][k] if s.index in self.held else math.nan
                                      for _, s, k in sysm.measured])
            self.assemble_z_m(ctx)

    def assemble_z_m(self, ctx) -> None:
        """z_m: the model's z with the measured_by rows' held readings (NaN: none)."""
        zm = ctx.kin.z.copy()
        zm[self.system.measured_rows] = self.readings
        ctx.z_m = zm


class EstimatorsStage(Stage):
    name = "estimators"

    def __init__(self, system: SensingSystem, kin, order: int, sensors: SensorSuiteStage):
        self.system = system
        self.sensors = sensors
        self.kin = kin
        self.order = order
        self.feedforward = [e for e in system.estimators if e.feedforward and e.enabled]
        self._zdot_u = np.zeros(system.task.n_rows)
        lay = system.layout
        self._index = []  # per estimator: (record chi indices, state indices, record rate indices, state indices)
        for e in system.estimators:
            ci = np.concatenate([np.arange(lay.uncertainties[u.index].slice.start,
                                           lay.uncertainties[u.index].slice.stop) for u in e.uncertainties])
            cv = [u for u in e.uncertainties if u.cv]
            ri = np.concatenate([np.arange(lay.uncertainties[u.index].rate_slice.start,
                                           lay.uncertainties[u.index].rate_slice.stop) for u in cv]) if cv else None
            sr = np.concatenate([u.state_rate for u in cv]) if cv else None
            self._index.append((ci, e.chi_state, ri, sr))
        self._cache = [[None] for _ in system.estimators]
        self._moving_unestimated = any(system.truth.by_object.get(j) is not None
                                       and system.truth.by_object[j].moving for _, j, _ in system.unestimated)

    def reset(self):
        for e in self.system.estimators:
            e.reset()
        self._cache = [[None] for _ in self.system.estimators]
        self._place()
        self._record(0.0)

    def place(self) -> bool:
        """Place every estimator's features at model (+) estimate (after a change of state)."""
        self._cache = [[None] for _ in self.system.estimators]
        return self._place()

    def _place(self) -> bool:
        poses = {}
        for e in self.system.estimators:
            poses.update(e.placements())
        return self.kin.place_features(poses) if poses else False

    def step(self, ctx):
        sysm = self.system
        samples = getattr(ctx, "samples", None) or {}
        shapes = sysm.model_shapes
        for e in sysm.estimators:
            e.step(ctx, samples, shapes)
        if self._place():
            ctx.flags |= 2  # Flag.SINGULAR
        if ctx.z_m is not None:  # the placement changed the model rows
            self.sensors.assemble_z_m(ctx)
        if self.feedforward:
            zu = self._zdot_u
            zu[:] = 0.0
            for e in self.feedforward:
                e.feedforward_rates(self.kin, zu)
            sysm.record.zdot_u = zu
            if self.order == 1:
                ctx.zdot_u = zu
            elif ctx.zdot is not None:
                ctx.zdot = ctx.zdot + zu
        self._record(ctx.t)

    def _record(self, t: float) -> None:
        sysm = self.system
        rec = sysm.record
        for e, (ci, si, ri, sr), cache in zip(sysm.estimators, self._index, self._cache):
            i = e.index
            key = (e.ekf.version, e.ekf.frozen)
            if key != cache[0] or e.truth_moving or t == 0.0:  # x, P or the truth changed
                x = e.x
                sd = np.sqrt(np.maximum(e.P.diagonal(), 0.0))
                xt = e.truth_state(t)
                rec.chi[ci], rec.chi_sigma[ci], rec.chi_truth[ci] = x[si], sd[si], xt[si]
                if ri is not None:
                    rec.rate[ri], rec.rate_sigma[ri], rec.rate_truth[ri] = x[sr], sd[sr], xt[sr]
                cache[0] = key
            # the NEES after an update (what the summary averages); NaN on ticks without one
            rec.nees[i] = e.nees(t, e.truth_state(t)) if (e.enabled and (e.rows or t == 0.0)) else math.nan
            rec.status[i] = e.status
            rec.nis[i] = e.nis
            rec.rows[i] = e.rows
        if self._moving_unestimated or t == 0.0:
            for item, j, coords in sysm.unestimated:
                rec.chi_truth[item.slice] = sysm.truth_coordinates(j, coords, t)


def sensing_stages(task, kin, order: int) -> dict:
    """environment, sensors (and estimators) of a task with sensing, in tick order."""
    system = SensingSystem(task)
    env = RealWorldStage(system)
    sensors = SensorSuiteStage(system, env)
    stages = {"environment": env, "sensors": sensors}
    if system.estimators:
        stages["estimators"] = EstimatorsStage(system, kin, order, sensors)
    return stages


__all__ = ["EstimatorsStage", "RealWorldStage", "SensorSuiteStage", "sensing_stages"]
