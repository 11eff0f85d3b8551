"""Poses and ZYX Euler angles (the paper's eq. (6)).

Conventions: ``R = Rz(alpha) Ry(beta) Rx(gamma)``; the angular velocity
expressed in the reference frame is ``omega = E(alpha, beta) [alpha', beta', gamma']``
with

    E = [[0, -sin a, cos a cos b],
         [0,  cos a, sin a cos b],
         [1,  0,     -sin b     ]],

singular at cos(beta) = 0. Quaternions in task files are xyzw (Pinocchio's
order); viser uses wxyz, converted at the GUI boundary only.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .spec import Pose

EULER_SINGULAR_COS = 1e-3
"""|cos(beta)| below which the Euler rates are clamped and a singularity is reported."""


def pose_to_se3(pose: Pose) -> pin.SE3:
    if pose.quat_xyzw is not None:
        x, y, z, w = pose.quat_xyzw
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    elif pose.rpy is not None:
        R = pin.rpy.rpyToMatrix(*pose.rpy)
    else:
        R = np.eye(3)
    return pin.SE3(R, np.array(pose.xyz, dtype=float))


def se3_to_pose(M: pin.SE3, *, like: Pose | None = None) -> Pose:
    """The pose of M, written in the rotation form of ``like`` (rpy by default)."""
    xyz = tuple(float(v) for v in M.translation)
    if like is not None and like.quat_xyzw is not None:
        q = pin.Quaternion(M.rotation).normalized()
        return Pose(xyz=xyz, quat_xyzw=(float(q.x), float(q.y), float(q.z), float(q.w)))
    rpy = tuple(float(v) for v in pin.rpy.matrixToRpy(M.rotation))
    if like is not None and like.rpy is None and np.allclose(rpy, 0.0, atol=1e-15):
        return Pose(xyz=xyz)
    return Pose(xyz=xyz, rpy=rpy)


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """(alpha, beta, gamma) with R = Rz(alpha) Ry(beta) Rx(gamma); beta in [-pi/2, pi/2]."""
    alpha = math.atan2(R[1, 0], R[0, 0])
    beta = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    gamma = math.atan2(R[2, 1], R[2, 2])
    return alpha, beta, gamma


def euler_rate_map(alpha: float, beta: float) -> tuple[np.ndarray, bool]:
    """E^-1: omega (in the reference frame) -> [alpha', beta', gamma'].

    Returns (3x3, singular). Near cos(beta) = 0 the 1/cos(beta) factor is
    clamped so the rows stay bounded; the caller reports the singularity."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    singular = abs(cb) < EULER_SINGULAR_COS
    if singular:
        cb = math.copysign(EULER_SINGULAR_COS, cb if cb != 0 else 1.0)
    tb = sb / cb
    return (
        np.array(
            [
                [ca * tb, sa * tb, 1.0],
                [-sa, ca, 0.0],
                [ca / cb, sa / cb, 0.0],
            ]
        ),
        singular,
    )


def wrap_angle(a):
    """Map to (-pi, pi]: errors on angles take the short way round."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
