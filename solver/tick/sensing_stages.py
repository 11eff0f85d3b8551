"""The environment, sensors and estimators stages of every task that senses
something (force rows, or sensing): :mod:`.pipeline` runs them in this order,
after sense. A format-1 force task has the same stages, with its implicit
force sensor and the model's world as the real one.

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

from .context import Stage
from .sensing_system import SensingSystem


class EnvironmentStage(Stage):
    """The real world at t and its contact forces F_true (every task with force rows or sensing)."""

    name = "environment"

    def __init__(self, system: SensingSystem):
        self.system = system
        self._forces = not system.contacts.empty

    def step(self, ctx):
        s = self.system
        kin = ctx.kin
        if not s.world_needed:  # the real world is the model's: F_true from the controller's own z
            if self._forces:
                ctx.F_true = s.contacts.force(kin.z, kin.R, kin.p)
            return
        s.view = view = s.real_view(kin, ctx.t)
        ctx.real = view
        z = kin.z
        if s.true_plans is not None:  # the real world differs from the controller's (truth, or estimates)
            z = s.z_real
            s.true_plans.evaluate(view.R, view.p, z)
        if self._forces:
            ctx.F_true = s.contacts.force(z, view.R, view.p)


class SensorsStage(Stage):
    """Every sensor samples the real world at its rate, with its noise and delay; the force
    sensor's held reading is F_m, the measured_by sensors' readings are z_m."""

    name = "sensors"

    def __init__(self, system: SensingSystem):
        self.system = system
        fs = system.force_sensor
        if system.sensors == [fs] and not fs.logged and fs.period == 1 and not fs.delay and not system.measured:
            self._force = fs
            self.step = self._force_only  # a format-1 force task: its one sensor, every tick, nothing logged

    def reset(self):
        self.system.reset_readings()

    def _force_only(self, ctx):
        """:meth:`step` for a task whose only sensor is the implicit force sensor (same readings, no queue)."""
        fs = self._force
        self.system.held[fs.index] = self.system.F_m = ctx.F_m = fs.raw(ctx.n, None, ctx)

    def step(self, ctx):
        sysm = self.system
        view = sysm.view
        held = sysm.held
        samples = {}
        rec = sysm.record
        if rec is not None:
            rec.y[:] = math.nan
            for s, item in sysm.logged_sensors:
                s.record_truth(view, ctx, rec, item.slice)
        for s in sysm.sensors:
            sample = s.tick(ctx.n, view, ctx)
            if sample is not None:
                samples[s.index] = sample
                held[s.index] = sample.y
                if s.logged:
                    rec.y[sysm.layout.sensors[s.index].slice] = sample.y
        ctx.samples = samples
        fs = sysm.force_sensor
        if fs is not None:
            F = held.get(fs.index)
            sysm.F_m = ctx.F_m = F if F is not None else sysm._zero_F
        if sysm.measured:
            sysm.readings = np.array([held[s.index][k] if s.index in held else math.nan
                                      for _, s, k in sysm.measured])
            sysm.assemble_z_m(ctx)


class EstimatorsStage(Stage):
    name = "estimators"

    def __init__(self, system: SensingSystem, kin, order: int):
        self.system = system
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
            sysm.assemble_z_m(ctx)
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
            key = (e.filter.version, e.filter.frozen)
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


def sensing_stages(system: SensingSystem, kin, order: int) -> dict:
    """environment, sensors (and estimators) of a task's sensing system, in tick order."""
    stages = {"environment": EnvironmentStage(system), "sensors": SensorsStage(system)}
    if system.estimators:
        stages["estimators"] = EstimatorsStage(system, kin, order)
    return stages


__all__ = ["EnvironmentStage", "EstimatorsStage", "SensorsStage", "sensing_stages"]
