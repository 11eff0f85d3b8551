"""A pose sensor (camera, tracker): coordinates of the pose of feature f2
(a marker) relative to feature f1 (the sensor's frame), in the pose chart

    y = (x, y, z, alpha, beta, gamma)[coords] of  R1^T (p2 - p1),  R1^T R2      [m, rad]

plus seeded noise. For an estimator, h and H = dh/dchi come from the pose
chart's pair plan itself, evaluated on the estimated feature poses with the
chi twists (Jv, Jw) in place of joint Jacobians: the loop closure that
gives J_Z gives the measurement equation. Angle innovations wrap.
"""

from __future__ import annotations

import numpy as np

from ..compile.charts import get_chart
from .base import SensorModel

_ANGLES = ("alpha", "beta", "gamma")


class PoseSensorModel(SensorModel):
    kind = "pose"

    def __init__(self, spec, index, task):
        self.f1, self.f2 = task.feature_index[spec.f1], task.feature_index[spec.f2]
        self.dim = len(spec.coords)
        self.features = [self.f1, self.f2]
        super().__init__(spec, index, task)
        chart = get_chart("pose")
        self.coords = list(spec.coords)
        self.angular = np.array([c in _ANGLES for c in spec.coords])
        self.any_angular = bool(self.angular.any())
        self.plan = chart.plan(self.f1, self.f2, [chart.coords.index(c) for c in spec.coords],
                               list(range(self.dim)), world1=False, world2=False, R=[], p=[])
        self._J0 = np.zeros((self.dim, 0))
        self._zero = [np.zeros((3, 0))] * len(task.features)

    def read(self, world, ctx):
        z = np.zeros(self.dim)
        self.plan.evaluate(world.R, world.p, self._zero, self._zero, z, self._J0)
        return z

    def predict(self, view):
        z = np.zeros(self.dim)
        J = np.zeros((self.dim, view.n_cols))
        self.plan.evaluate(view.R, view.p, view.Jv, view.Jw, z, J)
        return z, J


__all__ = ["PoseSensorModel"]
