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

Acceleration-resolved control (IV.B, eqs. 16-20) solves the same levels for
qddot, with rows ``J_Z qddot = zddot_ff + K_D (zdot_d - zdot) + K_P (z_d - z) - Jdot_Z qdot``
(force rows: ``(Fddot_ff + K_DF (Fdot_d - Fdot_m) + K_PF (F_d - F_m)) / (k sign)``
with ``Fdot_m = k sign J_Z qdot``, the paper's remark (ii)). ``Jdot_Z qdot`` is the
central difference of J_Z along q(s) = q (+) s qdot (remark (i)). Bounds become
acceleration bounds: ``|qddot| <= a_max``, and the next velocity within the
velocity bounds, the position ones tightened to the braking distance
``sqrt(2 a_max (q_max - q))``. Torque mode (IV.C) adds the torque limits as hard
rows ``-tau_max - h <= M qddot <= tau_max - h`` and returns ``tau = M qddot + h``.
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


def _rows_index(rows: list[int]):
    """A slice for contiguous increasing rows (indexing gives views), else an index array."""
    if rows and rows == list(range(rows[0], rows[0] + len(rows))):
        return slice(rows[0], rows[0] + len(rows))
    return np.array(rows, dtype=int)


def _clamp(x: np.ndarray, m: float) -> np.ndarray:
    return x if m == math.inf else np.minimum(np.maximum(x, -m), m)


@dataclass
class TickResult:
    qdot: np.ndarray
    """the command: joint velocity (velocity mode) or joint acceleration"""
    status: int
    flags: int
    message: str = ""
    tau: np.ndarray | None = None
    """joint torques (torque mode)"""


class Controller:
    """The control law of a compiled task. ``sense(q, qdot)`` evaluates the
    kinematics; ``control(t, q, F_m, qdot)`` returns the command (joint
    velocity, or acceleration in the acceleration and torque modes). Both are
    pure functions of their arguments and the compiled task."""

    DRIFT_STEP = 1e-5
    """[s] step of the central difference giving Jdot_Z qdot"""

    def __init__(self, task: CompiledTask):
        self.task = task
        self.kin = Kinematics(task)
        ctl = task.spec.control
        self.mode = ctl.mode
        self.second_order = ctl.mode != "velocity"
        if self.second_order:
            self._kin_fd = (Kinematics(task), Kinematics(task))
            self.zdot = np.zeros(task.n_rows)
            self.drift = np.zeros(task.n_rows)
            self.a_max = ctl.acceleration_limit
            self.tau_max = np.asarray(task.model.effortLimit, dtype=float) * ctl.torque_scale
            self.tau_max[~np.isfinite(self.tau_max) | (self.tau_max <= 0)] = np.inf
            self._dyn = task.model.createData()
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
        self.err_z = np.zeros(n)
        """the equalities' error in the row's geometric unit [m, rad] (force
        errors divided by k sign): what the Levenberg-Marquardt damping weighs"""
        self.rate = np.zeros(n)
        self.rate_lo = np.full(n, -np.inf)
        self.rate_hi = np.full(n, np.inf)
        self.is_eq = np.zeros(n, dtype=bool)
        self.weight = np.zeros(n)
        for c in task.constraints:
            self.is_eq[c.rows] = c.relation == EQ
            self.weight[c.rows] = c.weight
        post = task.spec.posture
        self.damping_diag = ctl.damping * task.w_q + 1e-12
        self.posture_diag = post.weight * task.w_q
        self.posture_gain = post.gain
        self.posture_gain_d = post.gain_d if post.gain_d is not None else 2.0 * math.sqrt(post.gain)
        self.lm_damping = ctl.lm_damping
        self._w_q = task.w_q
        self._limit_factor = ctl.limit_gain / ctl.dt
        lim = task.q_index >= 0
        self._lim_v = np.nonzero(lim)[0]
        self._lim_q = task.q_index[lim]
        self._all_limited = bool(lim.all()) and np.array_equal(task.q_index, np.arange(nv)) and task.model.nq == nv
        self._q_slice = slice(0, nv)
        self._neg_vmax = -task.v_max
        self._f_qlo = self._limit_factor * task.q_lower
        self._f_qhi = self._limit_factor * task.q_upper
        self._diag = np.diag_indices(nv)
        self._levels = []
        for lv in task.levels:
            rows = lv.rows
            H0 = np.diag(self.damping_diag + (self.posture_diag if lv.posture else 0.0))
            eq, ineq = rows[self.is_eq[rows]], rows[~self.is_eq[rows]]
            self._levels.append((_rows_index(list(eq)), len(eq), _rows_index(list(ineq)), len(ineq),
                                 lv.posture, H0, self.weight[eq].copy()))
        self._plan_rates()

    # -------------------------------------------------------------- sensing

    def sense(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        self.kin.update(q)
        if self.second_order:
            v = np.zeros(self.task.nv) if qdot is None else qdot
            self.zdot[:] = self.kin.J @ v
            h = self.DRIFT_STEP
            kp, km = self._kin_fd
            kp.update(pin.integrate(self.task.model, q, v * h))
            km.update(pin.integrate(self.task.model, q, -v * h))
            self.drift[:] = (kp.J - km.J) @ v / (2 * h)

    # -------------------------------------------------------------- control law

    def _plan_rates(self) -> None:
        """Split the constraints once: geometric equalities are handled for all
        their rows at once (the common case); constant targets are filled here
        and never evaluated again."""
        task = self.task
        geq = [c for c in task.constraints if c.kind == "geometric" and c.relation == EQ]
        self._others = [c for c in task.constraints if not (c.kind == "geometric" and c.relation == EQ)]
        self._ff = np.zeros(task.n_rows)
        rows = [r for c in geq for r in range(c.rows.start, c.rows.stop)]
        self._geq = _rows_index(rows)
        self._geq_varying = []
        gain = np.zeros(task.n_rows)
        for c in geq:
            gain[c.rows] = c.gain
            if c.target.constant:
                self.z_d[c.rows], self._ff[c.rows], _ = c.target.at(0.0)
            else:
                self._geq_varying.append(c)
        self._geq_gain = gain[rows]
        ang = np.concatenate([c.angular for c in geq]) if geq else np.zeros(0, dtype=bool)
        self._geq_ang = _rows_index(list(np.nonzero(ang)[0])) if ang.any() else None
        mr = np.concatenate([np.full(len(c.coords), c.max_rate) for c in geq]) if geq else np.zeros(0)
        self._geq_clamp = (np.nonzero(np.isfinite(mr))[0], mr[np.isfinite(mr)]) if np.isfinite(mr).any() else None
        self._has_geq = bool(geq)

    def desired_rates(self, t: float, F_m: np.ndarray) -> None:
        """Fill rate (equality targets) and rate_lo/rate_hi (inequality bounds) per row."""
        z = self.kin.z
        if self._has_geq:
            for c in self._geq_varying:
                self.z_d[c.rows], self._ff[c.rows], _ = c.target.at(t)
            g = self._geq
            err = self.z_d[g] - z[g]
            if self._geq_ang is not None:
                a = self._geq_ang
                if isinstance(a, slice):  # in place on a view: errors take the short way round
                    e = err[a]
                    e += np.pi
                    np.mod(e, 2 * np.pi, out=e)
                    e -= np.pi
                else:
                    err[a] = wrap_angle(err[a])
            self.err[g] = -err
            self.err_z[g] = -err
            rate = self._ff[g] + self._geq_gain * err
            if self._geq_clamp is not None:
                i, m = self._geq_clamp
                rate[i] = np.minimum(np.maximum(rate[i], -m), m)
            self.rate[g] = rate
        for c in self._others:
            r = c.rows
            if c.kind == "force":
                ks = c.stiffness
                Fm = F_m[c.force_slice]
                if c.relation == EQ:
                    Fd, Fdot, _ = c.target.at(t)
                    self.F_d[c.force_slice] = Fd
                    self.z_d[r] = Fd / ks
                    self.err[r] = Fm - Fd
                    self.err_z[r] = (Fm - Fd) / ks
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
            else:
                zc = z[r]
                lo, hi, self.z_d[r] = self._bounds(c, t, zc)
                self.err[r] = self._violation(c, t, zc)
                self.rate_lo[r] = np.maximum(lo, -c.max_rate)
                self.rate_hi[r] = np.minimum(hi, c.max_rate)

    def desired_accelerations(self, t: float, F_m: np.ndarray) -> None:
        """Acceleration mode: rate / rate_lo / rate_hi become the right-hand
        sides of J_Z qddot (drift Jdot_Z qdot already subtracted)."""
        z, zdot, drift = self.kin.z, self.zdot, self.drift
        for c in self.task.constraints:
            r = c.rows
            kp, kd = c.gain, c.gain_d
            if c.kind == "force":
                ks = c.stiffness
                Fm = F_m[c.force_slice]
                Fdot_m = ks * zdot[r]
                if c.relation == EQ:
                    Fd, Fdot, Fddot = c.target.at(t)
                    self.F_d[c.force_slice] = Fd
                    self.z_d[r] = Fd / ks
                    self.err[r] = Fm - Fd
                    self.err_z[r] = (Fm - Fd) / ks
                    self.rate[r] = (Fddot + kd * (Fdot - Fdot_m) + kp * (Fd - Fm)) / ks - drift[r]
                else:
                    lo, hi, Fb = self._bounds2(c, t, Fm, Fdot_m)
                    self.err[r] = self._violation(c, t, Fm)
                    self.F_d[c.force_slice] = Fb
                    self.z_d[r] = Fb / ks
                    a, b = lo / ks, hi / ks
                    self.rate_lo[r] = np.minimum(a, b) - drift[r]
                    self.rate_hi[r] = np.maximum(a, b) - drift[r]
                continue
            zc = z[r]
            if c.relation == EQ:
                zd, zd_dot, zd_ddot = c.target.at(t)
                self.z_d[r] = zd
                err = zd - zc
                if c.any_angular:
                    err = np.where(c.angular, wrap_angle(err), err)
                self.err[r] = -err
                self.err_z[r] = -err
                self.rate[r] = zd_ddot + kd * (zd_dot - zdot[r]) + kp * err - drift[r]
            else:
                lo, hi, self.z_d[r] = self._bounds2(c, t, zc, zdot[r])
                self.err[r] = self._violation(c, t, zc)
                self.rate_lo[r] = lo - drift[r]
                self.rate_hi[r] = hi - drift[r]

    @staticmethod
    def _bounds2(c, t, meas, meas_dot):
        """Second-order inequality: ``zddot <= bddot + K_D (bdot - zdot) + K_P (b - z)``."""
        inf = np.full(len(meas), np.inf)
        lo, hi = -inf, inf
        kp, kd = c.gain, c.gain_d
        if c.relation in (LE, GE):
            b, bdot, bddot = c.target.at(t)
            acc = bddot + kd * (bdot - meas_dot) + kp * (b - meas)
            if c.relation == LE:
                hi = acc
            else:
                lo = acc
        else:
            bl, bldot, blddot = c.lower.at(t)
            bu, budot, buddot = c.upper.at(t)
            lo = blddot + kd * (bldot - meas_dot) + kp * (bl - meas)
            hi = buddot + kd * (budot - meas_dot) + kp * (bu - meas)
            b = 0.5 * (bl + bu)
        return lo, hi, b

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
        if self._all_limited and not self.second_order:
            # every coordinate a limited 1-DOF joint, q and v indices alike: 5 array operations
            fq = self._limit_factor * q[self._q_slice]
            lb = np.maximum(self._neg_vmax, self._f_qlo - fq)
            ub = np.minimum(task.v_max, self._f_qhi - fq)
            if (lb > ub).any():
                np.minimum(lb, task.v_max, out=lb)
                np.maximum(ub, self._neg_vmax, out=ub)
            return lb, ub
        lb, ub = -task.v_max, task.v_max.copy()
        v = self._lim_v
        qi = q[self._lim_q]
        d_lo = task.q_lower[v] - qi
        d_hi = task.q_upper[v] - qi
        if self.second_order:
            # No faster than we can still brake before the limit: from the next
            # velocity v, braking at a (semi-implicit Euler) covers
            # v^2 / 2a + v dt / 2, so v <= -a dt/2 + sqrt(a^2 dt^2/4 + 2 a d).
            # 90 % of a_max, to keep some authority for the task while braking.
            a, dt = 0.9 * self.a_max, task.dt
            half = 0.5 * a * dt
            lo = np.maximum(self._limit_factor * d_lo, half - np.sqrt(half * half + 2 * a * np.maximum(-d_lo, 0.0)))
            hi = np.minimum(self._limit_factor * d_hi, -half + np.sqrt(half * half + 2 * a * np.maximum(d_hi, 0.0)))
        else:
            lo, hi = self._limit_factor * d_lo, self._limit_factor * d_hi
        lb = lb.copy()
        lb[v] = np.maximum(lb[v], lo)
        ub[v] = np.minimum(ub[v], hi)
        if (lb > ub).any():
            # Beyond a limit by more than v_max dt already: move back at v_max.
            np.minimum(lb, task.v_max, out=lb)
            np.maximum(ub, -task.v_max, out=ub)
        return lb, ub

    def acceleration_bounds(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """|qddot| <= a_max, and qdot + qddot dt within the velocity bounds."""
        lbv, ubv = self.velocity_bounds(q)
        dt, a = self.task.dt, self.a_max
        lb = np.clip((lbv - qdot) / dt, -a, a)
        ub = np.clip((ubv - qdot) / dt, -a, a)
        return lb, ub

    def control(self, t: float, q: np.ndarray, F_m: np.ndarray, qdot: np.ndarray | None = None) -> TickResult:
        """The command at time t (after :meth:`sense` at q, qdot). Never raises."""
        try:
            return self._control(t, q, F_m, qdot)
        except Exception as e:  # the loop must survive anything: report, stand still
            stop = np.zeros(self.task.nv)
            if self.second_order and qdot is not None:  # brake as hard as allowed
                stop = np.clip(-qdot / self.task.dt, -self.a_max, self.a_max)
            return TickResult(stop, ERROR, 0, f"{type(e).__name__}: {e}")

    def _control(self, t, q, F_m, qdot=None) -> TickResult:
        nv = self.task.nv
        if self.second_order:
            qdot = np.zeros(nv) if qdot is None else qdot
            self.desired_accelerations(t, F_m)
            lb, ub = self.acceleration_bounds(q, qdot)
        else:
            self.desired_rates(t, F_m)
            lb, ub = self.velocity_bounds(q)
        J = self.kin.J
        flags = FLAG_SINGULAR if self.kin.singular else 0
        status = OPTIMAL
        # Hard rows handed down from level to level: A x = b (equalities at the
        # rate they reached) and l <= C x <= u (inequalities, widened to include
        # the rate they reached, so that a lower level can never be infeasible
        # because of a higher one).
        A = b = C = l = u = None
        x = None
        posture_rate = None
        M = h = None
        if self.mode == "torque":
            # Torque limits as hard rows of every level: tau = M qddot + h.
            M = pin.crba(self.task.model, self._dyn, q)
            M = np.triu(M) + np.triu(M, 1).T
            h = pin.nonLinearEffects(self.task.model, self._dyn, q, qdot)
            lim = np.isfinite(self.tau_max)
            if lim.any():
                C = M[lim]
                l = -self.tau_max[lim] - h[lim]
                u = self.tau_max[lim] - h[lim]
        last = len(self._levels) - 1
        for level, (eq_rows, n_eq, in_rows, n_in, with_posture, H0, w) in enumerate(self._levels):
            H = H0.copy()
            if n_eq:
                Je = J[eq_rows]
                WJ = w[:, None] * Je
                H += Je.T @ WJ
                g = -(WJ.T @ self.rate[eq_rows])
                if self.lm_damping:
                    ez = self.err_z[eq_rows]
                    H[self._diag] += (self.lm_damping * float(ez @ (w * ez))) * self._w_q
            else:
                g = np.zeros(len(H))
            if with_posture:
                if posture_rate is None:
                    posture_rate = self.posture_gain * pin.difference(self.task.model, q, self.task.q_rest)
                    if self.second_order:
                        posture_rate -= self.posture_gain_d * qdot
                g -= self.posture_diag * posture_rate
            if n_in:
                Ci = J[in_rows]
                C = Ci if C is None else np.vstack((C, Ci))
                # copies: the bounds are widened below, the rate arrays stay as computed
                l = self.rate_lo[in_rows].copy() if l is None else np.concatenate((l, self.rate_lo[in_rows]))
                u = self.rate_hi[in_rows].copy() if u is None else np.concatenate((u, self.rate_hi[in_rows]))
            x, st, used_qp = solve_level(self.backend, H, g, A, b, C, l, u, lb, ub, shortcut=self.shortcut,
                                         x_prev=x)
            if used_qp:
                flags |= FLAG_QP
            status = max(status, st)
            if level == last:
                break
            if n_eq:
                bx = Je @ x
                A = Je if A is None else np.vstack((A, Je))
                b = bx if b is None else np.concatenate((b, bx))
            if n_in:
                k = n_in
                a = Ci @ x
                l[-k:] = np.minimum(l[-k:], a)
                u[-k:] = np.maximum(u[-k:], a)
        if status != OPTIMAL:
            flags |= FLAG_INFEASIBLE
        # Solvers meet bounds to their tolerance (~1e-9); limits are hard, so
        # project the last bit (it moves the solution by no more than that).
        x = np.minimum(np.maximum(x, lb), ub)
        if np.minimum(x - lb, ub - x).min() <= 1e-9:
            flags |= FLAG_LIMIT
        tau = M @ x + h if M is not None else None
        return TickResult(x, status, flags, tau=tau)
