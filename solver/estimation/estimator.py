"""One estimator of a task: an EKF over uncertainty coordinates chi_u fusing
sensors, and what it gives the controller (IJRR 2007, Sec. 5-6).

State: per uncertainty (spec order) its coordinates chi_u and, for
``constant_velocity``, their rates chi_u' (:mod:`.process`). Each tick:

1. predict over dt;
2. every sample its sensors delivered this tick is predicted on the
   estimated world (the model displaced by chi_hat, :mod:`..sensing.view`):
   h(chi_hat) and H_chi = dh/dchi from the twist closure, stacked into one
   update (no per-row Python). A sample taken ``d`` ticks ago is predicted
   with the robot poses of its own tick and chi(n - d) = chi(n) - d dt chi'
   (so H gets -d dt H_chi in the rate columns);
3. the uncertain objects' features are placed at model (+) chi_hat for the
   controller (so z, J_Z and the targets follow the estimate), and
4. with constant-velocity uncertainties and ``feedforward``, the rows of the
   constraints on those features get

       zdot_u = J_u chi_hat'      (J_u from the same twist closure)

   which the controller subtracts: J_Z qdot = zdot_d + K_P (z_d - z) - J_u chi_hat'.

Diagnostics: the NIS of each update; against a truth, when one is known (a
simulation), NEES = e^T P^-1 e with e = x_hat - x_true (angles wrapped). A failing filter never raises: it reports an
:class:`~.status.EstimatorStatus` and holds its estimate.
"""

from __future__ import annotations

import math

import numpy as np

from ..compile.poses import wrap_angle
from ..sensing.base import Sample, SensorModel
from ..sensing.scene import SceneGeometry
from ..sensing.view import View
from ..spec.registry import ESTIMATORS
from ..spec.sensing import POSE_COORDS
from .process import block_diag
from .world import CompiledUncertainty, EstimatedWorld
from .status import EstimatorStatus

_OK, _REJECTED, _ERROR = int(EstimatorStatus.OK), int(EstimatorStatus.REJECTED), int(EstimatorStatus.ERROR)
_DISABLED = int(EstimatorStatus.DISABLED)


class Estimator:
    """One estimator of a task: its uncertainties' state (coordinates, and rates for a process model
    with rates), its algorithm (:attr:`filter`), the world it moves (:attr:`world`), the sensors it
    fuses, and the feedforward it gives the controller."""

    def __init__(self, spec, index: int, task, scene: SceneGeometry, sensors: list[SensorModel]):
        self.spec, self.name, self.index = spec, spec.name, index
        self.task, self.scene = task, scene
        self.dt = task.dt
        names = {u.name: i for i, u in enumerate(task.spec.uncertainties)}
        self.uncertainties: list[CompiledUncertainty] = []
        col = state = 0
        for name in spec.uncertainties:
            u = CompiledUncertainty(task.spec.uncertainties[names[name]], names[name], task, scene, col, state)
            self.uncertainties.append(u)
            col += u.k
            state += u.n_state
        self.n_chi, self.n_state = col, state
        self.world = EstimatedWorld(self.uncertainties, task, scene)
        self.features = self.world.features
        self.sensors = sensors
        self.filter = self._filter()
        """the algorithm (estimators[].algorithm: the EKF by default)"""
        self.enabled = spec.enabled
        self.period = 1 if spec.rate is None else max(1, int(round(1.0 / (self.dt * spec.rate))))
        """the estimator fuses the samples delivered at ticks n = 0 (mod period)"""
        # chi columns <-> state
        self.chi_state = np.concatenate([u.state_pos for u in self.uncertainties])
        self._plain = bool(np.array_equal(self.chi_state, np.arange(self.n_state)))
        self.angular_state = np.zeros(state, dtype=bool)
        for u in self.uncertainties:
            self.angular_state[u.state_pos] = u.angular
        cv = [u for u in self.uncertainties if u.cv]
        self.cv_cols = np.concatenate([np.arange(u.cols.start, u.cols.stop) for u in cv]) if cv else None
        self.cv_state = np.concatenate([u.state_rate for u in cv]) if cv else None
        self.gates: dict[int, float] = {s.index: g for s in sensors if (g := s.gate(spec)) is not None}
        """sensor index -> readings at or below it are not used (a force row not in contact)"""
        self.feedforward = bool(spec.feedforward and cv)
        self.ff_plans = self._feedforward_plans() if self.feedforward else []
        self._ff_J = np.zeros((task.n_rows, 1))
        self._ff_z = np.zeros(task.n_rows)
        self._zero1 = np.zeros((3, 1))
        self.status = _DISABLED if not self.enabled else _OK
        self.nis = math.nan
        self.rows = 0

    def _filter(self):
        """The algorithm on the prior, the process model and the divergence bound of the stacked state."""
        n = self.n_state
        x0, p0, Fs, Qs = np.zeros(n), np.zeros(n), [], []
        for u in self.uncertainties:
            x0[u.state_pos], p0[u.state_pos] = u.mean, u.sigma
            if u.cv:
                x0[u.state_rate], p0[u.state_rate] = u.rate_mean, u.rate_sigma
            F, Q = u.process.blocks(u.q, self.dt)
            Fs.append(F)
            Qs.append(Q)
        bound = (self.spec.max_sigma_factor * p0) ** 2
        return ESTIMATORS.lookup(self.spec.algorithm)(x0, np.diag(p0 ** 2), block_diag(Fs), block_diag(Qs), bound)

    def _feedforward_plans(self) -> list:
        """-J_u chi_hat' on the constraints that see the moved features: their charts' pair plans (chi rates in place
        of joint rates)."""
        moved = set(self.features)
        return [(c.chart.plan(c.f1, c.f2, [int(k) for k in c.sel], list(range(c.rows.start, c.rows.stop)),
                              world1=False, world2=False, R=[], p=[]), c.rows)
                for c in self.task.constraints if c.f1 in moved or c.f2 in moved]

    # ------------------------------------------------------------------ state

    def reset(self) -> None:
        self.filter.reset()
        self.status = _DISABLED if not self.enabled else _OK
        self.nis, self.rows = math.nan, 0
        self.world.forget()

    @property
    def x(self) -> np.ndarray:
        return self.filter.x

    @property
    def P(self) -> np.ndarray:
        return self.filter.P

    def chi_rates(self, x: np.ndarray) -> np.ndarray:
        """chi' per chi column (zero for coordinates without a rate)."""
        r = np.zeros(self.n_chi)
        if self.cv_cols is not None:
            r[self.cv_cols] = x[self.cv_state]
        return r

    # ------------------------------------------------------------------ the estimated world

    def geometry(self, x: np.ndarray):
        """The world displaced by the estimate x (:meth:`EstimatedWorld.geometry`)."""
        return self.world.geometry(x)

    def view(self, x: np.ndarray, kin, shapes_base: list) -> View:
        """The estimated world at x: the tick's robot poses, this estimator's objects displaced."""
        return self.world.view(x, kin, shapes_base)

    # ------------------------------------------------------------------ measurements

    def measurement(self, view: View, sensor: SensorModel, sample: Sample | None = None, age: int = 0,
                    x: np.ndarray | None = None):
        """(nu, H over the state, r, mask) of one sensor's sample taken ``age``
        ticks ago, in ``view`` (the world at the state x, default the filter's;
        mask: the usable readings). Without a sample: the prediction only
        (nu = -h)."""
        if sample is not None and sample.snapshot:
            view = _with_poses(view, sample.snapshot)
        h, Hc = sensor.predict(view)
        y = sample.y if sample is not None else np.zeros(len(h))
        if self._plain:  # the state is chi itself
            H = Hc
        else:
            H = np.zeros((len(h), self.n_state))
            H[:, self.chi_state] = Hc
        if age and self.cv_cols is not None:
            d = age * self.dt
            rate = (self.filter.x if x is None else x)[self.cv_state]
            h = h - d * (Hc[:, self.cv_cols] @ rate)
            H[:, self.cv_state] = -d * Hc[:, self.cv_cols]
        nu = y - h
        if sensor.any_angular:
            nu = np.where(sensor.angular, wrap_angle(nu), nu)
        mask = np.isfinite(nu)  # a sensor without a usable prediction returns NaN in h
        gate = self.gates.get(sensor.index)
        if gate is not None:
            mask &= y > gate
        return nu, H, sensor.sigma ** 2, mask

    # ------------------------------------------------------------------ the tick

    def step(self, ctx, samples: dict[int, Sample], shapes_base: list) -> None:
        """Predict, fuse this tick's samples; never raises."""
        if not self.enabled:
            return
        try:
            self._step(ctx, samples, shapes_base)
        except Exception as e:  # report, hold
            self.filter.frozen = True
            self.status = _ERROR
            ctx.message = ctx.message or f"estimator {self.name}: {type(e).__name__}: {e}"

    def _step(self, ctx, samples, shapes_base) -> None:
        flt = self.filter
        if flt.frozen:
            self.status, self.rows, self.nis = int(EstimatorStatus.DIVERGED) if self.status != _ERROR else _ERROR, 0, \
                math.nan
            return
        flt.predict()
        self.status = flt.check()
        self.rows, self.nis = 0, math.nan
        if self.period > 1 and ctx.n % self.period:
            return
        mine = [(s, samples[s.index]) for s in self.sensors if s.index in samples]
        if self.status != _OK or not mine:
            return
        stacked = self._stack(flt.x, ctx, mine, shapes_base, gate=True)
        if stacked is None:
            return
        nu, H, r, used = stacked
        xi = flt.x
        for _ in range(self.spec.iterations - 1):  # iterated EKF: relinearise at the new iterate
            x_next = flt.step_to(nu, H, r)
            if x_next is None:
                break
            again = self._stack(x_next, ctx, used, shapes_base, gate=False)
            if again is None or len(again[0]) != len(nu):  # another set of usable readings: keep the last one
                break
            nu_i, H, r, _ = again
            xi = x_next
            nu = nu_i + H @ (xi - flt.x)  # y - h(x_i) - H_i (x - x_i)
        self.status, self.nis = flt.update(nu, H, r)
        if self.status == _OK:
            self.rows = len(nu)

    def _stack(self, x, ctx, mine, shapes_base, *, gate: bool):
        """(nu, H, r, the samples used) of this tick's samples in the world at x,
        or None when no reading is usable (the status says why)."""
        flt = self.filter
        view = self.view(x, ctx.kin, shapes_base)
        nus, Hs, rs, used = [], [], [], []
        unexplained = 0  # readings the estimated world cannot predict (e.g. a beam that misses the estimate)
        for sensor, sample in mine:
            nu, H, r, mask = self.measurement(view, sensor, sample, ctx.n - sample.n, x)
            if not mask.all():
                if sensor.index not in self.gates:  # a gated reading is not in contact, not unexplained
                    unexplained += int(np.count_nonzero(np.isfinite(sample.y) & ~mask))
                nu, H, r = nu[mask], H[mask], r[mask]
            if not len(nu):
                continue
            if gate and self.spec.innovation_gate is not None:
                S = H @ flt.P @ H.T + np.diag(r)
                try:
                    if float(nu @ np.linalg.solve(S, nu)) > self.spec.innovation_gate:
                        continue
                except np.linalg.LinAlgError:
                    continue
            nus.append(nu)
            Hs.append(H)
            rs.append(r)
            used.append((sensor, sample))
        if not nus:
            if unexplained and gate:
                self.status = _REJECTED
            return None
        if len(nus) == 1:
            return nus[0], Hs[0], rs[0], used
        return np.concatenate(nus), np.vstack(Hs), np.concatenate(rs), used

    # ------------------------------------------------------------------ what the controller gets

    def placements(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """World poses of this estimator's features at model (+) chi_hat."""
        return self.geometry(self.filter.x).disp.features

    def feedforward_rates(self, kin, out: np.ndarray) -> None:
        """Add J_u chi_hat' to ``out`` (n_rows) for the constraints on these features."""
        x = self.filter.x
        g = self.geometry(x)
        Jv, Jw = g.Jv, g.Jw
        rate = self.chi_rates(x)
        if not rate.any():
            return
        zero1 = self._zero1
        n = len(kin.R)
        vel = [zero1] * n
        ang = [zero1] * n
        for f in self.features:
            vel[f] = (Jv[f] @ rate)[:, None]
            ang[f] = (Jw[f] @ rate)[:, None]
        J, z = self._ff_J, self._ff_z
        for plan, rows in self.ff_plans:
            plan.evaluate(kin.R, kin.p, vel, ang, z, J)
            out[rows] += J[rows, 0]

    # ------------------------------------------------------------------ against a truth

    def true_state(self, chi: dict[int, np.ndarray], rate: dict[int, np.ndarray], radius: dict[int, float]) -> np.ndarray:
        """The state this estimator would have if it knew the world: per uncertain object j its true pose
        coordinates ``chi[j]`` (6: x y z roll pitch yaw), their rates ``rate[j]`` (for a process model with
        rates) and its true radius offset ``radius[j]`` (a cylinder or sphere: real minus modelled radius)."""
        xt = np.zeros(self.n_state)
        for u in self.uncertainties:
            six, rate6 = chi[u.object], rate.get(u.object)
            vals, rates = np.zeros(u.k), np.zeros(u.k)
            for i, c in enumerate(u.coords):
                if c == "radius":
                    vals[i] = radius.get(u.object, 0.0)
                else:
                    vals[i] = six[POSE_COORDS.index(c)]
                    if rate6 is not None:
                        rates[i] = rate6[POSE_COORDS.index(c)]
            xt[u.state_pos] = vals
            if u.cv:
                xt[u.state_rate] = rates
        return xt

    def nees(self, x_true: np.ndarray) -> float:
        """e^T P^-1 e with e = x_hat - x_true (angles wrapped): the normalised estimation error squared."""
        e = self.filter.x - x_true
        if self.angular_state.any():
            e = np.where(self.angular_state, wrap_angle(e), e)
        return self.filter.nees(e)


def _with_poses(view: View, snapshot: dict) -> View:
    """A copy of ``view`` with some feature poses replaced (a delayed sample's robot poses)."""
    R, p = list(view.R), list(view.p)
    for f, (Rf, pf) in snapshot.items():
        R[f], p[f] = Rf, pf
    out = View(view.scene, R, p, view.displaced, view.shapes, view.data)
    out.n_cols, out.Jv, out.Jw = view.n_cols, view.Jv, view.Jw
    out.twists, out.carriers, out.radius_column = view.twists, view.carriers, view.radius_column
    return out


__all__ = ["Estimator"]
