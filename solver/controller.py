"""Velocity-resolved control (paper IV.A) with lexicographic priorities (V).

Per row i of constraint C, the desired rate (eqs. 13-15):

    geometric  zdot_i = zdot_ff + K_P (z_d - z)                    [m/s, rad/s]
    force      Fdot_i = Fdot_ff + K_PF (F_d - F_m),  zdot_i = Fdot_i / (k sign)

(angles' errors wrapped to (-pi, pi]; ``max_rate`` clamps |zdot_i|).
Inequalities become rate bounds the same way, e.g. ``z <= b`` gives
``J_i qdot <= bdot + K_P (b - z)``: the bound is approached exponentially,
never crossed.

Level p (priorities ascending, 0 first) solves

    min_qdot  sum_i w_i (J_i qdot - zdot_i)^2  + lambda |qdot|^2_{W_q}
              [+ w_post |qdot - K_post (q_rest - q)|^2_{W_q}  if the posture is in p]
    s.t.      rows of levels < p keep the values they reached,
              this level's inequalities, lb <= qdot <= ub

with the velocity bounds from the joint limits:
``lb = max(-v_max, gamma_l (q_min - q) / dt)``, ``ub = min(v_max, gamma_l (q_max - q) / dt)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .compile import EQ, GE, LE, RANGE, CompiledTask
from .kinematics import Kinematics
from .poses import wrap_angle
from .qp import ERROR, OPTIMAL, QPBackend, solve_level

FLAG_LIMIT = 1
"""a joint velocity bound (from a position or velocity limit) is active"""
FLAG_SINGULAR = 2
"""an Euler-angle row is near its singularity (|cos beta| < 1e-3)"""
FLAG_INFEASIBLE = 4
"""a level's hard inequalities could not all hold (solved for least violation)"""
FLAG_QP = 8
"""a QP solver was called this tick (no closed-form shortcut)"""
FLAG_NAMES = {FLAG_LIMIT: "joint limit active", FLAG_SINGULAR: "near singularity",
              FLAG_INFEASIBLE: "infeasible level", FLAG_QP: "qp"}


def _clamp(x: np.ndarray, m: float) -> np.ndarray:
    return x if m == math.inf else np.minimum(np.maximum(x, -m), m)


@dataclass
class TickResult:
    qdot: np.ndarray
    status: int
    flags: int
    message: str = ""


class Controller:
    """The control law of a compiled task. ``sense(q)`` evaluates the
    kinematics; ``control(t, q, F_m)`` returns the commanded joint velocity.
    Both are pure functions of their arguments and the compiled task."""

    def __init__(self, task: CompiledTask):
        self.task = task
        self.kin = Kinematics(task)
        self.backend = QPBackend(task.spec.control.solver)
        self.shortcut = task.spec.control.shortcut
        n, nv = task.n_rows, task.nv
        self.z_d = np.zeros(n)
        """desired value per row (for force rows: the z where the model force is F_d)"""
        self.F_d = np.zeros(task.n_force)
        self.err = np.zeros(n)
        """error per row, in the constraint's own quantity: z - z_d [m, rad] for a
        geometric equality, F_m - F_d [N] for a force equality, and the amount
        by which an inequality is violated (0 when it holds)"""
        self.rate = np.zeros(n)
        self.rate_lo = np.full(n, -np.inf)
        self.rate_hi = np.full(n, np.inf)
        self.is_eq = np.zeros(n, dtype=bool)
        self.weight = np.zeros(n)
        for c in task.constraints:
            self.is_eq[c.rows] = c.relation == EQ
            self.weight[c.rows] = c.weight
        ctl = task.spec.control
        post = task.spec.posture
        self.damping_diag = ctl.damping * task.w_q + 1e-12
        self.posture_diag = post.weight * task.w_q
        self.posture_gain = post.gain
        self.lm_damping = ctl.lm_damping
        self._w_q = task.w_q
        self._limit_factor = ctl.limit_gain / ctl.dt
        lim = task.q_index >= 0
        self._lim_v = np.nonzero(lim)[0]
        self._lim_q = task.q_index[lim]
        self._diag = np.diag_indices(nv)
        self._levels = []
        for lv in task.levels:
            rows = lv.rows
            H0 = np.diag(self.damping_diag + (self.posture_diag if lv.posture else 0.0))
            self._levels.append((rows[self.is_eq[rows]], rows[~self.is_eq[rows]], lv.posture, H0))

    # -------------------------------------------------------------- sensing

    def sense(self, q: np.ndarray) -> None:
        self.kin.update(q)

    # -------------------------------------------------------------- control law

    def desired_rates(self, t: float, F_m: np.ndarray) -> None:
        """Fill rate (equality targets) and rate_lo/rate_hi (inequality bounds) per row."""
        z = self.kin.z
        for c in self.task.constraints:
            r = c.rows
            zc = z[r]
            if c.kind == "force":
                ks = c.stiffness
                Fm = F_m[c.force_slice]
                if c.relation == EQ:
                    Fd, Fdot, _ = c.target.at(t)
                    self.F_d[c.force_slice] = Fd
                    self.z_d[r] = Fd / ks
                    self.err[r] = Fm - Fd
                    self.rate[r] = _clamp((Fdot + c.gain * (Fd - Fm)) / ks, c.max_rate)
                else:
                    lo, hi, Fb = self._bounds(c, t, Fm)
                    self.err[r] = self._violation(c, t, Fm)
                    self.F_d[c.force_slice] = Fb
                    self.z_d[r] = Fb / ks
                    # dividing by k sign < 0 swaps the bounds
                    a, b = lo / ks, hi / ks
                    self.rate_lo[r] = np.maximum(np.minimum(a, b), -c.max_rate)
                    self.rate_hi[r] = np.minimum(np.maximum(a, b), c.max_rate)
                continue
            if c.relation == EQ:
                zd, zdot, _ = c.target.at(t)
                self.z_d[r] = zd
                err = zd - zc
                if c.any_angular:
                    err = np.where(c.angular, wrap_angle(err), err)
                self.err[r] = -err
                self.rate[r] = _clamp(zdot + c.gain * err, c.max_rate)
            else:
                lo, hi, self.z_d[r] = self._bounds(c, t, zc)
                self.err[r] = self._violation(c, t, zc)
                self.rate_lo[r] = np.maximum(lo, -c.max_rate)
                self.rate_hi[r] = np.minimum(hi, c.max_rate)

    @staticmethod
    def _bounds(c, t, meas):
        """Inequality row: rate bounds ``bdot + K (b - measured)`` and the bound
        itself (the midpoint for a range), in the row's own quantity."""
        inf = np.full(len(meas), np.inf)
        lo, hi = -inf, inf
        if c.relation == LE:
            b, bdot, _ = c.target.at(t)
            hi = bdot + c.gain * (b - meas)
        elif c.relation == GE:
            b, bdot, _ = c.target.at(t)
            lo = bdot + c.gain * (b - meas)
        else:
            bl, bldot, _ = c.lower.at(t)
            bu, budot, _ = c.upper.at(t)
            lo = bldot + c.gain * (bl - meas)
            hi = budot + c.gain * (bu - meas)
            b = 0.5 * (bl + bu)
        return lo, hi, b

    @staticmethod
    def _violation(c, t, meas) -> np.ndarray:
        if c.relation == LE:
            return np.maximum(meas - c.target.at(t)[0], 0.0)
        if c.relation == GE:
            return np.maximum(c.target.at(t)[0] - meas, 0.0)
        return np.maximum(c.lower.at(t)[0] - meas, 0.0) + np.maximum(meas - c.upper.at(t)[0], 0.0)

    def velocity_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        task = self.task
        lb = -task.v_max.copy()
        ub = task.v_max.copy()
        qi = q[self._lim_q]
        v = self._lim_v
        lb[v] = np.maximum(lb[v], self._limit_factor * (task.q_lower[v] - qi))
        ub[v] = np.minimum(ub[v], self._limit_factor * (task.q_upper[v] - qi))
        # Beyond a limit by more than v_max dt already: move back at v_max.
        v = task.v_max
        np.minimum(lb, v, out=lb)
        np.maximum(ub, -v, out=ub)
        return lb, ub

    def control(self, t: float, q: np.ndarray, F_m: np.ndarray) -> TickResult:
        """Commanded qdot at time t (after :meth:`sense` at q). Never raises."""
        try:
            return self._control(t, q, F_m)
        except Exception as e:  # the loop must survive anything: report, stand still
            return TickResult(np.zeros(self.task.nv), ERROR, 0, f"{type(e).__name__}: {e}")

    def _control(self, t, q, F_m) -> TickResult:
        self.desired_rates(t, F_m)
        J = self.kin.J
        lb, ub = self.velocity_bounds(q)
        flags = FLAG_SINGULAR if self.kin.singular else 0
        status = OPTIMAL
        # Hard rows handed down from level to level: A x = b (equalities at the
        # rate they reached) and l <= C x <= u (inequalities, widened to include
        # the rate they reached, so that a lower level can never be infeasible
        # because of a higher one).
        A = b = C = l = u = None
        x = None
        posture_rate = None
        for eq_rows, in_rows, with_posture, H0 in self._levels:
            H = H0.copy()
            if len(eq_rows):
                Je = J[eq_rows]
                WJ = self.weight[eq_rows, None] * Je
                H += Je.T @ WJ
                re = self.rate[eq_rows]
                g = -(WJ.T @ re)
                if self.lm_damping:
                    H[self._diag] += (self.lm_damping * float(re @ (self.weight[eq_rows] * re))) * self._w_q
            else:
                g = np.zeros(len(H))
            if with_posture:
                if posture_rate is None:
                    posture_rate = self.posture_gain * pin.difference(self.task.model, q, self.task.q_rest)
                g -= self.posture_diag * posture_rate
            if len(in_rows):
                Ci = J[in_rows]
                C = Ci if C is None else np.vstack((C, Ci))
                l = self.rate_lo[in_rows] if l is None else np.concatenate((l, self.rate_lo[in_rows]))
                u = self.rate_hi[in_rows] if u is None else np.concatenate((u, self.rate_hi[in_rows]))
            x, st, used_qp = solve_level(self.backend, H, g, A, b, C, l, u, lb, ub, shortcut=self.shortcut,
                                         x_prev=x)
            if used_qp:
                flags |= FLAG_QP
            status = max(status, st)
            if len(eq_rows):
                bx = Je @ x
                A = Je if A is None else np.vstack((A, Je))
                b = bx if b is None else np.concatenate((b, bx))
            if len(in_rows):
                k = len(in_rows)
                a = Ci @ x
                l[-k:] = np.minimum(l[-k:], a)
                u[-k:] = np.maximum(u[-k:], a)
        if status != OPTIMAL:
            flags |= FLAG_INFEASIBLE
        # Solvers meet bounds to their tolerance (~1e-9); limits are hard, so
        # project the last bit (it moves the solution by no more than that).
        x = np.minimum(np.maximum(x, lb), ub)
        if (x <= lb + 1e-9).any() or (x >= ub - 1e-9).any():
            flags |= FLAG_LIMIT
        return TickResult(x, status, flags)
