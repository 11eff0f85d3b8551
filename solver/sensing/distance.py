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

import numpy as np

from ..spec.sensing import object_root
from .base import SensorModel
from .frames import cross_columns
from .raycast import cast_world


class DistanceSensorModel(SensorModel):
    kind = "distance"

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


__all__ = ["DistanceSensorModel"]
