"""A custom sensor kind: a laser along any axis of its feature

A sensor kind is one file: its task-file model (what ``sensors[]`` accepts,
with its checks), and its runtime model (the noise-free reading of a world,
and for an estimator the reading the estimated world predicts with its
Jacobian H = dh/dchi). Registered, it is part of the task format: task files
and ``taskspec.solver.model`` take it, the log has ``S/<name>/y``, estimators
fuse it, and the measurement-Jacobian finite-difference test checks it.

This file adds ``axis_laser``: a 1-D range finder along the ``axis`` (x, y or
z, and its sign) of its feature; the built-in ``distance`` sensor looks along
+z only. The reading is the first hit t [m] of the beam o + t u on a real
surface. Its measurement Jacobian is the twist closure of the hit point: on
the tangent plane n . (o + t u - x_s) = 0, so

    dt/dchi = n . (v_s - v_o - t (w_o x u)) / (n . u)

(v_s: the velocity of the surface point per unit chi, v_o, w_o: the beam's
origin and direction, zero unless it sits on the uncertain object; a
cylinder's or sphere's radius moves its surface along n).

The task: a Panda looks sideways (-y of its hand) at a wall whose real
position is 2 cm off the model; an EKF estimates the wall's position from
the laser alone while the hand sweeps along the wall.

    .venv/bin/python examples/05_custom_sensor.py
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

import taskspec.solver as ts
from taskspec.solver import model as m


AXES = {"x": 0, "y": 1, "z": 2}


class AxisLaserSpec(m.SensorSpec):
    """A laser range finder along ``axis`` of ``feature`` (``-x``: the negative x axis); the distance
    [m] to the first real surface among every world-anchored object with a shape, NaN beyond
    ``max_range``."""

    kind: Literal["axis_laser"]
    feature: str
    axis: Literal["x", "y", "z", "-x", "-y", "-z"] = "x"
    max_range: float = Field(2.0, gt=0, description="[m]")

    def readings(self, task):
        return ["range"]

    def check(self, task, path):
        if self.feature not in {f.name for f in task.features}:
            return [ts.Issue(f"{path}.feature", f"'{self.feature}' is not a feature")]
        return []


@ts.register_sensor
class AxisLaser(ts.SensorModel):
    kind = "axis_laser"
    spec = AxisLaserSpec

    def __init__(self, spec, index, task):
        self.feature = task.feature_index[spec.feature]
        self.dim, self.features = 1, [self.feature]
        super().__init__(spec, index, task)
        self.column, self.sign = AXES[spec.axis[-1]], -1.0 if spec.axis.startswith("-") else 1.0
        own = task.spec.features[self.feature].object
        self.targets = [j for j, o in enumerate(task.spec.objects) if o.shape is not None and o.name != own
                        and o.parent == "world"]

    def _cast(self, view):
        """(t, world normal, radial, target, beam direction) of the first hit; t = inf: none."""
        u = self.sign * view.R[self.feature][:, self.column]
        o = view.p[self.feature]
        best = (math.inf, None, 0.0, -1)
        for j in self.targets:
            R, p = view.object_pose(j)
            t, n, radial = view.shape(j).intersect(R.T @ (o - p), R.T @ u)  # in the object's frame
            if t < best[0]:
                best = (t, R @ n, radial, j)
        return (*best, u)

    def read(self, world, ctx):
        t = self._cast(world)[0]
        return np.array([t if t <= self.spec.max_range else math.nan])

    def predict(self, view):
        t, n, radial, j, u = self._cast(view)
        H = np.full((1, view.n_cols), math.nan)
        nu = float(n @ u) if n is not None else 0.0
        if t > self.spec.max_range or abs(nu) < 1e-6:  # no return, or grazing: no usable Jacobian
            return np.array([math.nan]), H
        x = view.p[self.feature] + t * u
        v = view.point_velocity(j, x)  # 3 x n_chi: the surface point carried by the object
        if view.radius_column.get(j) is not None and radial:
            v[:, view.radius_column[j]] += radial * n
        f = self.feature
        if view.Jv[f].any() or view.Jw[f].any():
            v -= view.Jv[f] + t * np.cross(view.Jw[f].T, u).T
        H[0] = (n @ v) / nu
        return np.array([t]), H

    @classmethod
    def example(cls, name):
        return {"name": name, "kind": "axis_laser", "feature": "beam", "axis": "-y", "sigma": 0.001,
                "max_range": 10.0}


def main() -> None:
    spec = m.TaskSpec(
        format=ts.FORMAT_VERSION, name="wall_from_the_side",
        robots=[m.RobotSpec(name="panda", source="example-robot-data:panda",
                            locked_joints=["panda_finger_joint1", "panda_finger_joint2"])],
        objects=[
            m.ObjectSpec(name="wall", pose=m.Pose(xyz=(0.35, 0.25, 0.4), rpy=(math.pi / 2, 0.0, 0.0)),
                         shape=m.Box(type="box", size=(0.6, 0.5, 0.02)),
                         truth=m.TruthSpec(offset=m.Pose(xyz=(0.0, 0.0, -0.02)))),  # 2 cm farther than modelled
            m.ObjectSpec(name="hand", parent="panda/panda_hand_tcp"),
            m.ObjectSpec(name="start", pose=m.Pose(xyz=(0.35, 0.0, 0.45), rpy=(math.pi, 0.0, 0.0))),
        ],
        features=[m.FeatureSpec(name="laser", object="hand"), m.FeatureSpec(name="tcp", object="hand"),
                  m.FeatureSpec(name="start", object="start")],
        constraints=[m.ConstraintSpec(name="sweep", f1="start", f2="tcp", coords=["x", "y", "z", "alpha", "beta", "gamma"],
                                      target=m.Sine(type="sine", amplitude=[0.1, 0, 0, 0, 0, 0], period=4.0), gain=10.0)],
        sensors=[AxisLaserSpec(name="side_laser", kind="axis_laser", feature="laser", axis="-y", sigma=0.0005, seed=3)],
        uncertainties=[m.UncertaintySpec(name="wall_position", object="wall", coords=["z"], sigma=0.05)],
        estimators=[m.EstimatorSpec(name="wall_ekf", uncertainties=["wall_position"], sensors=["side_laser"])],
        control=m.ControlSpec(duration=4.0),
    )
    problems = ts.validate(spec)
    assert not problems, problems

    log = ts.simulate(spec, progress=False)
    y, estimate, truth = log["S/side_laser/y"][:, 0], log["U/wall_position/estimate"][:, 0], \
        log["U/wall_position/truth"][:, 0]
    sigma = log["U/wall_position/sigma"][:, 0]
    print(f"readings: {np.count_nonzero(np.isfinite(y))} of {len(y)} ticks, range {np.nanmin(y):.4f}-{np.nanmax(y):.4f} m")
    print(f"wall offset: estimate {estimate[-1] * 1000:.2f} mm, truth {truth[-1] * 1000:.2f} mm, "
          f"sigma {sigma[-1] * 1000:.3f} mm")
    err = abs(estimate[-1] - truth[-1])
    print(f"final |estimate - truth|: {err * 1000:.3f} mm")
    assert np.isfinite(y).all(), "the laser lost the wall"
    assert err < 1e-3 and err < 3 * sigma[-1] + 1e-4, (estimate[-1], truth[-1], sigma[-1])


if __name__ == "__main__":
    main()
