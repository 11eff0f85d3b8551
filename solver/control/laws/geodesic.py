"""Equality targets on a rotation vector (the ``rotation`` and ``pose6``
charts), tracked along the geodesic of SO(3) instead of the straight line
between two vectors.

With z = log(R) the chart's rotation vector (R = R1^T R2) and z_d the
target's, R_d = exp(z_d), the error is the rotation that takes R to R_d,
expressed in f1:

    e = log(R_d R^T)                                                  [rad]

(axis in f1 times the angle between R and R_d). The commanded angular
velocity of f2 w.r.t. f1, omega = omega_d + K_P e, turns R about the fixed
axis of e until e = 0: the geodesic, with a constant axis for a constant
target. In the chart's coordinates (z' = J_l^-1(z) omega, see
:mod:`taskspec.solver.compile.charts.rotation`) the rows ask

    first order   J_Z qdot  = J_l^-1(z) (omega_d + K_P e)                              [rad/s]
    second order  J_Z qddot = J_l^-1(z) J_l(z_d) zddot_d + K_D (zdot_d' - zdot)
                              + K_P J_l^-1(z) e - Jdot_Z qdot                        [rad/s^2]

with omega_d = J_l(z_d) zdot_d and zdot_d' = J_l^-1(z) omega_d (the target's
rate seen at z; exact for a constant target and for one about a fixed axis).
``err`` and ``err_z`` of the rows are -e = log(R R_d^T): |err| is the angle
to the target [rad].

The branch at pi: log gives an angle in [0, pi], and a rotation by pi + s
about n comes out as pi - s about -n. Where the error's angle was within
BRANCH_BAND of pi on the previous tick and is again, and its axis turned
round (e . e_prev < 0), the error is taken on the other branch, e - 2 pi e/|e|
(the same rotation, the previous axis, an angle above pi): the command keeps
its direction instead of flipping from tick to tick. Outside that band the
principal branch (the short way) is used.
"""

from __future__ import annotations

import math

import numpy as np

from ...compile.charts.rotation import left_jacobian, left_jacobian_inverse, so3_exp, so3_log

BRANCH_BAND = 0.1
"""[rad] how close to pi the error's angle must be (this tick and the previous) for its branch to be
kept continuous"""

ROTATION_COORDS = ("rx", "ry", "rz")


def continuous_branch(e: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
    """The rotation vector of the same rotation as ``e`` (principal, angle in [0, pi]) on the branch
    continuous with ``prev`` (the error of the previous tick, None at the first): ``e`` itself unless
    both angles are within BRANCH_BAND of pi and the axis turned round, then e - 2 pi e / |e|."""
    if prev is None:
        return e
    theta = float(np.linalg.norm(e))
    if theta > math.pi - BRANCH_BAND and float(np.linalg.norm(prev)) > math.pi - BRANCH_BAND \
            and float(e @ prev) < 0.0:
        return e * (1.0 - 2.0 * math.pi / theta)
    return e


def rotation_rows(c) -> list[int] | None:
    """The flat rows of rx, ry, rz (in that order) of an equality constraint on a chart with a
    rotation vector, if it constrains all three; else None (plain coordinates)."""
    if getattr(c.chart, "rotation", None) is None or not all(x in c.coords for x in ROTATION_COORDS):
        return None
    return [c.rows.start + c.coords.index(x) for x in ROTATION_COORDS]


class GeodesicRows:
    """The rotation-vector rows of the equality constraints of a geometric law: after the law
    wrote them as plain differences, :meth:`apply` writes them again as the geodesic (see the
    module docstring). ``items``: (constraint, its three rows)."""

    def __init__(self, items: list[tuple]):
        self.items = [(c, np.array(r, dtype=int)) for c, r in items]
        self.prev: list[np.ndarray | None] = [None] * len(items)

    def apply(self, out, z, ff, ff2, zdot, drift, order: int) -> None:
        """Rewrite err, err_z and rate of the rows: ``z`` the rows' values (model or measured),
        ``ff``/``ff2`` the targets' first and second derivatives, ``zdot``/``drift`` the
        second-order terms (J_Z qdot, Jdot_Z qdot; unused in first order)."""
        for k, (c, r) in enumerate(self.items):
            zr, zd = z[r], out.z_d[r]
            e = continuous_branch(so3_log(so3_exp(zd) @ so3_exp(zr).T), self.prev[k])
            self.prev[k] = e
            out.err[r] = out.err_z[r] = -e
            Jinv = left_jacobian_inverse(zr)
            fb = Jinv @ e
            f1 = ff[r]
            Jl_d = None
            if f1.any():
                Jl_d = left_jacobian(zd)
                f1 = Jinv @ (Jl_d @ f1)
            if order == 1:
                rate = c.gain * fb + f1
                if math.isfinite(c.max_rate):
                    rate = np.clip(rate, -c.max_rate, c.max_rate)
            else:
                f2 = ff2[r]
                if f2.any():
                    f2 = Jinv @ ((Jl_d if Jl_d is not None else left_jacobian(zd)) @ f2)
                rate = f2 + c.gain_d * (f1 - zdot[r]) + c.gain * fb - drift[r]
            out.rate[r] = rate


__all__ = ["BRANCH_BAND", "GeodesicRows", "continuous_branch", "rotation_rows"]
