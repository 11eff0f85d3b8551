"""Collision constraints: d >= d_safe between two bodies, as the velocity damper

    first order    d'  >= -xi (d - d_hold) / (d_influence - d_hold)                       [m/s]
    second order   d'' >= K_D (d'_min - d') - Jdot_d qdot,  d'_min the first-order bound   [m/s^2]

with d_hold = d_safe + min(2 mm, (d_influence - d_safe) / 4) (:data:`HOLD_MARGIN`), on each row whose
pair is within d_influence (the rows the collision distances filled:
:mod:`taskspec.solver.control.distances`); a row without a pair there has no bound. At d = d_safe the
bodies may not approach at all, at d_influence they may at xi; below d_safe the bound pushes them
apart at the same rate. ``collision.hard``: the rows are hard rows of every priority level (like the
torque limits: never relaxed, no level may trade them) instead of inequalities of their own level.

The task file names bodies in f1 and f2 (a robot, a robot link, an object with a shape:
:mod:`taskspec.solver.compile.collision`); the settings are ``collision`` (``d_safe``,
``d_influence`` [m], ``xi`` [m/s], ``rows``, ``hard``).
"""

from __future__ import annotations

import numpy as np

from ...spec.errors import Issue
from ...spec.task import CollisionSpec
from ..hierarchy import HardRows
from .base import Law, register_law


HOLD_MARGIN = 0.002
"""[m] the damper's rest point lies this far above d_safe (at most a quarter of the band): the closest
points of two polytopes can jump along a face in one tick (a link's edge turning against a box's face),
and the distance with them; the margin keeps such a jump above d_safe (obstacle_reach: 0.6 mm at 5 ms)"""

FREE = 1e3
"""[m/s, m/s^2] the bound of a row without a pair within d_influence (its J is zero: 0 >= -FREE always
holds; a finite number, so a QP solver is not handed an infinite row)"""


@register_law
class CollisionLaw(Law):
    kind = "collision"
    bodies = True
    """f1 and f2 name bodies (robots, links, objects), not features"""

    @classmethod
    def check(cls, c, path):
        issues = super().check(c, path)
        if list(c.coords) != ["d"]:
            issues.append(Issue(f"{path}.coords", f"a collision constraint has one coordinate, 'd' (the distance), "
                                                  f"got {list(c.coords)}"))
        if c.relation != ">=":
            issues.append(Issue(f"{path}.relation", f"a collision constraint is d >= d_safe: relation '>=', "
                                                    f"got '{c.relation}'"))
        for key in ("target", "lower", "upper"):
            if getattr(c, key) is not None:
                issues.append(Issue(f"{path}.{key}", f"a collision constraint takes no {key}: its bound is "
                                                     f"collision.d_safe"))
        if c.measured_by is not None:
            issues.append(Issue(f"{path}.measured_by", "a collision constraint's distance is the model's (coal)"))
        if isinstance(c.weight, list) and len(c.weight) != 1:
            issues.append(Issue(f"{path}.weight", "a collision constraint takes one weight for all its rows"))
        issues.extend(check_settings(c.collision or CollisionSpec(), f"{path}.collision"))
        for key in ("f1", "f2"):
            if not getattr(c, key):
                issues.append(Issue(f"{path}.{key}", "name a body: '<robot>', '<robot>/<link>' or an object"))
        return issues

    def __init__(self, task, constraints, out):
        super().__init__(task, constraints, out)
        settings = {c.name: c.collision or CollisionSpec() for c in task.spec.constraints if c.kind == self.kind}
        for r in task.spec.robots:  # the implied self-collision constraints
            if r.self_collision is not False:
                settings.setdefault(f"{r.name}_self_collision",
                                    r.self_collision if isinstance(r.self_collision, CollisionSpec) else CollisionSpec())
        rows, ds, di, xi, hard, kd = [], [], [], [], [], []
        for c in constraints:
            s = settings[c.name]
            k = c.rows.stop - c.rows.start
            rows.extend(range(c.rows.start, c.rows.stop))
            ds += [s.d_safe] * k
            di += [s.d_influence] * k
            xi += [s.xi] * k
            hard += [s.hard] * k
            kd += [c.gain_d] * k
        self._rows = np.array(rows, dtype=int)
        self._ds, self._di, self._xi = np.array(ds), np.array(di), np.array(xi)
        band = self._di - self._ds
        self._hold = self._ds + np.minimum(HOLD_MARGIN, 0.25 * band)
        self._gain = self._xi / (self._di - self._hold)
        self._kd = np.array(kd)
        hard = np.array(hard, dtype=bool)
        self._soft_i, self._hard_i = np.flatnonzero(~hard), np.flatnonzero(hard)
        self._soft_rows, self._hard_rows = self._rows[self._soft_i], self._rows[self._hard_i]
        out.z_d[self._rows] = self._ds
        self._hard_lo = np.zeros(len(self._hard_i))

    def evaluate(self, ctx, order):
        out, rows = self.out, self._rows
        z = ctx.kin.z[rows]
        active = z < self._di
        lo = np.full(len(rows), -FREE)
        lo[active] = -self._gain[active] * (z[active] - self._hold[active])
        if order == 2:
            zd, drift = ctx.zdot[rows], ctx.drift[rows]
            lo[active] = self._kd[active] * (lo[active] - zd[active]) - drift[active]
        out.err[rows] = np.maximum(self._ds - z, 0.0)
        out.rate_hi[rows] = np.inf
        out.rate_lo[self._soft_rows] = lo[self._soft_i]
        if len(self._hard_i):
            out.rate_lo[self._hard_rows] = -FREE  # held by the hard rows instead
            self._hard_lo = lo[self._hard_i]

    def hard_rows(self, ctx) -> HardRows | None:
        if not len(self._hard_i):
            return None
        act = self._hard_lo > -FREE
        if not act.any():
            return None
        lo = self._hard_lo[act]
        return HardRows(ctx.kin.J[self._hard_rows[act]], lo, np.full(len(lo), np.inf))


def check_settings(s: CollisionSpec, path: str) -> list[Issue]:
    """d_safe below d_influence (the damper divides by their difference)."""
    if s.d_safe >= s.d_influence:
        return [Issue(f"{path}.d_influence", f"must be above d_safe ({s.d_safe:g} m), got {s.d_influence:g} m")]
    return []


__all__ = ["CollisionLaw", "check_settings"]
