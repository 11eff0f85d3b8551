"""The spherical chart: f2's origin in spherical coordinates about f1's
origin, polar axis f1's z. With d = R1^T (p2 - p1) = (dx, dy, dz) and
rho = hypot(dx, dy):

    r         = |d|                  distance between the origins             [m]
    azimuth   = atan2(dy, dx)        angle about f1's z axis from its x axis  [rad], in [-pi, pi]
    elevation = atan2(dz, rho)       angle above f1's x-y plane               [rad], in [-pi/2, pi/2]

None depends on the orientation of f2 (D_w = 0); their rates are

    r'         = d^T d' / r
    azimuth'   = (dx dy' - dy dx') / rho^2
    elevation' = (rho dz' - dz (dx dx' + dy dy') / rho) / r^2

with d' = R1^T (v2 - v1 + [p2 - p1]x omega1) (see :mod:`taskspec.solver.compile.charts`).

Singular points: r at r = 0 (direction undefined); azimuth and elevation at
rho = 0, i.e. on f1's z axis (the poles, elevation = +-pi/2, and the
origin), where the azimuth is undefined (its value there is atan2(0, 0) =
0) and the elevation not differentiable. Below SINGULAR_EPS the rows are
flagged; the r row uses the direction d / max(r, eps) (zero exactly at the
origin), the azimuth and elevation rows are zero, so z and J stay finite.
A pair is flagged only if a constrained coordinate is singular.
"""

from __future__ import annotations

import math

import numpy as np

from .base import register_chart, safe_radius
from .distance import PositionChart


@register_chart
class SphericalChart(PositionChart):
    name = "spherical"
    coords = ("r", "azimuth", "elevation")
    angular = frozenset({"azimuth", "elevation"})
    descriptions = {
        "r": "r: distance between f1's and f2's origins [m] (singular at 0)",
        "azimuth": "azimuth: angle of f2's origin about f1's z axis, from f1's x axis [rad] (undefined on the z axis)",
        "elevation": "elevation: angle of f2's origin above f1's x-y plane, -pi/2..pi/2 [rad] (singular at +-pi/2)",
    }

    def position_local(self, d):
        dx, dy, dz = float(d[0]), float(d[1]), float(d[2])
        rho = math.hypot(dx, dy)
        r = math.hypot(rho, dz)
        rs, sing_r = safe_radius(r)
        _, sing_axis = safe_radius(rho)
        Dp = np.zeros((3, 3))
        Dp[0] = dx / rs, dy / rs, dz / rs
        if not sing_axis:  # then r >= rho > eps too
            k = 1.0 / (rho * rho)
            Dp[1, 0], Dp[1, 1] = -dy * k, dx * k
            m = 1.0 / (r * r)
            c = -dz / rho * m
            Dp[2] = dx * c, dy * c, rho * m
        values = np.array([r, math.atan2(dy, dx), math.atan2(dz, rho)])
        return values, Dp, np.array([sing_r, sing_axis, sing_axis])


__all__ = ["SphericalChart"]
