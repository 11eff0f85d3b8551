"""The pose6 chart: the pose chart's position and the rotation chart's
rotation vector, without the ZYX singularity at beta = +-pi/2.

    z = (x, y, z, rx, ry, rz) = (R1^T (p2 - p1), log(R1^T R2))      [m, rad]

    position rows  d/dt R1^T (p2 - p1) = R1^T (v2 - v1 + [p2 - p1]x omega1)   [m/s]
    rotation rows  d/dt log(R1^T R2)   = J_l^-1(rx, ry, rz) R1^T (omega2 - omega1)   [rad/s]

(see :mod:`.rotation` for J_l^-1 and the branch cut at an angle of pi). An
equality on all of rx, ry, rz is tracked along the geodesic; x, y, z like
the pose chart's.
"""

from __future__ import annotations

import numpy as np

from .base import Chart, register_chart
from .rotation import left_jacobian_inverse, so3_log


@register_chart
class Pose6Chart(Chart):
    name = "pose6"
    coords = ("x", "y", "z", "rx", "ry", "rz")
    rotation = (3, 4, 5)
    """the indices in ``coords`` of the rotation vector (one rotation: an equality names all three)"""
    descriptions = {
        "x": "x: position of f2's origin along f1's x axis",
        "y": "y: position of f2's origin along f1's y axis",
        "z": "z: position of f2's origin along f1's z axis",
        "rx": "rx: x component of the rotation vector log(R1^T R2) (axis times angle, in f1) [rad]",
        "ry": "ry: y component of the rotation vector log(R1^T R2) [rad]",
        "rz": "rz: z component of the rotation vector log(R1^T R2) [rad]",
    }

    def unit(self, coord: str) -> str:
        """'m' for x y z, 'rad' for rx ry rz (not ``angular``: a rotation vector is not wrapped component-wise)."""
        return "rad" if coord in ("rx", "ry", "rz") else "m"

    def local(self, d, R):
        r = so3_log(R)
        Dp = np.zeros((6, 3))
        Dp[:3] = np.eye(3)
        Dw = np.zeros((6, 3))
        Dw[3:] = left_jacobian_inverse(r)
        return np.concatenate([d, r]), Dp, Dw, False


__all__ = ["Pose6Chart"]
