"""The pose chart: x, y, z of f2's origin in f1 and the ZYX Euler angles of
f2's orientation in f1 (the paper's eq. 6). Format-1 task files mean this
chart when they name none.

    z = (x, y, z, alpha, beta, gamma),   R1^T R2 = Rz(alpha) Ry(beta) Rx(gamma)

    position rows  d/dt R1^T (p2 - p1) = R1^T (v2 - v1 + [p2 - p1]x omega1)   [m/s]
    angle rows     d/dt (alpha, beta, gamma) = E^-1 R1^T (omega2 - omega1)      [rad/s]

with E^-1 the inverse of the map from ZYX Euler rates to angular velocity
(see :mod:`taskspec.solver.compile.poses`), singular at beta = +-pi/2: there
1/cos(beta) is clamped at EULER_SINGULAR_COS and the rows are flagged.

Most tasks use only this chart, so its pair plan is written out by hand:
slices instead of index arrays where rows are contiguous, the constant R1^T
of a world-fixed f1 precomputed, E^-1 filled in place, no block that the
constraints do not need.
"""

from __future__ import annotations

import math

import numpy as np

from ..poses import EULER_SINGULAR_COS, euler_zyx
from .base import Chart, PairPlan, register_chart, skew


def _index(idx: list[int], full: int | None):
    """A slice for contiguous increasing indices (a view, no copy), else an array."""
    if idx and idx == list(range(idx[0], idx[0] + len(idx))):
        if full is not None and len(idx) == full:
            return slice(None)
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx, dtype=int)


class PosePlan(PairPlan):
    def __init__(self, chart, f1, f2, coords, rows, world1, world2, R, p):
        super().__init__(chart, f1, f2, coords, rows, world1, world2)
        pos = [int(c) for c in coords if c < 3]
        pos_rows = [int(r) for c, r in zip(coords, rows) if c < 3]
        ang = [int(c) - 3 for c in coords if c >= 3]
        ang_rows = [int(r) for c, r in zip(coords, rows) if c >= 3]
        self.pos = _index(pos, 3)
        self.pos_rows = _index(pos_rows, None)
        self.ang = _index(ang, 3)
        self.ang_rows = _index(ang_rows, None)
        self.has_pos, self.has_ang = bool(pos), bool(ang)
        self.ang_list = ang
        # a selection of the coordinates (a distance and two angles of one pair...): (row, coordinate)
        # pairs, one scalar write each (cheaper than a list or a gathered copy to an index array)
        self._pos_pairs = list(zip(pos_rows, pos))
        self._ang_pairs = list(zip(ang_rows, ang))
        # All three of a block, on contiguous rows (the usual 6D or 3D constraint): the products are
        # written straight into z and J_Z (np.dot(out=) on a row view: the same BLAS call as `@`, no
        # temporary, no copy, and less call overhead than the matmul ufunc) and no selection is applied.
        full = slice(None)
        self._pos_direct = isinstance(self.pos, slice) and self.pos == full and isinstance(self.pos_rows, slice)
        self._ang_all = isinstance(self.ang, slice) and self.ang == full
        self._ang_direct = self._ang_all and isinstance(self.ang_rows, slice)
        self._ang0 = self.ang_rows.start if self._ang_direct else None
        self._Jpos_view = isinstance(self.pos_rows, slice)
        self._Jang_view = isinstance(self.ang_rows, slice)
        self._Einv = np.zeros((3, 3))
        self._Einv[0, 2] = 1.0
        # the selected rows of E^-1, as a view made once when they are contiguous (E^-1 is filled in place)
        self._Einv_sel = self._Einv if self._ang_all else self._Einv[self.ang] if isinstance(self.ang, slice) else None
        self.refresh(R, p)
        # the usual 6D constraint to a world-fixed f1 (a frame held at, or moving about, a pose in the
        # world): every row direct. Its own evaluate, with the views of z and J_Z made once (see
        # _evaluate_fixed6): the same operations as evaluate's branches for this case
        self._fixed6_views = None
        if world1 and not world2 and self._pos_direct and self._ang_direct:
            self.evaluate = self._evaluate_fixed6
            self._d = np.empty(3)
            self._Einv_mv = memoryview(self._Einv).cast("B").cast("d")
            """scalar writes into E^-1 through its buffer: the same doubles, half a numpy setitem's cost"""

    def refresh(self, R, p) -> None:
        if self.world1:  # R1 is constant: precompute the pieces of R1^T
            self.R1t = R[self.f1].T.copy()
            self.R1t_pos = self.R1t[self.pos].copy()

    def _evaluate_fixed6(self, R, p, Jv, Jw, z, Jz) -> bool:
        """:meth:`evaluate` for world1, not world2, all six coordinates on contiguous rows: the same
        floating-point operations on the same operands (R1^T (p2 - p1) and R1^T J_v2 by np.dot into
        the row views, the angles and E^-1 from R1^T R2 as Python floats, E^-1 R1^T J_w2)."""
        v = self._fixed6_views
        if v is None or v[0] is not z or v[1] is not Jz:  # z, J_Z are kin's persistent arrays (others: made anew)
            pr, ar = self.pos_rows, self.ang_rows
            zs = memoryview(z) if z.dtype == np.float64 and z.ndim == 1 else z
            v = self._fixed6_views = (z, Jz, z[pr], Jz[pr], Jz[ar], zs, self._ang0)
        _, _, z_pos, J_pos, J_ang, zs, i = v
        f2 = self.f2
        dot = np.dot
        R1t = self.R1t
        dot(R1t, np.subtract(p[f2], p[self.f1], self._d), out=z_pos)
        dot(self.R1t_pos, Jv[f2], out=J_pos)
        (r00, _, _), (r10, _, _), (r20, r21, r22) = dot(R1t, R[f2]).tolist()
        zs[i], zs[i + 1], zs[i + 2], e, singular = _zyx_rates(r00, r10, r20, r21, r22)
        E = self._Einv_mv  # row-major (3, 3): [0, 0], [0, 1], [1, 0], [1, 1], [2, 0], [2, 1]
        E[0], E[1], E[3], E[4], E[6], E[7] = e
        dot(dot(self._Einv, R1t), Jw[f2], out=J_ang)
        return singular

    def evaluate(self, R, p, Jv, Jw, z, Jz) -> bool:
        # The arithmetic is exactly that of the plain expressions (same products, same operands, same
        # order): results are bit-identical; only temporaries, copies and index operations are saved.
        f1, f2 = self.f1, self.f2
        singular = False
        dot = np.dot
        R1t = self.R1t if self.world1 else R[f1].T
        if self.has_pos:
            d = p[f2] - p[f1]
            if self._pos_direct:
                dot(R1t, d, out=z[self.pos_rows])
            else:  # the whole product R1^T d, then the selected coordinates
                dz = dot(R1t, d).tolist()
                for r, k in self._pos_pairs:
                    z[r] = dz[k]
            if self.world1:
                if self._Jpos_view:
                    dot(self.R1t_pos, Jv[f2], out=Jz[self.pos_rows])
                else:
                    Jz[self.pos_rows] = dot(self.R1t_pos, Jv[f2])
            else:
                V = skew(d) @ Jw[f1] - Jv[f1]
                if not self.world2:
                    V += Jv[f2]
                Jz[self.pos_rows] = R1t[self.pos] @ V
        if self.has_ang:
            # euler_zyx on Python floats (one tolist instead of six numpy scalar reads; the same doubles)
            (r00, _, _), (r10, _, _), (r20, r21, r22) = dot(R1t, R[f2]).tolist()
            alpha, beta, gamma, e, singular = _zyx_rates(r00, r10, r20, r21, r22)
            if self._ang_direct:  # three scalar writes: cheaper than a slice from a tuple
                i = self._ang0
                z[i], z[i + 1], z[i + 2] = alpha, beta, gamma
            elif self._ang_all:
                z[self.ang_rows] = (alpha, beta, gamma)
            else:
                angles = (alpha, beta, gamma)
                for r, a in self._ang_pairs:
                    z[r] = angles[a]
            Einv = self._Einv
            Einv[0, 0], Einv[0, 1], Einv[1, 0], Einv[1, 1], Einv[2, 0], Einv[2, 1] = e
            if self.world1:
                W = Jw[f2]
            elif self.world2:
                W = -Jw[f1]
            else:
                W = Jw[f2] - Jw[f1]
            ER = dot(self._Einv_sel if self._Einv_sel is not None else Einv[self.ang], R1t)
            if self._Jang_view:
                dot(ER, W, out=Jz[self.ang_rows])
            else:
                Jz[self.ang_rows] = dot(ER, W)
        return singular


def _zyx_rates(r00: float, r10: float, r20: float, r21: float, r22: float):
    """From the entries r_ij of R = R1^T R2: its ZYX Euler angles (alpha, beta, gamma) [rad], the
    six entries of E^-1 that depend on them ((0,0), (0,1), (1,0), (1,1), (2,0), (2,1); omega in f1
    = E(alpha, beta) [alpha', beta', gamma']', the third column of E^-1 is constant), and whether
    beta is at the singularity +-90 deg (cos beta clamped to EULER_SINGULAR_COS there). On Python
    floats: six numpy scalar reads and writes cost more than the arithmetic."""
    alpha = math.atan2(r10, r00)
    beta = math.atan2(-r20, math.hypot(r00, r10))
    gamma = math.atan2(r21, r22)
    ca, sa, cb = math.cos(alpha), math.sin(alpha), math.cos(beta)
    singular = False
    if abs(cb) < EULER_SINGULAR_COS:
        singular = True
        cb = math.copysign(EULER_SINGULAR_COS, cb if cb != 0 else 1.0)
    tb = math.sin(beta) / cb
    return alpha, beta, gamma, (ca * tb, sa * tb, -sa, ca, ca / cb, sa / cb), singular


@register_chart
class PoseChart(Chart):
    name = "pose"
    coords = ("x", "y", "z", "alpha", "beta", "gamma")
    angular = frozenset({"alpha", "beta", "gamma"})
    descriptions = {
        "x": "x: position of f2's origin along f1's x axis",
        "y": "y: position of f2's origin along f1's y axis",
        "z": "z: distance along f1's z axis (position of f2's origin)",
        "alpha": "alpha: ZYX Euler angle about z (yaw of f2 in f1)",
        "beta": "beta: ZYX Euler angle about the new y (pitch; singular at +-90 deg)",
        "gamma": "gamma: ZYX Euler angle about the new x (roll)",
    }

    def local(self, d, R):
        alpha, beta, gamma = euler_zyx(R)
        ca, sa, cb = math.cos(alpha), math.sin(alpha), math.cos(beta)
        singular = abs(cb) < EULER_SINGULAR_COS
        if singular:
            cb = math.copysign(EULER_SINGULAR_COS, cb if cb != 0 else 1.0)
        tb = math.sin(beta) / cb
        Einv = np.array([[ca * tb, sa * tb, 1.0], [-sa, ca, 0.0], [ca / cb, sa / cb, 0.0]])
        Dp = np.zeros((6, 3))
        Dp[:3] = np.eye(3)
        Dw = np.zeros((6, 3))
        Dw[3:] = Einv
        return np.array([*d, alpha, beta, gamma]), Dp, Dw, singular

    def plan(self, f1, f2, coords, rows, *, world1, world2, R, p):
        return PosePlan(self, f1, f2, coords, rows, world1, world2, R, p)
