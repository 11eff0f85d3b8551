"""Compliant contacts: force control through a full stiffness matrix (paper III.B, second case).

A constraint of kind ``compliant`` is a rigid contact between f1 (the part) and f2 (the tool),
with the compliance in the tool's mount (:mod:`taskspec.solver.compile.compliance`): its k rows
are the contact's constrained coordinates and

    F = K_c pen,   pen = sign (z - offset)        [N, N m]

with K_c (k x k, symmetric positive definite) the mount's stiffness seen through the contact's
wrench basis: constant for a 'coords' block, from the 6 x 6 mount at f2 and the relative pose for
frame 'f2'. The paper's eq. 12 with a full K, S = sign K_c:

    first order   J_Z qdot  = S^-1 (Fdot_d + K_PF (F_d - F_m))                                  [m/s, rad/s]
    second order  J_Z qddot = S^-1 (Fddot_d + K_DF (Fdot_d - Fdot_m) + K_PF (F_d - F_m))
                              - Jdot_Z qdot,           Fdot_m = S J_Z qdot

K_PF and K_DF act per wrench coordinate; K_c couples them, so a moment's error moves the tool in
translation too when the mount couples the two (the deformation is not along the force). With a
diagonal K_c the rows are the force law's (kind 'force'), row by row. ``max_rate`` clamps each
|zdot| in first order. Equalities only: the contact holds the tool flush; its wrench, not its
geometry, is what the rows ask for.
"""

from __future__ import annotations

import numpy as np

from ...spec.errors import Issue
from ...spec.registry import CHARTS
from ...spec.relations import EQ
from ...spec.stiffness import matrix_issues
from .base import Law, register_law
from .feedback import feedback


@register_law
class CompliantLaw(Law):
    kind = "compliant"
    force = True

    @classmethod
    def check(cls, c, path):
        """A compliant contact has a stiffness matrix in ``force.stiffness``, an equality target and no damping."""
        if c.force is None:
            return [Issue(f"{path}.force", "a compliant contact needs force.stiffness: its mount's stiffness matrix")]
        chart = CHARTS.get(c.chart or "pose")
        n = len(chart.coords) if chart is not None else 0
        issues = [Issue(f"{path}.force.stiffness{sub}", msg)
                  for sub, msg in matrix_issues(c.force.stiffness, len(c.coords), c.force.frame, n)]
        if c.relation != "=":
            issues.append(Issue(f"{path}.relation", f"a compliant contact's rows are an equality (its wrench F_d), got "
                                                    f"'{c.relation}'"))
        d = c.force.damping
        if any(v != 0 for v in (d if isinstance(d, list) else [d])):
            issues.append(Issue(f"{path}.force.damping", "a compliant contact is rigid: its mount's damping is not "
                                                         "modelled (give 0)"))
        if c.measured_by is not None:
            issues.append(Issue(f"{path}.measured_by", "a compliant contact's F_m is the force sensor's"))
        return issues

    def __init__(self, task, constraints, out):
        super().__init__(task, constraints, out)
        self.items = [c for c in constraints if c.relation == EQ]
        self._S = {id(c): c.mount.sign * c.mount.K for c in self.items if c.mount.constant}
        """S = sign K_c of the constant blocks"""
        self._kp = {id(c): np.broadcast_to(np.asarray(c.gain, dtype=float), (len(c.coords),)) for c in self.items}

    def _S_of(self, c, kin) -> np.ndarray:
        S = self._S.get(id(c))
        if S is not None:
            return S
        return c.mount.sign * c.mount.stiffness(kin.R[c.f1], kin.p[c.f1], kin.R[c.f2], kin.p[c.f2])

    def evaluate(self, ctx, order):
        out, t, F_m = self.out, ctx.t, ctx.F_m
        for c in self.items:
            r, f = c.rows, c.force_slice
            S = self._S_of(c, ctx.kin)
            Fd, Fdot, Fddot = c.target.at(t)
            Fm = F_m[f]
            out.F_d[f] = Fd
            out.z_d[r] = np.linalg.solve(S, Fd)
            e = Fm - Fd
            out.err[r] = e
            out.err_z[r] = np.linalg.solve(S, e)
            kp = self._kp[id(c)]
            if order == 1:
                rate = np.linalg.solve(S, feedback(1, Fd - Fm, Fdot, None, None, kp, None))
                if np.isfinite(c.max_rate):
                    rate = np.clip(rate, -c.max_rate, c.max_rate)
            else:
                Fdot_m = S @ ctx.zdot[r]
                rate = np.linalg.solve(S, feedback(2, Fd - Fm, Fdot, Fddot, Fdot_m, kp, c.gain_d)) - ctx.drift[r]
            out.rate[r] = rate


__all__ = ["CompliantLaw"]
