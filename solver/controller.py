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
        self._limit_factor = ctl.limit_gain / ctl.dt
        lim = task.q_index >= 0
        self._lim_v = np.nonzero(lim)[0]
        self._lim_q = task.q_index[lim]
        self._levels = []
        for lv in task.levels:
            rows = lv.rows
            self._levels.append((rows[self.is_eq[rows]], rows[~self.is_eq[rows]], lv.posture))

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
                    self.rate[r] = np.clip((Fdot + c.gain * (Fd - Fm)) / ks, -c.max_rate, c.max_rate)
                else:
                    lo, hi = self._bounds(c, t, Fm, force=True)
                    self.F_d[c.force_slice] = np.where(np.isfinite(hi), hi, lo)
                    self.z_d[r] = self.F_d[c.force_slice] / ks
                    # dividing by k sign < 0 swaps the bounds
                    a, b = lo / ks, hi / ks
                    self.rate_lo[r] = np.clip(np.minimum(a, b), -c.max_rate, math.inf)
                    self.rate_hi[r] = np.clip(np.maximum(a, b), -math.inf, c.max_rate)
                continue
            if c.relation == EQ:
                zd, zdot, _ = c.target.at(t)
                self.z_d[r] = zd
                err = zd - zc
                if c.angular.any():
                    err = np.where(c.angular, wrap_angle(err), err)
                self.rate[r] = np.clip(zdot + c.gain * err, -c.max_rate, c.max_rate)
            else:
                lo, hi = self._bounds(c, t, zc, force=False)
                self.rate_lo[r] = np.clip(lo, -c.max_rate, math.inf)
                self.rate_hi[r] = np.clip(hi, -math.inf, c.max_rate)

    def _bounds(self, c, t, meas, *, force: bool):
        """Rate bounds (lo, hi) for an inequality row: bdot + K (b - measured)."""
        inf = np.full(len(meas), np.inf)
        lo, hi = -inf, inf
        if c.relation == LE:
            b, bdot, _ = c.target.at(t)
            hi = bdot + c.gain * (b - meas)
            if not force:
                self.z_d[c.rows] = b
        elif c.relation == GE:
            b, bdot, _ = c.target.at(t)
            lo = bdot + c.gain * (b - meas)
            if not force:
                self.z_d[c.rows] = b
        elif c.relation == RANGE:
            bl, bldot, _ = c.lower.at(t)
            bu, budot, _ = c.upper.at(t)
            lo = bldot + c.gain * (bl - meas)
            hi = budot + c.gain * (bu - meas)
            if not force:
                self.z_d[c.rows] = 0.5 * (bl + bu)
        return lo, hi

    def velocity_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        task = self.task
        lb = -task.v_max.copy()
        ub = task.v_max.copy()
        qi = q[self._lim_q]
        v = self._lim_v
        lb[v] = np.maximum(lb[v], self._limit_factor * (task.q_lower[v] - qi))
        ub[v] = np.minimum(ub[v], self._limit_factor * (task.q_upper[v] - qi))
        # Outside a limit already: allow moving back in, never further out.
        bad = lb > ub
        if bad.any():
            mid = np.where(ub[bad] < 0, ub[bad], lb[bad])
            lb[bad] = np.minimum(mid, 0.0)
            ub[bad] = np.maximum(mid, 0.0)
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
        nv = self.task.nv
        lb, ub = self.velocity_bounds(q)
        flags = FLAG_SINGULAR if self.kin.singular else 0
        status = OPTIMAL
        A_rows: list[np.ndarray] = []
        b_vals: list[np.ndarray] = []
        C_rows: list[np.ndarray] = []
        l_vals: list[np.ndarray] = []
        u_vals: list[np.ndarray] = []
        x = np.zeros(nv)
        posture_rate = None
        for eq_rows, in_rows, with_posture in self._levels:
            H = np.diag(self.damping_diag)
            g = np.zeros(nv)
            if len(eq_rows):
                Je = J[eq_rows]
                w = self.weight[eq_rows]
                H += Je.T @ (w[:, None] * Je)
                g -= Je.T @ (w * self.rate[eq_rows])
            if with_posture:
                if posture_rate is None:
                    posture_rate = self.posture_gain * pin.difference(self.task.model, q, self.task.q_rest)
                H[np.diag_indices(nv)] += self.posture_diag
                g -= self.posture_diag * posture_rate
            if len(in_rows):
                C_rows.append(J[in_rows])
                l_vals.append(self.rate_lo[in_rows])
                u_vals.append(self.rate_hi[in_rows])
            A = np.vstack(A_rows) if A_rows else None
            b = np.concatenate(b_vals) if b_vals else None
            C = np.vstack(C_rows) if C_rows else None
            l = np.concatenate(l_vals) if l_vals else None
            u = np.concatenate(u_vals) if u_vals else None
            x, st, used_qp = solve_level(self.backend, H, g, A, b, C, l, u, lb, ub, shortcut=self.shortcut)
            if used_qp:
                flags |= FLAG_QP
            if st > status:
                status = st
            # Hold what this level reached: equalities at their achieved rate,
            # inequality bounds widened to include the achieved rate.
            if len(eq_rows):
                A_rows.append(J[eq_rows])
                b_vals.append(J[eq_rows] @ x)
            if len(in_rows):
                a = C_rows[-1] @ x
                l_vals[-1] = np.minimum(l_vals[-1], a)
                u_vals[-1] = np.maximum(u_vals[-1], a)
        if status != OPTIMAL:
            flags |= FLAG_INFEASIBLE
        tol = 1e-9
        if np.any(x <= lb + tol) or np.any(x >= ub - tol):
            flags |= FLAG_LIMIT
        return TickResult(x, status, flags)
