"""The force sensor of the force constraints, as one sensor kind among the others.

One reading per force row [N]: the true contact force of the environment
stage plus seeded noise, through an optional first-order filter at the
sensor's sample period T_s:

    F_f[k] = F_f[k-1] + T_s / (tau + T_s) * (F_true[k] + noise[k] - F_f[k-1])

held between samples (what the force law sees as F_m). For an estimator
a force row in contact measures the distance of the contact (paper III,
F = k sign z, with the *model* stiffness):

    h = k sign z(q, chi),      H = k sign dz/dchi

z and dz/dchi from the constraint's chart, on the estimated feature poses
and their chi twists (the twist closure of J_Z, with chi rates in place of
joint rates). Rows below the estimator's force gate are not in contact and
carry no information.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from ..spec.errors import Issue
from ..spec.sensing import SensorSpec, force_rows
from .base import SensorModel, register_sensor
from .noise import FormatOneNoise
from .readings import ReadingError, Wrench


class ForceSensorSpec(SensorSpec):
    """The force sensor of the force constraints (one reading per force row,
    F_m for the force law and for estimators): noise ``sigma`` and the
    first-order filter of ``simulation.force_sensor``, at ``rate`` with
    ``delay`` (zero-order hold between samples). It replaces
    ``simulation.force_sensor``."""

    kind: Literal["force"]
    filter_time_constant: float = Field(0.0, ge=0, description="first-order filter [s]; 0 = none")
    frame: str | None = Field(None, description="where a force/torque sensor measures the wrench on the tool: a "
                                                "feature or '<robot>/<frame>' (a physics plant then delivers that "
                                                "wrench, which the controller resolves into the force rows); "
                                                "default none: the force of each contact (a tactile reading)")

    measures_force = True

    def readings(self, task):
        return [f"{c.name}.{x}" if len(c.coords) > 1 else c.name for c, x in force_rows(task)]

    def check(self, task, path):
        issues = []
        n = len(force_rows(task))
        if not n:
            issues.append(Issue(f"{path}.kind", "a force sensor needs force constraints"))
        if isinstance(self.sigma, list) and len(self.sigma) != n:
            issues.append(Issue(f"{path}.sigma", f"has {len(self.sigma)} entries for {n} force rows"))
        if self.frame is not None and self.frame not in {f.name for f in task.features} and \
                (self.frame.count("/") != 1 or self.frame.partition("/")[0] not in {r.name for r in task.robots}):
            issues.append(Issue(f"{path}.frame", f"'{self.frame}' is neither a feature nor '<robot>/<frame>' of a "
                                                 "robot of the task"))
        first = next(i for i, s in enumerate(task.sensors) if s.kind == "force")
        if task.sensors[first] is not self:
            issues.append(Issue(f"{path}.kind", f"one force sensor measures every force row; sensors[{first}] "
                                                "already does"))
        elif task.simulation.force_sensor != type(task.simulation.force_sensor)():
            issues.append(Issue("simulation.force_sensor", f"sensors[{first}] is the force sensor: give its noise "
                                                           "and filter there, not here"))
        return issues

    def check_measured(self, task, constraint, path):
        return []  # a force constraint's F_m: every force row is this sensor's


@register_sensor
class ForceSensorModel(SensorModel):
    kind = "force"
    spec = ForceSensorSpec
    needs_world = False  # it reads the contact forces, not the scene

    def __init__(self, spec, index, task):
        cs = [c for c in task.constraints if c.force_slice is not None]
        self._constraints = cs
        self.dim = task.n_force
        self.features = sorted({f for c in cs for f in (c.f1, c.f2)})
        super().__init__(spec, index, task)
        self.ks = np.zeros(self.dim)
        self._mounts = [c for c in cs if c.mount is not None]
        self.plans = []
        for c in cs:
            s = c.force_slice
            self.ks[s] = c.ksign
            rows = list(range(s.start, s.stop))
            self.plans.append(c.chart.plan(c.f1, c.f2, [int(k) for k in c.sel], rows, world1=False, world2=False,
                                           R=[], p=[]))
        Ts = self.period * task.dt
        self.alpha = Ts / (spec.filter_time_constant + Ts)
        self._filtered: np.ndarray | None = None

    def accept(self, reading, kin):
        """A force reading per force row [N], or a :class:`~.readings.Wrench` on the tool, resolved into them."""
        if isinstance(reading, Wrench):
            return self.resolve(reading, kin)
        return super().accept(reading, kin)

    def resolve(self, wrench: Wrench, kin) -> np.ndarray | None:
        """The force rows F that best explain a wrench w on the tool at its frame S (least squares):

            w = sum_i F_i g_i,   g_i = (R_S^T f_i, R_S^T (tau_i + (p2 - p_S) x f_i))

        where f_i, tau_i = -sign_i (R1 D_p,i, R1 D_w,i) is the force and torque on f2 of a unit F_i (the
        gradient of the contact's energy along the row's coordinate, from the chart's D_p, D_w at f1's
        axes R1). Exact when the contacts alone load the sensor and their directions are independent.
        None if the wrench is not finite. ReadingError names a frame that is not there."""
        w = np.concatenate([np.asarray(wrench.force, dtype=float).reshape(3), np.asarray(wrench.torque, dtype=float).reshape(3)])
        if not np.isfinite(w).all():
            return None
        RS, pS = self._frame_pose(wrench.frame, kin)
        G = np.zeros((6, self.dim))
        for c in self._constraints:
            R1, p1, R2, p2 = kin.R[c.f1], kin.p[c.f1], kin.R[c.f2], kin.p[c.f2]
            _, Dp, Dw, _ = c.chart.local(R1.T @ (p2 - p1), R1.T @ R2)
            for j, (row, sign) in enumerate(zip(range(c.force_slice.start, c.force_slice.stop), c.sign)):
                f = -sign * (R1 @ Dp[c.sel[j]])
                tau = -sign * (R1 @ Dw[c.sel[j]])
                G[:3, row] = RS.T @ f
                G[3:, row] = RS.T @ (tau + np.cross(p2 - pS, f))
        return np.linalg.lstsq(G, w, rcond=None)[0]

    def _frame_pose(self, frame: str, kin) -> tuple[np.ndarray, np.ndarray]:
        i = self.task.feature_index.get(frame)
        if i is not None:
            return kin.R[i], kin.p[i]
        model = kin.model
        if not model.existFrame(frame):
            raise ReadingError(f"reading '{self.name}': the wrench's frame '{frame}' is neither a feature nor a robot "
                               "frame")
        M = pin.updateFramePlacement(model, kin.data, model.getFrameId(frame))
        return M.rotation, M.translation

    @classmethod
    def implicit(cls, task, index: int) -> ForceSensorModel:
        """The force sensor of a task whose ``sensors`` has none (every format-1
        force task): the noise and filter of ``simulation.force_sensor``, a
        sample every tick, no delay, not logged (the log it always had)."""
        fs = task.spec.simulation.force_sensor
        spec = ForceSensorSpec.model_construct(name="simulation.force_sensor", kind="force", sigma=fs.noise_std,
                                               rate=None, delay=0, seed=fs.seed,
                                               filter_time_constant=fs.filter_time_constant)
        sensor = cls(spec, index, task)
        sensor.noise = FormatOneNoise(fs.seed, fs.noise_std, task.n_force)
        sensor.logged = False
        return sensor

    def reset(self):
        super().reset()
        self._filtered = None

    def adopt(self, old):
        self._filtered = old._filtered

    def read(self, world, ctx):
        return np.asarray(ctx.F_true, dtype=float)

    def record_truth(self, world, ctx, record, rows):
        record.y_true[rows] = ctx.F_true

    def gate(self, estimator):
        """A force row below the gate is not in contact: no information (default 5 sigma)."""
        return estimator.force_gate if estimator.force_gate is not None else 5.0 * float(self.sigma.max())

    @classmethod
    def example(cls, name):
        return {"name": name, "kind": "force", "sigma": 0.1}

    def raw(self, n, world, ctx, clean=None):
        y = ctx.F_true + self.noise.at(n)  # read() + noise, without the call (F_true is a float array)
        if self._filtered is not None and self.alpha < 1.0:
            y = self._filtered + self.alpha * (y - self._filtered)
        self._filtered = y
        return y

    def predict(self, view):
        z = np.zeros(self.dim)
        J = np.zeros((self.dim, view.n_cols))
        for plan in self.plans:
            plan.evaluate(view.R, view.p, view.Jv, view.Jw, z, J)
        h, H = self.ks * z, self.ks[:, None] * J
        for c in self._mounts:  # a compliant contact: h = sign K_c z over its rows (K_c a matrix)
            s = c.force_slice
            S = c.mount.sign * c.mount.stiffness(view.R[c.f1], view.p[c.f1], view.R[c.f2], view.p[c.f2])
            h[s], H[s] = S @ z[s], S @ J[s]
        return h, H


__all__ = ["ForceSensorModel", "ForceSensorSpec"]
