"""Poses and ZYX Euler angles (the paper's eq. (6)).

Conventions: ``R = Rz(alpha) Ry(beta) Rx(gamma)``; the angular velocity
expressed in the reference frame is ``omega = E(alpha, beta) [alpha', beta', gamma']``
with

    E = [[0, -sin a, cos a cos b],
         [0,  cos a, sin a cos b],
         [1,  0,     -sin b     ]],

singular at cos(beta) = 0, and its inverse

    E^-1 = [[cos a tan b,  sin a tan b, 1],
            [-sin a,       cos a,       0],
            [cos a / cos b, sin a / cos b, 0]]. Quaternions in task files are xyzw (Pinocchio's
order); viser uses wxyz, converted at the GUI boundary only.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..spec.geometry import Pose

EULER_SINGULAR_COS = 1e-3
"""|cos(beta)| below which 1/cos(beta) in E^-1 is clamped and a singularity is reported."""


def pose_to_se3(pose: Pose) -> pin.SE3:
    """A task file's pose as a Pinocchio SE3 (rotation from rpy or the quaternion, translation xyz [m])."""
    if pose.quat_xyzw is not None:
        x, y, z, w = pose.quat_xyzw
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    elif pose.rpy is not None:
        R = pin.rpy.rpyToMatrix(*pose.rpy)
    else:
        R = np.eye(3)
    return pin.SE3(R, np.array(pose.xyz, dtype=float))


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """(alpha, beta, gamma) with R = Rz(alpha) Ry(beta) Rx(gamma); beta in [-pi/2, pi/2]."""
    alpha = math.atan2(R[1, 0], R[0, 0])
    beta = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    gamma = math.atan2(R[2, 1], R[2, 2])
    return alpha, beta, gamma


def wrap_angle(a):
    """Map to (-pi, pi]: errors on angles take the short way round."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
