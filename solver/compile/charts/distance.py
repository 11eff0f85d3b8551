"""The distance chart: three distances from f2's origin to f1's point, z
axis and x-y plane. With d = R1^T (p2 - p1) = (dx, dy, dz), f2's origin in f1:

    point = |d|              distance between the two origins        [m]
    line  = hypot(dx, dy)    distance to f1's z axis                  [m]
    plane = dz               signed distance to f1's x-y plane        [m]

None depends on the orientation of f2 (D_w = 0); their rates are

    point' = d^T d' / |d|
    line'  = (dx dx' + dy dy') / hypot(dx, dy)
    plane' = dz'

with d' = R1^T (v2 - v1 + [p2 - p1]x omega1) (see :mod:`taskspec.solver.compile.charts`).

Singular points: ``point`` at |d| = 0 and ``line`` at hypot(dx, dy) = 0,
where the distance is not differentiable (its gradient direction is
undefined). Below SINGULAR_EPS the row is flagged and uses
:func:`~taskspec.solver.compile.charts.safe_radius`: the direction d / max(|d|, eps)
(norm < 1 there, zero exactly at the point), so z and J stay finite.
``plane`` is never singular. A pair is flagged only if one of its
*constrained* coordinates is singular (a plane-only constraint through f1's
origin is not).

:class:`PositionPlan` is the pair plan of every chart whose coordinates
depend on d alone (this one, cylindrical, spherical): one 3 x nv relative
velocity block, no angular block.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Chart, PairPlan, register_chart, safe_radius, skew


class PositionPlan(PairPlan):
    """Pair plan of a chart with D_w = 0 whose ``position_local(d)`` returns
    (z, D_p, singular mask per coordinate); only the constrained
    coordinates' singularities are reported."""

    def refresh(self, R, p) -> None:
        if self.world1:
            self.R1t = R[self.f1].T.copy()

    def __init__(self, chart, f1, f2, coords, rows, world1, world2, R, p):
        super().__init__(chart, f1, f2, coords, rows, world1, world2)
        self.refresh(R, p)

    def evaluate(self, R, p, Jv, Jw, z, J) -> bool:
        f1, f2 = self.f1, self.f2
        R1t = self.R1t if self.world1 else R[f1].T
        dw = p[f2] - p[f1]
        values, Dp, mask = self.chart.position_local(R1t @ dw)
        sel = self.coords
        z[self.rows] = values[sel]
        if self.world1:  # f1 fixed: its velocity and angular velocity are zero
            V = Jv[f2]
        else:
            V = skew(dw) @ Jw[f1] - Jv[f1]
            if not self.world2:
                V = V + Jv[f2]
        J[self.rows] = (Dp[sel] @ R1t) @ V
        return bool(mask[sel].any())


class PositionChart(Chart):
    """A chart of f2's origin in f1 only: subclasses give
    ``position_local(d) -> (z, D_p, singular per coordinate)``."""

    def position_local(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def local(self, d, R):
        values, Dp, mask = self.position_local(np.asarray(d, dtype=float))
        return values, Dp, np.zeros_like(Dp), bool(mask.any())

    def plan(self, f1, f2, coords, rows, *, world1, world2, R, p):
        return PositionPlan(self, f1, f2, coords, rows, world1, world2, R, p)


@register_chart
class DistanceChart(PositionChart):
    name = "distance"
    coords = ("point", "line", "plane")
    descriptions = {
        "point": "point: distance between f1's and f2's origins [m] (singular at 0)",
        "line": "line: distance from f2's origin to f1's z axis [m] (singular at 0)",
        "plane": "plane: signed distance from f2's origin to f1's x-y plane (along f1's z) [m]",
    }

    def position_local(self, d):
        dx, dy, dz = float(d[0]), float(d[1]), float(d[2])
        rho = math.hypot(dx, dy)
        r = math.hypot(rho, dz)
        rs, sing_r = safe_radius(r)
        rhos, sing_rho = safe_radius(rho)
        Dp = np.array([[dx / rs, dy / rs, dz / rs],
                       [dx / rhos, dy / rhos, 0.0],
                       [0.0, 0.0, 1.0]])
        return np.array([r, rho, dz]), Dp, np.array([sing_r, sing_rho, False])


__all__ = ["DistanceChart", "PositionChart", "PositionPlan"]
