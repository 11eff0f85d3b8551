"""A range sensor (laser distance sensor) on a feature, along its +z axis.

The beam x(t) = o + t u starts at the feature's origin o with u its z axis;
the reading is the first hit t [m] on a target's real surface (ray casting,
:mod:`.raycast`), or NaN (no return) outside [min_range, max_range].

Measurement Jacobian (the twist closure of the hit point): the hit point
satisfies n . (o + t u - x_s) = 0 on the surface's tangent plane at x_s,
n the outward normal. If chi moves the surface point with velocity v_s,
the beam's origin with v_o and turns the beam with w_o, then

    dt/dchi = n . (v_s - v_o - t (w_o x u)) / (n . u)

with v_s = V + W x (x_s - p_B) of the target's displaced frame (or the
outward normal n per unit radius on a cylinder's side or a sphere), v_o,
w_o the chi twist of the sensor's feature (zero unless it sits on an
uncertain object). Grazing hits (|n . u| < 1e-6) give no Jacobian (NaN).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ..spec.errors import Issue
from ..spec.sensing import SensorSpec, object_root
from .base import SensorModel, register_sensor
from .frames import cross_columns
from .raycast import cast_world


class DistanceSensorSpec(SensorSpec):
    """A range sensor (laser) at ``feature``, along the feature's +z axis:
    the distance [m] to the first real surface hit among ``targets`` (every
    world-anchored object with a shape when empty), or no return (NaN) when
    nothing is hit within [min_range, max_range]."""

    kind: Literal["distance"]
    feature: str
    min_range: float = Field(0.0, ge=0, description="[m]")
    max_range: float = Field(2.0, gt=0, description="[m]")
    targets: list[str] = Field(default_factory=list, description="objects the beam can hit; empty = all")

    @model_validator(mode="after")
    def _range(self):
        if self.max_range <= self.min_range:
            raise ValueError(f"max_range ({self.max_range}) must be > min_range ({self.min_range})")
        return self

    def readings(self, task):
        return ["range"]

    def check(self, task, path):
        issues = []
        if self.feature not in {f.name for f in task.features}:
            issues.append(Issue(f"{path}.feature", f"'{self.feature}' is not a feature"))
        if isinstance(self.sigma, list) and len(self.sigma) != 1:
            issues.append(Issue(f"{path}.sigma", "a distance sensor has one reading: give one number"))
        objects = {o.name: o for o in task.objects}
        for j, t in enumerate(self.targets):
            if t not in objects:
                issues.append(Issue(f"{path}.targets[{j}]", f"'{t}' is not an object"))
            elif objects[t].shape is None:
                issues.append(Issue(f"{path}.targets[{j}]", f"object '{t}' has no shape to hit"))
        return issues

    def check_measured(self, task, constraint, path):
        if len(constraint.coords) != 1:
            return [Issue(path, f"a distance sensor gives one value; the constraint has {len(constraint.coords)} "
                                "coordinates")]
        return []

    def reading_of(self, coordinate):
        return 0


@register_sensor
class DistanceSensorModel(SensorModel):
    kind = "distance"
    spec = DistanceSensorSpec
    no_return = True  # NaN: the beam saw nothing within its range

    def __init__(self, spec, index, task):
        self.feature = task.feature_index[spec.feature]
        self.dim = 1
        self.features = [self.feature]
        super().__init__(spec, index, task)
        objects = task.spec.objects
        names = {o.name: i for i, o in enumerate(objects)}
        own = names[task.spec.features[self.feature].object]
        if spec.targets:
            self.targets = [names[t] for t in spec.targets]
        else:
            self.targets = [i for i, o in enumerate(objects)
                            if o.shape is not None and i != own and object_root(task.spec, i) == "world"]
        self.min_range, self.max_range = spec.min_range, spec.max_range

    def cast(self, view) -> tuple[float, np.ndarray, float, int, np.ndarray]:
        """(t, outward normal, radial, target index, end) of the beam in ``view``; t = inf: nothing hit.
        ``end`` is the hit point when the hit is within the range, else the
        beam's end at max_range (what a display draws: the sensor sees no farther)."""
        R, o = view.R[self.feature], view.p[self.feature]
        u = R[:, 2]
        best = (math.inf, None, 0.0, -1)
        for j in self.targets:
            shape = view.shape(j)
            if shape is None:
                continue
            Rj, pj = view.object_pose(j)
            t, n, radial = cast_world(shape, Rj, pj, o, u)
            if t < best[0]:
                best = (t, n, radial, j)
        t, n, radial, j = best
        return t, n, radial, j, (o + t * u if t <= self.max_range else o + self.max_range * u)

    def record_truth(self, world, ctx, record, rows):
        """The real range (NaN: no return) and the real beam, for viewers (``record.rays``)."""
        t, _, _, _, x = self.cast(world)
        hit = self.in_range(t)
        record.y_true[rows] = t if hit else math.nan
        record.rays[self.name] = (world.p[self.feature], x, hit)

    @classmethod
    def example(cls, name):
        return {"name": name, "kind": "distance", "feature": "beam", "sigma": 0.001, "max_range": 10.0}

    def in_range(self, t: float) -> bool:
        return self.min_range <= t <= self.max_range

    def read(self, world, ctx):
        t = self.cast(world)[0]
        return np.array([t if self.in_range(t) else math.nan])

    def predict(self, view):
        t, n, radial, j, x = self.cast(view)
        H = np.full((1, view.n_cols), math.nan)
        if not self.in_range(t):
            return np.array([math.nan]), H
        u = view.R[self.feature][:, 2]
        nu = float(n @ u)
        if abs(nu) < 1e-6:  # grazing: no usable Jacobian
            return np.array([math.nan]), H
        v = view.point_velocity(j, x)
        col = view.radius_column.get(j)
        if col is not None and radial:
            v[:, col] += radial * n
        f = self.feature
        if view.Jv[f].any() or view.Jw[f].any():
            v -= view.Jv[f] + t * cross_columns(view.Jw[f], u)
        H[0] = (n @ v) / nu
        return np.array([t]), H


__all__ = ["DistanceSensorModel", "DistanceSensorSpec"]
