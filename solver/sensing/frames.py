"""Uncertainty coordinates of a pose and their twists (IJRR 2007, Sec. 3).

An object's real (or estimated) pose is its modelled pose displaced in its
own frame by

    Delta(chi) = (R_rpy(roll, pitch, yaw), (x, y, z)),    R_rpy = Rz(yaw) Ry(pitch) Rx(roll)

with chi = (x, y, z, roll, pitch, yaw) [m, rad]. If A = (R_A, p_A) is the
modelled frame (world) and B = A * Delta(chi) the displaced one, a rate chi'
moves B with the world twist

    v_B   = R_A (x', y', z')                                  [m/s]
    w     = R_A E_rpy(roll, pitch, yaw) (roll', pitch', yaw')  [rad/s]

where E_rpy maps roll-pitch-yaw rates to the angular velocity in A:
E_rpy = [Rz Ry e_x, Rz e_y, e_z] (the columns of the ZYX map E of
:mod:`taskspec.solver.compile.poses`, in reverse order). A point x carried by B
moves with v_B + w x (x - p_B): that is the "twist closure" of the
uncertainty coordinates, the same one that gives J_Z from joint rates.
"""

from __future__ import annotations

import math

import numpy as np

POSE_INDEX = {"x": 0, "y": 1, "z": 2, "roll": 3, "pitch": 4, "yaw": 5}


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_rpy(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll), pitch in [-pi/2, pi/2]."""
    return np.array([math.atan2(R[2, 1], R[2, 2]), math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0])),
                     math.atan2(R[1, 0], R[0, 0])])


def delta(chi6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of Delta(chi) for chi = (x, y, z, roll, pitch, yaw)."""
    return rpy_matrix(chi6[3], chi6[4], chi6[5]), np.array(chi6[:3], dtype=float)


def rpy_rate_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """E_rpy: angular velocity (in the undisplaced frame A) = E_rpy @ (roll', pitch', yaw')."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cy * cp, -sy, 0.0],
                     [sy * cp, cy, 0.0],
                     [-sp, 0.0, 1.0]])


def displacement_twist(R_A: np.ndarray, chi6: np.ndarray, coords: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(V, W), each 3 x len(coords): world velocity of B's origin and angular
    velocity of B per unit rate of each pose coordinate in ``coords``
    (indices into x y z roll pitch yaw)."""
    E = R_A @ rpy_rate_matrix(chi6[3], chi6[4], chi6[5])
    V = np.zeros((3, len(coords)))
    W = np.zeros((3, len(coords)))
    for k, c in enumerate(coords):
        if c < 3:
            V[:, k] = R_A[:, c]
        else:
            W[:, k] = E[:, c - 3]
    return V, W


def as_index(idx) -> slice | np.ndarray:
    """A slice for contiguous increasing indices (indexing with it is a view and cheap), else an array."""
    idx = [int(i) for i in idx]
    if idx and idx == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx, dtype=int)


def cross_columns(W: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Column-wise W[:, k] x r (3 x k) = -[r]x W."""
    return np.array([[0.0, r[2], -r[1]], [-r[2], 0.0, r[0]], [r[1], -r[0], 0.0]]) @ W


__all__ = ["POSE_INDEX", "as_index", "cross_columns", "delta", "displacement_twist", "matrix_rpy", "rpy_matrix",
           "rpy_rate_matrix"]
