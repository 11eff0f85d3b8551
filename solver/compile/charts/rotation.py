"""The rotation chart: the orientation of f2 in f1 as a rotation vector,
free of the ZYX chart's singularity at beta = +-pi/2.

    z = (rx, ry, rz) = log(R1^T R2)                                  [rad]

the axis of R = R1^T R2 (in f1) times its angle theta = |z| in [0, pi] (the
principal branch: the matrix logarithm of SO(3), ``pin.log3``). With
omega = R1^T (omega2 - omega1) the angular velocity of f2 w.r.t. f1 in f1,
R' = [omega]x R, so

    z' = J_l^-1(z) omega                                             [rad/s]
    J_l^-1(z) = I - 1/2 [z]x + (1/theta^2 - cot(theta/2) / (2 theta)) [z]x^2

(the inverse of SO(3)'s left Jacobian; the coefficient is 1/12 + theta^2/720
+ ... near theta = 0 and 1/pi^2 at theta = pi: finite on the whole branch,
no singular point). D_p = 0: the position of f2 plays no part.

The branch cut is at theta = pi: there a rotation about n and one about -n
are the same, and z jumps from pi n to -pi n as R crosses it. z and J_Z are
exact on either side; the geometric law never differences z across the cut:
an equality on all three coordinates is tracked along the geodesic, with the
error log(R_d R^T) computed from the rotations (``control/laws/geodesic.py``),
its branch at pi kept continuous from tick to tick.

Targets are rotation vectors [rad] (axis times angle, in f1): e.g. a quarter
turn about f1's y axis, where ZYX beta = pi/2, is (0, pi/2, 0). A vector
longer than pi is accepted and means the same rotation as its principal one.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .base import Chart, register_chart, skew

SMALL_ANGLE = 1e-2
"""[rad] below this angle the coefficients of J_l and J_l^-1 are their Taylor series (exact to ~1e-16)"""


def so3_log(R: np.ndarray) -> np.ndarray:
    """The rotation vector of R [rad]: angle in [0, pi] times the unit axis (principal branch)."""
    return np.asarray(pin.log3(np.ascontiguousarray(R, dtype=float)), dtype=float).reshape(3)


def so3_exp(v: np.ndarray) -> np.ndarray:
    """The rotation matrix of the rotation vector v [rad] (Rodrigues)."""
    return np.asarray(pin.exp3(np.asarray(v, dtype=float).reshape(3)), dtype=float)


def left_jacobian_inverse(z: np.ndarray) -> np.ndarray:
    """J_l^-1(z): log(exp(d) exp(z)) = z + J_l^-1(z) d + O(d^2), i.e. z' = J_l^-1(z) omega when
    R = exp(z) moves with R' = [omega]x R (omega in the frame R is expressed in)."""
    theta = float(np.linalg.norm(z))
    S = skew(z)
    if theta < SMALL_ANGLE:
        t2 = theta * theta
        c2 = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        c2 = 1.0 / (theta * theta) - math.cos(theta / 2) / (2.0 * theta * math.sin(theta / 2))
    return np.eye(3) - 0.5 * S + c2 * (S @ S)


def left_jacobian(z: np.ndarray) -> np.ndarray:
    """J_l(z) = (J_l^-1(z))^-1: omega = J_l(z) z' for R = exp(z)."""
    theta = float(np.linalg.norm(z))
    S = skew(z)
    t2 = theta * theta
    if theta < SMALL_ANGLE:
        a, b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    else:
        a, b = (1.0 - math.cos(theta)) / t2, (theta - math.sin(theta)) / (t2 * theta)
    return np.eye(3) + a * S + b * (S @ S)


@register_chart
class RotationChart(Chart):
    name = "rotation"
    coords = ("rx", "ry", "rz")
    rotation = (0, 1, 2)
    """the indices in ``coords`` of the rotation vector (one rotation: an equality names all three)"""
    descriptions = {
        "rx": "rx: x component of the rotation vector log(R1^T R2) (axis times angle, in f1) [rad]",
        "ry": "ry: y component of the rotation vector log(R1^T R2) [rad]",
        "rz": "rz: z component of the rotation vector log(R1^T R2) [rad]",
    }

    def unit(self, coord: str) -> str:
        """'rad' for every coordinate (a rotation vector is not wrapped component-wise, so none is ``angular``)."""
        return "rad"

    def local(self, d, R):
        z = so3_log(R)
        return z, np.zeros((3, 3)), left_jacobian_inverse(z), False


__all__ = ["RotationChart", "left_jacobian", "left_jacobian_inverse", "so3_exp", "so3_log"]
