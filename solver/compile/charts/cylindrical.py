"""The cylindrical chart: f2's origin in cylindrical coordinates about f1's
z axis. With d = R1^T (p2 - p1) = (dx, dy, dz), f2's origin in f1:

    r     = hypot(dx, dy)      distance to f1's z axis                    [m]
    theta = atan2(dy, dx)      angle about f1's z axis from its x axis    [rad], in [-pi, pi]
    z     = dz                 height along f1's z axis                   [m]

None depends on the orientation of f2 (D_w = 0); their rates are

    r'     = (dx dx' + dy dy') / r
    theta' = (dx dy' - dy dx') / r^2
    z'     = dz'

with d' = R1^T (v2 - v1 + [p2 - p1]x omega1) (see :mod:`taskspec.solver.compile.charts`).

Singular at r = 0 (f2's origin on f1's z axis): theta is undefined (its
value there is atan2(0, 0) = 0) and r not differentiable. Below
SINGULAR_EPS both rows are flagged; the r row uses the direction
(dx, dy) / max(r, eps) (zero exactly on the axis) and the theta row is
zero, so z and J stay finite. ``z`` is never singular, and a pair is
flagged only if a constrained coordinate is singular.
"""

from __future__ import annotations

import math

import numpy as np

from .base import register_chart, safe_radius
from .distance import PositionChart


@register_chart
class CylindricalChart(PositionChart):
    name = "cylindrical"
    coords = ("r", "theta", "z")
    angular = frozenset({"theta"})
    descriptions = {
        "r": "r: distance from f2's origin to f1's z axis [m] (singular at 0)",
        "theta": "theta: angle of f2's origin about f1's z axis, from f1's x axis [rad] (undefined at r = 0)",
        "z": "z: height of f2's origin along f1's z axis [m]",
    }

    def position_local(self, d):
        dx, dy, dz = float(d[0]), float(d[1]), float(d[2])
        rho = math.hypot(dx, dy)
        rhos, sing = safe_radius(rho)
        Dp = np.zeros((3, 3))
        Dp[0, 0], Dp[0, 1] = dx / rhos, dy / rhos
        if not sing:
            k = 1.0 / (rho * rho)
            Dp[1, 0], Dp[1, 1] = -dy * k, dx * k
        Dp[2, 2] = 1.0
        return np.array([rho, math.atan2(dy, dx), dz]), Dp, np.array([sing, sing, False])


__all__ = ["CylindricalChart"]
