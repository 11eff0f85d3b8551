"""A pose sensor (camera, tracker): coordinates of the pose of feature f2
(a marker) relative to feature f1 (the sensor's frame), in the pose chart

    y = (x, y, z, alpha, beta, gamma)[coords] of  R1^T (p2 - p1),  R1^T R2      [m, rad]

plus seeded noise. For an estimator, h and H = dh/dchi come from the pose
chart's pair plan itself, evaluated on the estimated feature poses with the
chi twists (Jv, Jw) in place of joint Jacobians: the loop closure that
gives J_Z gives the measurement equation. Angle innovations wrap.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from ..compile.charts import get_chart
from ..spec.base import COORDINATES, coordinates
from ..spec.errors import Issue
from ..spec.sensing import SensorSpec
from .base import SensorModel, register_sensor

_ANGLES = ("alpha", "beta", "gamma")


class PoseSensorSpec(SensorSpec):
    """A camera or tracker: ``coords`` of the pose of ``f2`` (e.g. a marker
    on a workpiece) relative to ``f1`` (e.g. the camera on the wrist), in
    the pose chart (x y z [m], ZYX angles alpha beta gamma [rad])."""

    kind: Literal["pose"]
    f1: str = Field(description="the sensor's frame (camera)")
    f2: str = Field(description="the observed feature (marker)")
    coords: list[str] = Field(min_length=1)

    @field_validator("coords")
    @classmethod
    def _coords(cls, v):
        return coordinates(v, COORDINATES, "a pose sensor measures")

    def readings(self, task):
        return list(self.coords)

    def check(self, task, path):
        issues = []
        features = {f.name for f in task.features}
        for key in ("f1", "f2"):
            ref = getattr(self, key)
            if ref not in features:
                issues.append(Issue(f"{path}.{key}", f"'{ref}' is not a feature"))
        if self.f1 == self.f2:
            issues.append(Issue(f"{path}.f2", "f1 and f2 must be different features"))
        if isinstance(self.sigma, list) and len(self.sigma) != len(self.coords):
            issues.append(Issue(f"{path}.sigma", f"has {len(self.sigma)} entries for {len(self.coords)} coordinates "
                                                 f"{self.coords}"))
        return issues

    def check_measured(self, task, constraint, path):
        c = constraint
        if (c.f1, c.f2) != (self.f1, self.f2) or c.chart != "pose":
            return [Issue(path, f"pose sensor '{self.name}' measures the pose chart of {self.f2} in {self.f1}; the "
                                "constraint must be on the same features and chart")]
        missing = [x for x in c.coords if x not in self.coords]
        return [Issue(path, f"pose sensor '{self.name}' does not measure {missing}")] if missing else []

    def reading_of(self, coordinate):
        return self.coords.index(coordinate)


@register_sensor
class PoseSensorModel(SensorModel):
    kind = "pose"
    spec = PoseSensorSpec

    @classmethod
    def example(cls, name):
        return {"name": name, "kind": "pose", "f1": "lens", "f2": "marker",
                "coords": ["x", "y", "z", "alpha", "beta", "gamma"], "sigma": 0.002}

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


__all__ = ["PoseSensorModel", "PoseSensorSpec"]
