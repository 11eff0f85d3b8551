"""The simulated truth: where the real surfaces are and what they push back.

Compliant, unilateral contact along each force row (paper VI: the compliance
sits in the contact points):

    F_true = k_real * max(0, sign * (z - offset))       [N]

with ``k_real`` and ``offset`` (the real surface position along the
coordinate) from ``simulation.contacts``, so the real environment can differ
from the controller's model (robustness studies). A contact may have an
``opening`` (a hole in a plate): over it there is no surface, F_true = 0, and
a peg pushed down by its force law falls in. A task with sensing
(object truths, sensors, estimators) uses the environment stage of
:mod:`taskspec.solver.tick.sensing_stages` instead, with z from the real world.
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
        poses of the features, real ones in a task with sensing). In place."""
        for s, i1, i2, centre, r in self.items:
            d = R[i1].T @ (p[i2] - p[i1])
            if math.hypot(d[0] - centre[0], d[1] - centre[1]) < r:
                F[s] = 0.0
        return F


class Environment:
    def __init__(self, task: CompiledTask):
        m = task.n_force
        self.k_real = np.zeros(m)
        self.sign = np.zeros(m)
        self.offset = np.zeros(m)
        self.rows = np.zeros(m, dtype=int)
        for c in task.constraints:
            if c.force_slice is None:
                continue
            s = c.force_slice
            self.k_real[s] = c.k_real
            self.sign[s] = np.sign(c.stiffness)
            self.offset[s] = c.offset
            self.rows[s] = np.arange(c.rows.start, c.rows.stop)
        self.openings = Openings(task)
        r = self.rows
        # contiguous rows (the usual case) as a slice: z[rows] is then a view, not a gathered copy
        self._z_rows = slice(int(r[0]), int(r[0]) + m) if m and np.array_equal(r, np.arange(r[0], r[0] + m)) else r

    @property
    def empty(self) -> bool:
        return len(self.rows) == 0

    def true_force(self, z: np.ndarray, R=None, p=None) -> np.ndarray:
        """[N] the real contact force of every force row at the coordinates z
        (R, p: the features' world poses, needed only by openings)."""
        pen = self.sign * (z[self._z_rows] - self.offset)
        F = self.k_real * np.maximum(pen, 0.0)
        if self.openings.items:
            self.openings.apply(F, R, p)
        return F
