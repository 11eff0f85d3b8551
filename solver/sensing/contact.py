"""The contacts of the simulated world: where the real surfaces are and what
they push back (paper VI: the compliance sits in the contact points).

Compliant, unilateral contact along each force row:

    F_true = k_real * max(0, sign * (z - offset))       [N]

and with a damping c_real [N s/m, N m s/rad] (``simulation.contacts.<name>.damping``,
default the model's ``force.damping``; paper IV remark (iii)), while in contact:

    pen    = sign * (z - offset) > 0                    [m]
    F_true = max(0, k_real pen + c_real pen')           [N]   (0 out of contact; never pulling)

with pen' = sign * J_Z qdot, the rate of the robot's motion into the surface
at the plant's state (the model's J_Z; a surface that moves with an object's
truth adds no damping of its own). c_real = 0 everywhere is the pure
stiffness, the same operations as without damping.

``k_real`` and ``offset`` (the real surface position along the coordinate)
come from ``simulation.contacts`` (default: the model's stiffness, offset 0),
``sign`` from the constraint's ``force.sign``, so the real world can differ
from the controller's model (robustness studies). z is the coordinate in the
real world: the model's, or the one displaced by an object's truth. A
contact may have an ``opening`` (a hole in a plate): over it there is no
surface, F_true = 0, and a peg pushed down by its force law falls in.

A compliant contact (kind 'compliant', :mod:`taskspec.solver.compile.compliance`) is rigid, with
the compliance in the tool's mount: its rows push together,

    F_true = K_c,real pen   while pen_1 > 0 and F_true,1 > 0 (the first coordinate is the contact's
                            normal: it pushes, never pulls), else 0

(K_c,real from the real mount, ``simulation.contacts.<name>.matrix``, at the real features' poses;
the surface offset moves the normal only; the face's other rows are bilateral while in contact:
the contact stays flush).

This is the one contact law of the project: every force row of every task
meets its surface here.
"""

from __future__ import annotations

import math

import numpy as np

from ..compile.task import CompiledTask


class Openings:
    """The holes in the real contact surfaces: for every force row with an
    opening (x_o, y_o, r) in f1, F_true = 0 while f2's origin, in f1's frame,
    is within r of (x_o, y_o) in f1's x-y plane."""

    def __init__(self, task: CompiledTask):
        self.items = [(c.force_slice, c.f1, c.f2, np.array(c.opening[:2]), c.opening[2])
                      for c in task.constraints if c.force_slice is not None and c.opening is not None]

    def apply(self, F: np.ndarray, R, p) -> np.ndarray:
        """Zero the force rows whose f2 is over their opening (R, p: the world
        poses of the features in the real world). In place."""
        for s, i1, i2, centre, r in self.items:
            d = R[i1].T @ (p[i2] - p[i1])
            if math.hypot(d[0] - centre[0], d[1] - centre[1]) < r:
                F[s] = 0.0
        return F


class Contacts:
    """Every force row's real surface: ``force(z, R, p)`` gives F_true."""

    def __init__(self, task: CompiledTask):
        m = task.n_force
        self.k_real = np.zeros(m)
        self.sign = np.zeros(m)
        self.offset = np.zeros(m)
        self.damping = np.zeros(m)
        rows = np.zeros(m, dtype=int)
        for c in task.constraints:
            if c.force_slice is None:
                continue
            s = c.force_slice
            self.k_real[s], self.sign[s], self.offset[s] = c.k_real, c.sign, c.offset
            if c.mount_real is not None:  # a compliant contact's offset is its normal's (the first row): a flush face
                self.offset[s.start + 1:s.stop] = 0.0
            if c.damping_real is not None:
                self.damping[s] = c.damping_real
            rows[s] = np.arange(c.rows.start, c.rows.stop)
        self.rows = rows
        self.mounts = [(c.force_slice, c.rows, c.f1, c.f2, c.mount_real) for c in task.constraints
                       if c.force_slice is not None and c.mount_real is not None]
        """the compliant contacts: (force rows, rows, f1, f2, the real mount)"""
        self.openings = Openings(task)
        self.damped = bool(np.any(self.damping > 0))
        """some real contact has damping: :meth:`force` needs the rows' rate zdot"""
        # contiguous rows (the usual case) as a slice: z[rows] is then a view, not a gathered copy
        self._z_rows = slice(int(rows[0]), int(rows[0]) + m) if m and np.array_equal(rows, np.arange(rows[0], rows[0] + m)) \
            else rows

    @property
    def empty(self) -> bool:
        return len(self.rows) == 0

    def force(self, z: np.ndarray, R=None, p=None, zdot: np.ndarray | None = None) -> np.ndarray:
        """[N] the real contact force of every force row at the coordinates z (all rows of the task)
        (R, p: the features' world poses, needed only by openings; zdot [m/s, rad/s]: J_Z qdot of all
        rows, needed only where a contact is damped)."""
        pen = self.sign * (z[self._z_rows] - self.offset)
        if self.damped and zdot is not None:
            F = np.where(pen > 0.0, np.maximum(self.k_real * pen + self.damping * self.sign * zdot[self._z_rows],
                                               0.0), 0.0)
        else:
            F = self.k_real * np.maximum(pen, 0.0)
        if self.openings.items:
            self.openings.apply(F, R, p)
        for fs, _, i1, i2, mount in self.mounts:
            pen_c = pen[fs]
            Fc = mount.stiffness(R[i1], p[i1], R[i2], p[i2]) @ pen_c if pen_c[0] > 0.0 else None
            F[fs] = Fc if Fc is not None and Fc[0] > 0.0 else 0.0  # a contact pushes, never pulls
        return F


__all__ = ["Contacts", "Openings"]
