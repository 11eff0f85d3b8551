"""Force constraints through a stiffness (paper III, eqs. 11-12).

A force constraint's rows have F = k sign z (the contact stiffness k sits
in the environment, paper VI); the desired force rate becomes a desired
rate of z through it:

    first order   J_Z qdot  = (Fdot_d + K_PF (F_d - F_m)) / (k sign)                   [m/s]
    second order  J_Z qddot = (Fddot_d + K_DF (Fdot_d - Fdot_m) + K_PF (F_d - F_m)) / (k sign)
                              - Jdot_Z qdot,        Fdot_m = k sign J_Z qdot (remark (ii))

(``max_rate`` clamps |zdot| in first order: a contact approach speed).

A contact with damping c > 0 (``force.damping``; F = sign (k z + c zdot),
paper IV remark (iii)) has rows that ask for the force rate
w = Fdot_d + K_PF (F_d - F_m) over the next control period dt, through the
stiffness and the damping (c sign = cs, k sign = ks):

    first order   J_Z qdot  = (dt w + cs zdot) / (ks dt + cs)                            [m/s]
    second order  J_Z qddot = (w - ks zdot) / (ks dt + cs) - Jdot_Z qdot                 [m/s^2]

with zdot = J_Z qdot at the state (the last period's rate, whose damping force
F_m holds). Both give F_{n+1} - F_n = dt w for the model's F: in first order
the damping of the last rate is compensated; in second order the force
constraint is expressed through (9) instead of the derivative of (12), the
remark's first-order force loop (dt -> 0: (w - ks zdot) / cs), with no K_DF.
c = 0 (the default) is the pure stiffness above, the same operations; the
model's damping is for equalities only (an inequality with one is refused).

Inequalities such as F <= F_max bound the rate the same way; dividing by
k sign < 0 swaps the bounds. F_m comes from the force sensor stage.

The equalities are evaluated for all their rows at once (targets that do
not change are filled at set-up); inequalities one constraint at a time.
"""

from __future__ import annotations

import numpy as np

from ...spec.base import MAX_STIFFNESS, MIN_STIFFNESS, short
from ...spec.errors import Issue
from ...spec.relations import EQ
from .base import EachTargets, Law, register_law
from .feedback import feedback, relation_bounds, violation


def _index(idx: list[int]):
    """A slice for contiguous increasing indices (indexing gives views), else an index array."""
    if idx and idx == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx, dtype=int)


@register_law
class ForceLaw(Law):
    kind = "force"
    force = True

    @classmethod
    def check(cls, c, path):
        """A force constraint has ``force`` settings: a stiffness k > 0 per row, or one for all."""
        if c.force is None:
            return [Issue(f"{path}.force", "a force constraint needs force.stiffness")]
        k = len(c.coords)
        if isinstance(c.force.stiffness, list) and any(isinstance(s, list) for s in c.force.stiffness):
            return [Issue(f"{path}.force.stiffness", "a stiffness matrix is a compliant contact's: kind 'compliant' "
                                                     "(kind 'force' takes k per coordinate, or one k for all)")]
        if c.force.frame != "coords":
            return [Issue(f"{path}.force.frame", f"'{c.force.frame}' is for a compliant contact's 6 x 6 stiffness "
                                                 "(kind 'compliant')")]
        ks = c.force.stiffness if isinstance(c.force.stiffness, list) else [c.force.stiffness]
        if isinstance(c.force.stiffness, list) and len(ks) != k:
            return [Issue(f"{path}.force.stiffness", f"has {len(ks)} entries for {k} coordinates")]
        if any(not (s > 0) for s in ks):
            return [Issue(f"{path}.force.stiffness", f"must be > 0 (got {short(str(c.force.stiffness))})")]
        if any(not (MIN_STIFFNESS <= s <= MAX_STIFFNESS) for s in ks):
            return [Issue(f"{path}.force.stiffness", f"must be between {MIN_STIFFNESS:g} and {MAX_STIFFNESS:g} N/m "
                                                     f"(got {short(str(c.force.stiffness))})")]
        return cls._check_damping(c, path)

    @classmethod
    def _check_damping(cls, c, path):
        """force.damping: >= 0 [N s/m], one per coordinate or one for all, on an equality."""
        k, cd = len(c.coords), c.force.damping
        cs = cd if isinstance(cd, list) else [cd]
        if isinstance(cd, list) and len(cs) != k:
            return [Issue(f"{path}.force.damping", f"has {len(cs)} entries for {k} coordinates")]
        if any(not (0 <= v <= MAX_STIFFNESS) for v in cs):
            return [Issue(f"{path}.force.damping", f"must be between 0 and {MAX_STIFFNESS:g} N s/m "
                                                   f"(got {short(str(cd))})")]
        if any(v > 0 for v in cs) and c.relation != "=":
            return [Issue(f"{path}.force.damping", f"the model's damping is for an equality (relation '=', got "
                                                   f"'{c.relation}'); the contact's own damping goes in "
                                                   f"simulation.contacts.{c.name}.damping")]
        return []

    def __init__(self, task, constraints, out):
        super().__init__(task, constraints, out)
        eq = [c for c in constraints if c.relation == EQ]
        self.inequalities = [c for c in constraints if c.relation != EQ]
        self._ineq_ks = [c.ksign for c in self.inequalities]
        rows = [r for c in eq for r in range(c.rows.start, c.rows.stop)]
        frows = [r for c in eq for r in range(c.force_slice.start, c.force_slice.stop)]
        self._rows, self._frows = _index(rows), _index(frows)
        self._has_eq = bool(eq)
        m = task.n_force
        # per force row: targets and their derivatives, filled once where constant
        self._Fd, self._Fdot, self._Fddot = np.zeros(m), np.zeros(m), np.zeros(m)
        self._varying = []
        for c in eq:
            if c.target.constant:
                self._Fd[c.force_slice], self._Fdot[c.force_slice], self._Fddot[c.force_slice] = c.target.at(0.0)
            else:
                self._varying.append(c)
        self._each = EachTargets([(c.target, c.force_slice, self._Fd, self._Fdot, self._Fddot)
                                  for c in self._varying]) if self._varying else None
        per_row = lambda attr: np.concatenate([np.broadcast_to(np.asarray(getattr(c, attr), dtype=float),  # noqa: E731
                                                               (len(c.coords),)) for c in eq]) if eq else np.zeros(0)
        self._ks = per_row("ksign")  # k sign per row: F = k sign z
        self._kp, self._kd = per_row("gain"), per_row("gain_d")
        self._c = per_row("damping")  # c per row [N s/m]: F = sign (k z + c zdot)
        self._damped = bool(self._c.any())
        if self._damped:
            self._cs = self._c * np.concatenate([np.broadcast_to(c.sign, (len(c.coords),)) for c in eq])
            self._has_c = self._c > 0
        mr = per_row("max_rate")
        self._clamp = (np.nonzero(np.isfinite(mr))[0], mr[np.isfinite(mr)]) if np.isfinite(mr).any() else None
        # first order on contiguous rows (the usual case): views of the rows in the persistent arrays,
        # made once, that every step writes into (as GeometricLaw._first_order_rows)
        f, r = self._frows, self._rows
        self._views = (out.F_d[f], out.z_d[r], out.err[r], out.err_z[r], out.rate[r], self._Fd[f], self._Fdot[f],
                       np.zeros(len(rows))) if eq and isinstance(f, slice) and isinstance(r, slice) \
            and not self._damped else None

    def _first_order_rows(self, F_m: np.ndarray) -> None:
        """The equality rows in first order, as the general branch of :meth:`evaluate` computes them
        (the same operations on the same numbers), written straight into views of the rows."""
        F_d, z_d, err, err_z, rate, Fd, Fdot, buf = self._views
        ks = self._ks
        Fm = F_m[self._frows]
        F_d[...] = Fd
        np.divide(Fd, ks, z_d)
        np.subtract(Fm, Fd, err)  # e = F_m - F_d [N]
        np.divide(err, ks, err_z)
        np.subtract(Fd, Fm, buf)
        feedback(1, buf, Fdot, None, None, self._kp, None, out=buf)  # Fdot_d + K_PF (F_d - F_m)
        np.divide(buf, ks, rate)
        if self._clamp is not None:
            i, m = self._clamp
            rate[i] = np.minimum(np.maximum(rate[i], -m), m)

    def _damped_rates(self, ctx, order: int, e: np.ndarray) -> np.ndarray:
        """The equality rows' rates with damping (see the module docstring), ``e`` = F_d - F_m [N]; the
        rows with c = 0 get the pure stiffness's."""
        r, f, ks, cs, dt = self._rows, self._frows, self._ks, self._cs, self.task.dt
        w = feedback(1, e, self._Fdot[f], None, None, self._kp, None)  # Fdot_d + K_PF (F_d - F_m)
        if order == 1:
            zdot = ctx.kin.J[r] @ ctx.qdot
            damped = (dt * w + cs * zdot) / (ks * dt + cs)
            return np.where(self._has_c, damped, w / ks)
        zdot = ctx.zdot[r]
        damped = (w - ks * zdot) / (ks * dt + cs)
        plain = feedback(2, e, self._Fdot[f], self._Fddot[f], ks * zdot, self._kp, self._kd) / ks
        return np.where(self._has_c, damped, plain) - ctx.drift[r]

    def _targets(self, t: float) -> None:
        """F_d and its derivatives at t (the varying targets; the constant ones are set)."""
        if self._each is not None:
            self._each.at(t)

    def compiled(self):
        """First-order equalities without damping on contiguous rows: ('force', first row, first force
        row, rows, k sign per row, K_PF per row, max_rate rows and limits, the F_d and Fdot_d arrays)."""
        if self.inequalities:
            return "force inequalities (their bounds are not compiled yet)"
        if not self._has_eq or self._views is None:
            return "damped or non-contiguous force rows"
        ci, cm = self._clamp if self._clamp is not None else (np.zeros(0, dtype=int), np.zeros(0))
        r, f = self._rows, self._frows
        rows = ("force", r.start, f.start, r.stop - r.start, self._ks, self._kp, ci, cm, self._Fd, self._Fdot)
        return (self._targets if self._each is not None else None), rows

    def evaluate(self, ctx, order):
        out, t, F_m = self.out, ctx.t, ctx.F_m
        if self._has_eq:
            self._targets(t)
            if order == 1 and self._views is not None:
                self._first_order_rows(F_m)
            else:
                r, f, ks = self._rows, self._frows, self._ks
                Fd, Fm = self._Fd[f], F_m[f]
                out.F_d[f] = Fd
                out.z_d[r] = Fd / ks
                e = Fm - Fd
                out.err[r] = e
                out.err_z[r] = e / ks
                if self._damped:
                    rate = self._damped_rates(ctx, order, Fd - Fm)
                    if order == 1 and self._clamp is not None:
                        i, m = self._clamp
                        rate[i] = np.minimum(np.maximum(rate[i], -m), m)
                    out.rate[r] = rate
                elif order == 1:
                    rate = feedback(1, Fd - Fm, self._Fdot[f], None, None, self._kp, None) / ks
                    if self._clamp is not None:
                        i, m = self._clamp
                        rate[i] = np.minimum(np.maximum(rate[i], -m), m)
                    out.rate[r] = rate
                else:
                    Fdot_m = ks * ctx.zdot[r]
                    out.rate[r] = feedback(2, Fd - Fm, self._Fdot[f], self._Fddot[f], Fdot_m, self._kp,
                                           self._kd) / ks - ctx.drift[r]
        for c, ks in zip(self.inequalities, self._ineq_ks):
            r = c.rows
            Fm = F_m[c.force_slice]
            Fdot_m = None if order == 1 else ks * ctx.zdot[r]
            lo, hi, Fb = relation_bounds(c, t, order, Fm, Fdot_m, c.gain, c.gain_d)
            out.err[r] = violation(c, t, Fm)
            out.F_d[c.force_slice] = Fb
            out.z_d[r] = Fb / ks
            a, b = lo / ks, hi / ks  # dividing by k sign < 0 swaps the bounds
            if order == 1:
                out.rate_lo[r] = np.maximum(np.minimum(a, b), -c.max_rate)
                out.rate_hi[r] = np.minimum(np.maximum(a, b), c.max_rate)
            else:
                out.rate_lo[r] = np.minimum(a, b) - ctx.drift[r]
                out.rate_hi[r] = np.maximum(a, b) - ctx.drift[r]
