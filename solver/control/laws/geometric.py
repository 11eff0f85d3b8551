"""Geometric constraints (paper II-III): z = f(q) follows z_d(t), or stays
within bounds, through the feedback of :mod:`.feedback`:

    first order   J_Z qdot  = zdot_d + K_P (z_d - z)                                  [m/s, rad/s]
    second order  J_Z qddot = zddot_d + K_D (zdot_d - zdot) + K_P (z_d - z) - Jdot_Z qdot

(``max_rate`` clamps |zdot| in first order). The equalities, by far the
common case, are evaluated for all their rows at once; constant targets are
filled at set-up and never evaluated again.

``measured_by`` (the paper's z_m "measured directly"): the rows of such a
constraint take z from the sensor's last reading (``ctx.z_m``, the sensors
stage) instead of the model; J_Z stays the chart's. A row without a reading
(no return, nothing delivered yet) gets no feedback: z_m = z_d (or the
bound of an inequality).

Rotation vectors (the ``rotation`` and ``pose6`` charts): an equality on all
of rx, ry, rz is tracked along the geodesic, error log(R_d R^T), not
z_d - z (:mod:`.geodesic`); an equality that names some of them but not all
is refused (one rotation, one target).
"""

from __future__ import annotations


import numpy as np

from ...spec.errors import Issue
from ...spec.registry import CHARTS
from ...spec.relations import EQ
from ...compile.profiles import _Sine
from .base import EachTargets, Law, SineTargets, register_law
from .feedback import feedback, relation_bounds, violation
from .geodesic import ROTATION_COORDS, GeodesicRows, rotation_rows


def _rows_index(rows: list[int]):
    """A slice for contiguous increasing rows (indexing gives views), else an index array."""
    if rows and rows == list(range(rows[0], rows[0] + len(rows))):
        return slice(rows[0], rows[0] + len(rows))
    return np.array(rows, dtype=int)


_TWO_PI = 2 * np.pi
"""the same double as ``2 * np.pi`` written inline (a doubling is exact)"""


@register_law
class GeometricLaw(Law):
    kind = "geometric"

    @classmethod
    def check(cls, c, path):
        """Beyond :meth:`Law.check`: an equality on a chart with a rotation vector names all of rx,
        ry, rz or none (their target is one rotation)."""
        issues = super().check(c, path)
        chart = CHARTS.get(c.chart)
        if c.relation == "=" and getattr(chart, "rotation", None) is not None:
            named = [x for x in ROTATION_COORDS if x in c.coords]
            if 0 < len(named) < 3:
                issues.append(Issue(f"{path}.coords", f"chart '{c.chart}': rx ry rz are one rotation vector; an "
                                                      f"equality constrains all three or none (got {named})"))
        return issues

    def __init__(self, task, constraints, out):
        super().__init__(task, constraints, out)
        eq = [c for c in constraints if c.relation == EQ]
        self.inequalities = [c for c in constraints if c.relation != EQ]
        n = task.n_rows
        self._ff = np.zeros(n)
        self._ff2 = np.zeros(n)
        rows = [r for c in eq for r in range(c.rows.start, c.rows.stop)]
        self._eq = _rows_index(rows)
        self._varying = []
        gain, gain_d = np.zeros(n), np.zeros(n)
        for c in eq:
            gain[c.rows], gain_d[c.rows] = c.gain, c.gain_d
            if c.target.constant:
                out.z_d[c.rows], self._ff[c.rows], self._ff2[c.rows] = c.target.at(0.0)
            else:
                self._varying.append(c)
        # plain sines (the usual moving target) are evaluated as one batch, the rest one by one
        sines = [c for c in self._varying if type(c.target) is _Sine]
        self._sines = SineTargets(sines) if sines else None
        self._varying = [c for c in self._varying if type(c.target) is not _Sine]
        self._each = EachTargets([(c.target, c.rows, out.z_d, self._ff, self._ff2) for c in self._varying]) \
            if self._varying else None
        self._gain, self._gain_d = gain[rows], gain_d[rows]
        ang = np.concatenate([c.angular for c in eq]) if eq else np.zeros(0, dtype=bool)
        self._ang = _rows_index(list(np.nonzero(ang)[0])) if ang.any() else None
        # first order on contiguous rows, angles contiguous too (one 6D or 3D pose, a distance...):
        # views of the rows in the persistent arrays are made once and every step writes into them
        self._err = np.zeros(len(rows))
        self._fast = isinstance(self._eq, slice) and (self._ang is None or isinstance(self._ang, slice))
        self._views = None
        mr = np.concatenate([np.full(len(c.coords), c.max_rate) for c in eq]) if eq else np.zeros(0)
        self._clamp = (np.nonzero(np.isfinite(mr))[0], mr[np.isfinite(mr)]) if np.isfinite(mr).any() else None
        self._has_eq = bool(eq)
        measured = {c.name for c in task.spec.constraints if c.measured_by}
        rows_m = [r for c in eq if c.name in measured for r in range(c.rows.start, c.rows.stop)]
        self._measured = np.array(rows_m, dtype=int) if rows_m else None
        self._measured_ineq = [c for c in self.inequalities if c.name in measured]
        self._any_measured = bool(rows_m or self._measured_ineq)
        geo = [(c, r) for c in eq for r in [rotation_rows(c)] if r is not None]
        self._geodesic = GeodesicRows(geo) if geo else None
        """rotation-vector equalities, rewritten along the geodesic after the plain rows"""

    def _measured_z(self, ctx) -> np.ndarray:
        """z with the sensor readings of measured_by rows (no reading: no feedback)."""
        z = ctx.z_m
        m = self._measured
        if m is not None:
            zm = z[m]
            bad = np.isnan(zm)
            if bad.any():
                z[m[bad]] = self.out.z_d[m[bad]]
        for c in self._measured_ineq:
            zc = z[c.rows]
            bad = np.isnan(zc)
            if bad.any():
                b = c.target.at(ctx.t)[0] if c.target is not None else \
                    0.5 * (c.lower.at(ctx.t)[0] + c.upper.at(ctx.t)[0])
                zc[bad] = np.broadcast_to(b, zc.shape)[bad]
                z[c.rows] = zc
        return z

    def _first_order_rows(self, z: np.ndarray) -> None:
        """The equality rows in first order, as the general branch of :meth:`evaluate` computes
        them (the same operations on the same numbers), written straight into views of the rows."""
        v = self._views
        if v is None or v[0] is not z:  # z is kin.z (persistent); measured_by rows may bring another array
            out, g = self.out, self._eq
            v = self._views = (z, out.z_d[g], z[g], out.err[g], out.err_z[g], self._ff[g], out.rate[g],
                               None if self._ang is None else self._err[self._ang])
        _, z_d, zg, err_out, err_z_out, ff, rate, ang = v
        err = np.subtract(z_d, zg, self._err)
        if ang is not None:  # in place on a view: errors take the short way round
            ang += np.pi
            np.mod(ang, _TWO_PI, ang)  # (out positionally: cheaper)
            ang -= np.pi
        np.negative(err, err_out)
        err_z_out[...] = err_out
        np.multiply(self._gain, err, rate)  # feedback(1, err, ff, ..., out=rate), inlined: K_P err + ff1
        rate += ff
        if self._clamp is not None:
            i, m = self._clamp
            rate[i] = np.minimum(np.maximum(rate[i], -m), m)

    def _targets(self, t: float, order: int = 1) -> None:
        """z_d and its derivatives at t in the law's rows (the varying targets; the constant ones are set)."""
        if self._sines is not None:  # first order never reads ff2
            self._sines.at(t, self.out.z_d, self._ff, self._ff2 if order == 2 else None)
        if self._each is not None:
            self._each.at(t)

    def compiled(self):
        """First-order equalities: ('geometric', their rows, the angular ones among them (positions in
        the rows), K_P per row, max_rate rows (positions) and limits, the feedforward array, the plain
        sine targets per row (:meth:`SineTargets.compiled`, computed in the same call) or None); the
        targets step left to Python is the other varying targets' (None: there are none)."""
        if self.inequalities:
            return "inequality rows (their bounds are not compiled yet)"
        if self._any_measured:
            return "measured_by rows"
        if self._geodesic is not None:
            return "rotation-vector rows (the geodesic error is not compiled yet)"
        if not self._has_eq:
            return "no equality rows"
        g, a = self._eq, self._ang
        n = len(self._gain)
        rows = list(range(g.start, g.stop)) if isinstance(g, slice) else [int(i) for i in g]
        ang = [] if a is None else list(range(n))[a] if isinstance(a, slice) else [int(i) for i in a]
        ci, cm = self._clamp if self._clamp is not None else (np.zeros(0, dtype=int), np.zeros(0))
        sines = None if self._sines is None else self._sines.compiled()
        each = self._each
        targets = (lambda t: each.at(t)) if each is not None else None
        return targets, ("geometric", rows, ang, self._gain, ci, cm, self._ff, sines)

    def evaluate(self, ctx, order):
        out, z = self.out, ctx.kin.z
        if self._has_eq:
            self._targets(ctx.t, order)
        if self._any_measured and ctx.z_m is not None:
            z = self._measured_z(ctx)
        if self._has_eq and order == 1 and self._fast:
            self._first_order_rows(z)
        elif self._has_eq:
            g = self._eq
            err = out.z_d[g] - z[g]
            if self._ang is not None:
                a = self._ang
                if isinstance(a, slice):  # in place on a view: errors take the short way round
                    e = err[a]
                    e += np.pi
                    np.mod(e, 2 * np.pi, out=e)
                    e -= np.pi
                else:
                    e = err[a] + np.pi
                    np.mod(e, 2 * np.pi, out=e)
                    err[a] = e - np.pi
            out.err[g] = out.err_z[g] = -err
            if order == 1:
                rate = feedback(1, err, self._ff[g], None, None, self._gain, None)
                if self._clamp is not None:
                    i, m = self._clamp
                    rate[i] = np.minimum(np.maximum(rate[i], -m), m)
            else:
                rate = feedback(2, err, self._ff[g], self._ff2[g], ctx.zdot[g], self._gain, self._gain_d) \
                    - ctx.drift[g]
            out.rate[g] = rate
        if self._geodesic is not None:
            self._geodesic.apply(out, z, self._ff, self._ff2, ctx.zdot, ctx.drift, order)
        for c in self.inequalities:
            r = c.rows
            zc = z[r]
            lo, hi, out.z_d[r] = relation_bounds(c, ctx.t, order, zc, None if order == 1 else ctx.zdot[r],
                                                 c.gain, c.gain_d)
            out.err[r] = violation(c, ctx.t, zc)
            if order == 1:
                out.rate_lo[r] = np.maximum(lo, -c.max_rate)
                out.rate_hi[r] = np.minimum(hi, c.max_rate)
            else:
                out.rate_lo[r] = lo - ctx.drift[r]
                out.rate_hi[r] = hi - ctx.drift[r]


__all__ = ["GeometricLaw"]
