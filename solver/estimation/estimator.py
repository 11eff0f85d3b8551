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

Truth-based diagnostics: NEES = e^T P^-1 e with e = x_hat - x_true (angles
wrapped), NIS of the update. A failing filter never raises: it reports an
:class:`~.status.EstimatorStatus` and holds its estimate.
"""

from __future__ import annotations

import math

import numpy as np

from ..compile.poses import wrap_angle
from ..sensing.base import Sample, SensorModel, per_reading
from ..sensing.frames import as_index, cross_columns, displacement_twist
from ..sensing.scene import Displaced, SceneGeometry
from ..sensing.view import Twist, View
from ..spec.sensing import ANGULAR_COORDS, POSE_COORDS
from ..spec.registry import ESTIMATORS, PROCESS_MODELS
from .placement import RigidBlock
from .process import block_diag
from .status import EstimatorStatus

_OK, _REJECTED, _ERROR = int(EstimatorStatus.OK), int(EstimatorStatus.REJECTED), int(EstimatorStatus.ERROR)
_DISABLED = int(EstimatorStatus.DISABLED)


class _Geometry:
    """The estimated world at one estimate: displaced poses, per-feature chi
    twists (Jv, Jw: one 3 x n_chi array per feature), object twists, shapes."""

    __slots__ = ("disp", "Jv", "Jw", "twists", "shapes")

    def __init__(self, disp, Jv, Jw, twists, shapes):
        self.disp, self.Jv, self.Jw, self.twists, self.shapes = disp, Jv, Jw, twists, shapes


class _LazyTwist(Twist):
    """A Twist whose (V, W) over all pose coordinates are assembled when first read."""

    __slots__ = ("_blk", "_V", "_W")

    def __init__(self, blk, cols, V, W, pB):
        self._blk, self._V, self._W = blk, V, W
        self.cols, self.pB = cols, pB

    def __getattr__(self, name):  # V, W on first use
        if name in ("V", "W"):
            V, W = self._blk.twist(self._V, self._W)
            object.__setattr__(self, "V", V)
            object.__setattr__(self, "W", W)
            return V if name == "V" else W
        raise AttributeError(name)


class CompiledUncertainty:
    def __init__(self, spec, index: int, task, scene: SceneGeometry, col0: int, state0: int):
        self.spec, self.name, self.index = spec, spec.name, index
        self.object = scene.index[spec.object]
        self.coords = list(spec.coords)
        k = self.k = len(self.coords)
        self.pose_idx = [POSE_COORDS.index(c) for c in self.coords if c in POSE_COORDS]
        self.pose_cols = np.array([col0 + i for i, c in enumerate(self.coords) if c in POSE_COORDS], dtype=int)
        self.pose_idx_ix = as_index(self.pose_idx)
        self.pose_cols_ix = as_index(self.pose_cols)
        self.radius_col = col0 + self.coords.index("radius") if "radius" in self.coords else None
        self.cols = slice(col0, col0 + k)
        self.angular = np.array([c in ANGULAR_COORDS for c in self.coords])
        self.process = PROCESS_MODELS.lookup(spec.model)
        self.cv = self.process.has_rate
        self.state_pos = np.arange(state0, state0 + k)
        self.pose_state = as_index([state0 + i for i, c in enumerate(self.coords) if c in POSE_COORDS])
        self.state_rate = np.arange(state0 + k, state0 + 2 * k) if self.cv else None
        self.n_state = self.process.state_size(k)
        self.mean = per_reading(spec.mean, k)
        self.sigma = per_reading(spec.sigma, k)
        self.rate_mean = per_reading(spec.rate_mean, k)
        self.rate_sigma = per_reading(spec.rate_sigma, k)
        self.q = per_reading(spec.process_noise, k)
        shape = scene.objects[self.object].shape
        self.model_radius = getattr(shape, "radius", None)


class Estimator:
    def __init__(self, spec, index: int, task, scene: SceneGeometry, truth, sensors: list[SensorModel]):
        self.spec, self.name, self.index = spec, spec.name, index
        self.task, self.scene, self.truth = task, scene, truth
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
        self.by_object = {u.object: u for u in self.uncertainties}
        self.sensors = sensors
        # the EKF: prior, process, divergence bound
        x0, p0, Fs, Qs, bound = np.zeros(state), np.zeros(state), [], [], np.zeros(state)
        for u in self.uncertainties:
            x0[u.state_pos], p0[u.state_pos] = u.mean, u.sigma
            if u.cv:
                x0[u.state_rate], p0[u.state_rate] = u.rate_mean, u.rate_sigma
            F, Q = u.process.blocks(u.q, self.dt)
            Fs.append(F)
            Qs.append(Q)
        bound = (spec.max_sigma_factor * p0) ** 2
        self.filter = ESTIMATORS.lookup(spec.algorithm)(x0, np.diag(p0 ** 2), block_diag(Fs), block_diag(Qs), bound)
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
        # the part of the world this estimator moves
        self.objects, self.features = scene.below(self.by_object)
        self.carriers = {j: [a for a in scene.ancestors(j) if a in self.by_object] for j in self.objects}
        self.blocks = None
        if all(self.carriers[u.object] == [u.object] for u in self.uncertainties):
            self.blocks = []
            for u in self.uncertainties:
                objs, feats = scene.below([u.object])
                self.blocks.append(RigidBlock(scene, u.object, u.pose_idx, u.pose_cols, self.n_chi, objs, feats))
        self.feature_set = set(self.features)
        self._zeros = [np.zeros((3, self.n_chi))] * len(task.features)
        self._radius_columns = {u.object: u.radius_col for u in self.uncertainties if u.radius_col is not None}
        # sensors: force gates
        self.gates: dict[int, float] = {}
        """sensor index -> readings at or below it are not used (a force row not in contact)"""
        for s in sensors:
            g = s.gate(spec)
            if g is not None:
                self.gates[s.index] = g
        # feedforward -J_u chi_hat' on the constraints that see these features
        self.feedforward = bool(spec.feedforward and cv)
        self.ff_plans = []
        if self.feedforward:
            for c in task.constraints:
                if c.f1 in self.feature_set or c.f2 in self.feature_set:
                    self.ff_plans.append((c.chart.plan(c.f1, c.f2, [int(k) for k in c.sel],
                                                       list(range(c.rows.start, c.rows.stop)), world1=False,
                                                       world2=False, R=[], p=[]), c.rows))
        self._ff_J = np.zeros((task.n_rows, 1))
        self._ff_z = np.zeros(task.n_rows)
        self._zero1 = np.zeros((3, 1))
        self.status = _DISABLED if not self.enabled else _OK
        self.nis = math.nan
        self.rows = 0
        self._geom_key: bytes | None = None
        self._geom = None
        self._truth_static = None
        moving = truth is not None and any(truth.by_object.get(u.object) is not None
                                           and truth.by_object[u.object].kind is not None for u in self.uncertainties)
        self.truth_moving = moving
        if not moving:
            self._truth_static = self.truth_state(0.0)

    # ------------------------------------------------------------------ state

    def reset(self) -> None:
        self.filter.reset()
        self.status = _DISABLED if not self.enabled else _OK
        self.nis, self.rows = math.nan, 0
        self._geom_key = None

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

    def geometry(self, x: np.ndarray) -> _Geometry:
        """The world displaced by the estimate x: poses, chi twists, shapes
        (cached: a function of x only)."""
        key = x.tobytes()
        if key == self._geom_key:
            return self._geom
        if self.blocks is not None:
            g = self._block_geometry(x)
            self._geom_key, self._geom = key, g
            return g
        deltas, twists = {}, {}
        for u in self.uncertainties:
            chi6 = np.zeros(6)
            chi6[u.pose_idx] = x[u.pose_state]
            deltas[u.object] = chi6
        disp = self.scene.displaced(deltas, self.objects, self.features)
        for u in self.uncertainties:
            if len(u.pose_idx):
                V, W = displacement_twist(disp.A[u.object][0], deltas[u.object], u.pose_idx)
                twists[u.object] = Twist(as_index(u.pose_cols), V, W, disp.B[u.object][1])
        Jv = list(self._zeros)
        Jw = list(self._zeros)
        for f in self.features:
            v = np.zeros((3, self.n_chi))
            w = np.zeros((3, self.n_chi))
            pf = disp.features[f][1]
            for a in self.carriers[self.scene.feature_object[f]]:
                tw = twists.get(a)
                if tw is not None:
                    v[:, tw.cols] += tw.V + cross_columns(tw.W, pf - tw.pB)
                    w[:, tw.cols] += tw.W
            Jv[f], Jw[f] = v, w
        self._geom_key, self._geom = key, _Geometry(disp, Jv, Jw, twists, self._shapes(x))
        return self._geom

    def _shapes(self, x: np.ndarray) -> dict:
        shapes = {}
        for u in self.uncertainties:
            if u.radius_col is not None:
                r = u.model_radius + float(x[u.state_pos[u.coords.index("radius")]])
                shapes[u.object] = self.scene.objects[u.object].shape.with_radius(max(r, 1e-9))
        return shapes

    def _block_geometry(self, x: np.ndarray) -> _Geometry:
        """:meth:`geometry` when no uncertain object carries another (one rigid block each)."""
        objs, feats, A, B, twists = {}, {}, {}, {}, {}
        Jv, Jw = list(self._zeros), list(self._zeros)
        for blk, u in zip(self.blocks, self.uncertainties):
            chi6 = np.zeros(6)
            chi6[u.pose_idx_ix] = x[u.pose_state]
            o, f, (RB, pB), V, W, jv, jw = blk.evaluate(chi6)
            if len(self.blocks) == 1:
                objs = o
            else:
                objs.update(o.items())
            feats.update(f)
            A[u.object], B[u.object] = (blk.RA, blk.pA), (RB, pB)
            twists[u.object] = _LazyTwist(blk, u.pose_cols_ix, V, W, pB)
            for k, v in jv.items():
                Jv[k], Jw[k] = v, jw
        return _Geometry(Displaced(objs, feats, A, B), Jv, Jw, twists, self._shapes(x))

    def view(self, x: np.ndarray, kin, shapes_base: list) -> View:
        """The estimated world at x: the tick's robot poses, this estimator's objects displaced."""
        g = self.geometry(x)
        R, p = list(kin.R), list(kin.p)
        for f, (Rf, pf) in g.disp.features.items():
            R[f], p[f] = Rf, pf
        sh = shapes_base
        if g.shapes:
            sh = list(shapes_base)
            for j, shape in g.shapes.items():
                sh[j] = shape
        view = View(self.scene, R, p, g.disp, sh, kin.data)
        view.n_cols, view.Jv, view.Jw, view.twists = self.n_chi, g.Jv, g.Jw, g.twists
        view.carriers, view.radius_column = self.carriers, self._radius_columns
        return view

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

    # ------------------------------------------------------------------ truth

    def truth_state(self, t: float) -> np.ndarray:
        """The true state at t (coordinates, and rates for constant velocity)."""
        if self._truth_static is not None:
            return self._truth_static
        xt = np.zeros(self.n_state)
        for u in self.uncertainties:
            chi = self.truth.chi(u.object, t) if self.truth is not None else np.zeros(6)
            vals = np.zeros(u.k)
            rates = np.zeros(u.k)
            rate6 = self.truth.rate(u.object, t) if (self.truth is not None and u.cv) else None
            for i, c in enumerate(u.coords):
                if c == "radius":
                    real = self.truth.shapes[u.object] if self.truth is not None else None
                    vals[i] = (getattr(real, "radius", u.model_radius) or 0.0) - (u.model_radius or 0.0)
                else:
                    vals[i] = chi[POSE_COORDS.index(c)]
                    if rate6 is not None:
                        rates[i] = rate6[POSE_COORDS.index(c)]
            xt[u.state_pos] = vals
            if u.cv:
                xt[u.state_rate] = rates
        return xt

    def nees(self, t: float, x_true: np.ndarray | None = None) -> float:
        e = self.filter.x - (self.truth_state(t) if x_true is None else x_true)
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


__all__ = ["CompiledUncertainty", "Estimator"]
