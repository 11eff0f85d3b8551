"""Feature frames and the constraint Jacobian J_Z (paper II, eqs. 3-6).

Kinematics is evaluated once per tick with ``pin.computeJointJacobians``,
which fills ``data.oMi`` and ``data.J``: the joint Jacobians expressed in
the world frame, i.e. for every joint column the twist (v_O, omega) with v_O
the velocity of the body point at the world origin. A point p of a body then
moves with ``v_p = v_O - [p]x omega``.

For a constraint between f1 and f2 the twist closure (4) gives, with the
relative twist of f2 w.r.t. f1 expressed in f1:

    position rows  d/dt R1^T (p2 - p1) = R1^T (v2 - v1 + [p2 - p1]x omega1)
    angle rows     d/dt (alpha, beta, gamma) = E^-1 R1^T (omega2 - omega1)

where v_i is the velocity of f_i's origin, omega_i the angular velocity of its
body, and E maps ZYX Euler rates to angular velocity (see :mod:`poses`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .compile import CompiledTask
from .poses import EULER_SINGULAR_COS, euler_rate_map


def skew(p: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


class Kinematics:
    """Per-tick kinematic quantities of every feature and constraint.

    After :meth:`update`: ``R[i], p[i]`` world pose of feature i,
    ``Jv[i], Jw[i]`` (3 x nv) linear velocity of its origin and angular
    velocity; ``z`` (n_rows) constrained coordinates; ``J`` (n_rows x nv)
    the stacked J_Z; ``singular`` True if some Euler row is near its
    singularity."""

    def __init__(self, task: CompiledTask):
        self.task = task
        self.model = task.model
        self.data = task.model.createData()
        nf, nv = len(task.features), task.model.nv
        self.R = np.zeros((nf, 3, 3))
        self.p = np.zeros((nf, 3))
        self.Jv = np.zeros((nf, 3, nv))
        self.Jw = np.zeros((nf, 3, nv))
        self.z = np.zeros(task.n_rows)
        self.J = np.zeros((task.n_rows, nv))
        self.singular = False
        self._world = [f.mask is None for f in task.features]
        for i, f in enumerate(task.features):
            if f.mask is None:
                self.R[i] = f.R_off
                self.p[i] = f.p_off
        # Rows are grouped by feature pair, so that constraints on the same
        # (f1, f2) (e.g. a distance and two angles) share one evaluation.
        pairs: dict[tuple[int, int], tuple[list[int], list[int], list[int], list[int]]] = {}
        for c in task.constraints:
            pos, pos_rows, ang, ang_rows = pairs.setdefault((c.f1, c.f2), ([], [], [], []))
            for j, s in enumerate(c.sel):
                if s < 3:
                    pos.append(int(s))
                    pos_rows.append(c.rows.start + j)
                else:
                    ang.append(int(s) - 3)
                    ang_rows.append(c.rows.start + j)
        self._plan = [
            (f1, f2, np.array(pos, dtype=int), np.array(ang, dtype=int), np.array(pr, dtype=int),
             np.array(ar, dtype=int), self._world[f1], self._world[f2])
            for (f1, f2), (pos, pr, ang, ar) in pairs.items()
        ]
        # Features whose joint is moved by every velocity coordinate need no mask.
        self._robot_features = [
            (i, f.joint, f.R_off, f.p_off, None if f.mask.all() else f.mask)
            for i, f in enumerate(task.features) if f.mask is not None
        ]

    def update(self, q: np.ndarray) -> None:
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        J = data.J
        Jlin, Jang = J[:3], J[3:]
        for i, joint, R_off, p_off, mask in self._robot_features:
            M = data.oMi[joint]
            Rj = M.rotation
            p = Rj @ p_off + M.translation
            self.R[i] = Rj @ R_off
            self.p[i] = p
            if mask is None:
                Jw = Jang
                self.Jv[i] = Jlin - skew(p) @ Jw
            else:
                Jw = Jang * mask
                self.Jv[i] = Jlin * mask - skew(p) @ Jw
            self.Jw[i] = Jw
        self._constraints()

    def _constraints(self) -> None:
        R, p, Jv, Jw = self.R, self.p, self.Jv, self.Jw
        z, Jz = self.z, self.J
        singular = False
        for f1, f2, pos, ang, pos_rows, ang_rows, w1, w2 in self._plan:
            R1t = R[f1].T
            if len(pos):
                d = p[f2] - p[f1]
                z[pos_rows] = (R1t @ d)[pos]
                if w1:
                    V = Jv[f2]
                elif w2:
                    V = -Jv[f1] + skew(d) @ Jw[f1]
                else:
                    V = Jv[f2] - Jv[f1] + skew(d) @ Jw[f1]
                Jz[pos_rows] = R1t[pos] @ V
            if len(ang):
                Rrel = R1t @ R[f2]
                alpha = math.atan2(Rrel[1, 0], Rrel[0, 0])
                beta = math.atan2(-Rrel[2, 0], math.hypot(Rrel[0, 0], Rrel[1, 0]))
                gamma = math.atan2(Rrel[2, 1], Rrel[2, 2])
                angles = (alpha, beta, gamma)
                z[ang_rows] = [angles[a] for a in ang]
                Einv, sing = euler_rate_map(alpha, beta)
                singular |= sing
                if w1:
                    W = Jw[f2]
                elif w2:
                    W = -Jw[f1]
                else:
                    W = Jw[f2] - Jw[f1]
                Jz[ang_rows] = (Einv[ang] @ R1t) @ W
        self.singular = singular


def relative_coordinates(task: CompiledTask, kin: Kinematics, c_index: int) -> np.ndarray:
    """All six coordinates (x, y, z, alpha, beta, gamma) of f2 in f1 for one
    constraint (for display; the tick computes only the selected ones)."""
    c = task.constraints[c_index]
    R1t = kin.R[c.f1].T
    d = R1t @ (kin.p[c.f2] - kin.p[c.f1])
    Rrel = R1t @ kin.R[c.f2]
    alpha = math.atan2(Rrel[1, 0], Rrel[0, 0])
    beta = math.atan2(-Rrel[2, 0], math.hypot(Rrel[0, 0], Rrel[1, 0]))
    gamma = math.atan2(Rrel[2, 1], Rrel[2, 2])
    return np.array([d[0], d[1], d[2], alpha, beta, gamma])


__all__ = ["Kinematics", "relative_coordinates", "skew", "EULER_SINGULAR_COS"]
