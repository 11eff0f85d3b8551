"""The estimators stage (:mod:`.pipeline` runs it after the readings are
delivered, before the phases and the controller): every estimator predicts
and fuses this tick's samples, the uncertain objects' features are placed at
model (+) estimate (their z and J_Z rows re-evaluated), and process models
with rates give the feedforward J_u chi_hat' (ctx.zdot_u, subtracted by the
controller; in second order added to zdot). It writes the estimates, their
sigmas and the estimators' status into the record; what a simulation knows
of the truth (the estimates' true values, NEES) is the plant side's.

Its state (the filters) is reset by ``reset()``: the tick stays a pure
function of (compiled task, state, t).
"""

from __future__ import annotations

import numpy as np

from .context import Stage
from .sensing_system import ControllerSensing


class EstimatorsStage(Stage):
    name = "estimators"

    def __init__(self, system: ControllerSensing, kin, order: int):
        self.system = system
        self.kin = kin
        self.order = order
        self.feedforward = [e for e in system.estimators if e.feedforward and e.enabled]
        self._zdot_u = np.zeros(system.task.n_rows)
        lay = system.layout
        self.index = []
        """per estimator: (record chi indices, state indices, record rate indices, state indices)"""
        for e in system.estimators:
            ci = np.concatenate([np.arange(lay.uncertainties[u.index].slice.start,
                                           lay.uncertainties[u.index].slice.stop) for u in e.uncertainties])
            cv = [u for u in e.uncertainties if u.cv]
            ri = np.concatenate([np.arange(lay.uncertainties[u.index].rate_slice.start,
                                           lay.uncertainties[u.index].rate_slice.stop) for u in cv]) if cv else None
            sr = np.concatenate([u.state_rate for u in cv]) if cv else None
            self.index.append((ci, e.chi_state, ri, sr))
        self._cache = [[None] for _ in system.estimators]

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
        rec = self.system.record
        for e, (ci, si, ri, sr), cache in zip(self.system.estimators, self.index, self._cache):
            i = e.index
            key = (e.filter.version, e.filter.frozen)
            if key != cache[0] or t == 0.0:  # x or P changed
                x = e.x
                sd = np.sqrt(np.maximum(e.P.diagonal(), 0.0))
                rec.chi[ci], rec.chi_sigma[ci] = x[si], sd[si]
                if ri is not None:
                    rec.rate[ri], rec.rate_sigma[ri] = x[sr], sd[sr]
                cache[0] = key
            rec.status[i] = e.status
            rec.nis[i] = e.nis
            rec.rows[i] = e.rows


__all__ = ["EstimatorsStage"]
