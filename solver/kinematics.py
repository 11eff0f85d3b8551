"""Feature frames and the constraint Jacobian J_Z (paper II, eqs. 3-6).

Kinematics is evaluated once per tick with ``pin.computeJointJacobians``;
every robot-attached feature is an OP frame of the compiled model, whose
placement and LOCAL_WORLD_ALIGNED Jacobian (velocity of the frame's origin and
angular velocity, world axes; zero columns outside the support of its joint,
which is what makes features on intermediate links, paper II.D, work) come
from one Pinocchio call each.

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
from .poses import EULER_SINGULAR_COS, euler_zyx


def skew(p: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


class _Pair:
    """The rows of every constraint on one feature pair (f1, f2), with what
    can be decided once: which blocks are needed, and slices instead of index
    arrays where the rows are contiguous and in order."""

    def __init__(self, f1, f2, pos, pos_rows, ang, ang_rows, world1, world2, R1):
        self.f1, self.f2, self.world1, self.world2 = f1, f2, world1, world2
        self.pos = _index(pos, 3)
        self.pos_rows = _index(pos_rows, None)
        self.ang = _index(ang, 3)
        self.ang_rows = _index(ang_rows, None)
        self.has_pos, self.has_ang = bool(len(pos)), bool(len(ang))
        self.ang_list = list(ang)
        if world1:  # R1 is constant: precompute the pieces of R1^T
            self.R1t = R1.T.copy()
            self.R1t_pos = self.R1t[self.pos].copy()


def _index(idx: list[int], full: int | None):
    """A slice for contiguous increasing indices (a view, no copy), else an array."""
    if idx and idx == list(range(idx[0], idx[0] + len(idx))):
        if full is not None and len(idx) == full:
            return slice(None)
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx, dtype=int)


class Kinematics:
    """Per-tick kinematic quantities of every feature and constraint.

    After :meth:`update`: ``R[i], p[i]`` world pose of feature i,
    ``Jv[i], Jw[i]`` (3 x nv) linear velocity of its origin and angular
    velocity (zero for world-fixed features); ``z`` (n_rows) constrained
    coordinates; ``J`` (n_rows x nv) the stacked J_Z; ``singular`` True if
    some Euler row is near its singularity.

    Robot-attached features are OP frames of the compiled model, so each
    costs two Pinocchio calls (``updateFramePlacement``, ``getFrameJacobian``
    in LOCAL_WORLD_ALIGNED: the velocity of the frame origin and the angular
    velocity, both in world axes) after one ``computeJointJacobians``."""

    def __init__(self, task: CompiledTask):
        self.task = task
        self.model = task.model
        self.data = task.model.createData()
        nv = task.model.nv
        self.z = np.zeros(task.n_rows)
        self.J = np.zeros((task.n_rows, nv))
        self.singular = False
        zero = np.zeros((3, nv))
        self.R = [f.R_off.copy() for f in task.features]
        self.p = [f.p_off.copy() for f in task.features]
        self.Jv = [zero for _ in task.features]
        self.Jw = [zero for _ in task.features]
        self._robot = [(i, f.frame_id) for i, f in enumerate(task.features) if f.frame_id is not None]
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
        world = [f.frame_id is None for f in task.features]
        self._pairs = [
            _Pair(f1, f2, pos, pr, ang, ar, world[f1], world[f2], task.features[f1].R_off)
            for (f1, f2), (pos, pr, ang, ar) in pairs.items()
        ]
        self._Einv = np.zeros((3, 3))
        self._Einv[0, 2] = 1.0

    def update(self, q: np.ndarray) -> None:
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        lwa = pin.LOCAL_WORLD_ALIGNED
        R, p, Jv, Jw = self.R, self.p, self.Jv, self.Jw
        for i, fid in self._robot:
            M = pin.updateFramePlacement(model, data, fid)
            R[i] = M.rotation
            p[i] = M.translation
            J6 = pin.getFrameJacobian(model, data, fid, lwa)
            Jv[i] = J6[:3]
            Jw[i] = J6[3:]
        self._constraints()

    def _constraints(self) -> None:
        R, p, Jv, Jw = self.R, self.p, self.Jv, self.Jw
        z, Jz = self.z, self.J
        Einv = self._Einv
        singular = False
        for pr in self._pairs:
            f1, f2 = pr.f1, pr.f2
            R1t = pr.R1t if pr.world1 else R[f1].T
            if pr.has_pos:
                d = p[f2] - p[f1]
                z[pr.pos_rows] = (R1t @ d)[pr.pos]
                if pr.world1:
                    Jz[pr.pos_rows] = pr.R1t_pos @ Jv[f2]
                else:
                    V = skew(d) @ Jw[f1] - Jv[f1]
                    if not pr.world2:
                        V += Jv[f2]
                    Jz[pr.pos_rows] = R1t[pr.pos] @ V
            if pr.has_ang:
                angles = euler_zyx(R1t @ R[f2])
                alpha, beta = angles[0], angles[1]
                z[pr.ang_rows] = [angles[a] for a in pr.ang_list]
                # E^-1 (see solver.poses), written in place
                ca, sa, cb = math.cos(alpha), math.sin(alpha), math.cos(beta)
                if abs(cb) < EULER_SINGULAR_COS:
                    singular = True
                    cb = math.copysign(EULER_SINGULAR_COS, cb if cb != 0 else 1.0)
                tb = math.sin(beta) / cb
                Einv[0, 0], Einv[0, 1] = ca * tb, sa * tb
                Einv[1, 0], Einv[1, 1] = -sa, ca
                Einv[2, 0], Einv[2, 1] = ca / cb, sa / cb
                if pr.world1:
                    W = Jw[f2]
                elif pr.world2:
                    W = -Jw[f1]
                else:
                    W = Jw[f2] - Jw[f1]
                Jz[pr.ang_rows] = (Einv[pr.ang] @ R1t) @ W
        self.singular = singular


def relative_coordinates(task: CompiledTask, kin: Kinematics, c_index: int) -> np.ndarray:
    """All six coordinates (x, y, z, alpha, beta, gamma) of f2 in f1 for one
    constraint (for display; the tick computes only the selected ones)."""
    c = task.constraints[c_index]
    R1t = kin.R[c.f1].T
    return np.array([*(R1t @ (kin.p[c.f2] - kin.p[c.f1])), *euler_zyx(R1t @ kin.R[c.f2])])


__all__ = ["Kinematics", "relative_coordinates", "skew", "EULER_SINGULAR_COS"]
