"""The controller stage: laws -> rows per priority level -> hierarchy.

Per level p (priorities ascending, 0 first) it poses (paper V)

    min_x  sum_i w_i (J_i x - rate_i)^2 + lambda |x|^2_{W_q}
           [+ w_post |x - rate_post|^2_{W_q}   if the posture is in p]
    s.t.   this level's inequalities  rate_lo <= J_i x <= rate_hi

and hands the levels, the mode's variable bounds and hard rows to
:func:`taskspec.solver.control.hierarchy.solve_raw`. Weights in task space resolve
conflict, W_q in joint space resolves redundancy. The Levenberg-Marquardt
term adds ``lm_damping * |weighted error of the level|^2`` to the level's
Tikhonov term, so unreachable targets do not drive large velocities.

The posture rate is the feedback of :mod:`.laws.feedback` on q towards the
rest posture: ``K (q_rest - q)`` (first order), ``K_P (q_rest - q) - K_D qdot``
(second order).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..compile.task import CompiledTask
from ..spec.relations import EQ
from .hierarchy import HardRows, LevelProblem, solve_raw
from .laws import Law, RowTargets, get_law
from .laws.feedback import feedback
from ..compile.gains import default_kd
from .modes import Mode
from ..native import wanted as native_wanted
from .native_stage import native_hierarchy, native_laws, native_qp
from .qp import QPBackend
from .status import Status



def _rows_index(rows: list[int]):
    if rows and rows == list(range(rows[0], rows[0] + len(rows))):
        return slice(rows[0], rows[0] + len(rows))
    return np.array(rows, dtype=int)


def _stack_hard(parts: list) -> HardRows | None:
    """One set of hard rows from the mode's and the laws' (None where there are none)."""
    parts = [h for h in parts if h is not None]
    if len(parts) <= 1:
        return parts[0] if parts else None
    return HardRows(np.vstack([h.C for h in parts]), np.concatenate([h.l for h in parts]),
                    np.concatenate([h.u for h in parts]))


class QPController:
    """The controller of one plan (a task, or one phase of it): its laws fill the row targets, then one QP
    per priority level, solved lexicographically (see the module docstring)."""

    def __init__(self, task: CompiledTask, mode: Mode | None = None):
        self.task = task
        ctl = task.spec.control
        self.mode = mode if mode is not None else task.mode(task)
        self.order = self.mode.order
        # the mode's optional hooks, looked up once (a call that does nothing still costs in the hot loop)
        cls = type(self.mode)
        self._hard_rows = self.mode.hard_rows if cls.hard_rows is not Mode.hard_rows else None
        self._overload = getattr(self.mode, "overload", None)
        """() -> the message of a tick the drives cannot hold against gravity, or None (torque mode)"""
        self._torque = self.mode.torque if cls.torque is not Mode.torque else None
        self._hold = getattr(self.mode, "hold_contacts", None) if getattr(self.mode, "contacts", None) else None
        """torque mode with force rows: tau_c of the measured forces (``TorqueMode.hold_contacts``)"""
        self.backend = QPBackend(ctl.solver)
        self.shortcut = ctl.shortcut
        self.out = out = RowTargets(task.n_rows, task.n_force)
        by_kind: dict[str, list] = {}
        for c in task.constraints:
            by_kind.setdefault(c.kind, []).append(c)
        self.laws: list[Law] = [get_law(kind)(task, cs, out) for kind, cs in by_kind.items()]
        self._law_hard = [law for law in self.laws if type(law).hard_rows is not Law.hard_rows]
        """laws with hard rows of their own (hard collision rows): asked every tick"""
        n, nv = task.n_rows, task.nv
        is_eq = np.zeros(n, dtype=bool)
        weight = np.zeros(n)
        for c in task.constraints:
            is_eq[c.rows] = c.relation == EQ
            weight[c.rows] = c.weight
        post = task.spec.posture
        damping_diag = ctl.damping * task.w_q + 1e-12
        self.posture_diag = post.weight * task.w_q
        self.posture_gain = post.gain
        self.posture_gain_d = default_kd(post.gain, post.gain_d)
        self.lm_damping = ctl.lm_damping
        self._feedforward = any(e.feedforward and e.enabled for e in task.spec.estimators)
        """-J_u chi_hat' from constant-velocity estimates (ctx.zdot_u, the estimators stage)"""
        self._w_q = task.w_q
        self._diag = np.diag_indices(nv)
        # rows of the weighted joints, held for lower levels when the posture is not the last level
        weighted = np.nonzero(self.posture_diag > 0)[0]
        posture_last = not task.levels or task.levels[-1].posture
        self._posture_rows = None if posture_last or not len(weighted) else np.eye(nv)[weighted]
        self._ff_eq, self._ff_ineq = np.nonzero(is_eq)[0], np.nonzero(~is_eq)[0]
        self._levels = []
        for lv in task.levels:
            rows = lv.rows
            H0 = np.diag(damping_diag + (self.posture_diag if lv.posture else 0.0))
            eq, ineq = rows[is_eq[rows]], rows[~is_eq[rows]]
            # the weights also as a full (n_eq, nv) C-contiguous matrix, made once: W * Je is then the
            # same products w_k * J_kj as w[:, None] * Je, without the broadcasting iterator (2x cheaper)
            w = weight[eq].copy()
            w_full = np.ascontiguousarray(np.broadcast_to(w[:, None], (len(eq), nv)))
            # a level without equalities has the constant H0 as its H: its trace (the QP's finiteness check) once
            trace = H0.trace() if not len(eq) else None
            self._levels.append((_rows_index(list(eq)), len(eq), _rows_index(list(ineq)), len(ineq),
                                 lv.posture, H0, w, w_full, trace))
        self.why_qp_python = ""
        self._native_ineq = False
        self._native, self.why_python = self._native_hierarchy()
        """the compiled closed form of the levels (None: the hierarchy runs in Python), and why not"""
        self.path = "python" if self._native is None else "native"
        self._native_posture = any(lv[4] for lv in self._levels)
        self._native_laws, self._targets, self.why_laws_python = (None, [], self.why_python) \
            if self._native is None else native_laws(self)
        """the compiled first-order laws, bounds and posture rate (one native call with the hierarchy),
        the laws' target steps that run before it in Python; or None and why the laws run in Python"""
        self._force_laws = any(law.force for law in self.laws)
        self._nv = task.nv

    def _native_hierarchy(self):
        """(the compiled levels of this plan, '') when the closed-form shortcut is on, and, unless the QPs
        are compiled too (``TASKSPEC_QP=native``: see ``qp_path``), the plan has neither inequality nor
        hard rows; else (None, why). The compiled hierarchy solves each level as the Python path does:
        the closed form where it is inside the bounds and inequalities (dependent holds split by an SVD
        as split_holds does), else, where the QPs are compiled, DAQP's and then piqp's QP in C++ (see
        src/qp_level.cpp). A tick it cannot finish so (a QP left to Python; a QP that fails on both:
        relaxation or fallback; non-finite data) runs again in Python."""
        use, why = native_wanted()
        if not use:  # no extension, or TASKSPEC_TICK=python: that is the reason, whatever the plan
            return None, why
        if not self._levels:
            return None, "no priority level"
        if not self.shortcut:
            return None, "control.shortcut = false"
        why_qp = native_qp(self.task.spec.control.solver)
        if why_qp:  # the QP ticks in Python: plans that need the QP as a rule stay there whole
            if any(lv[3] for lv in self._levels):
                return None, "inequality rows (they need the QP)"
            if self._hard_rows is not None or self._law_hard:
                return None, "hard rows (torque limits or hard collision rows: they need the QP)"
        rows = np.arange(self.task.n_rows)
        held = [] if self._posture_rows is None else np.nonzero(self._posture_rows.any(axis=0))[0].tolist()
        levels = [(rows[eq_rows].tolist() if n_eq else [], w, np.diagonal(H0).copy(), bool(with_posture),
                   held if with_posture else [], rows[in_rows].tolist() if n_in else [])
                  for eq_rows, n_eq, in_rows, n_in, with_posture, H0, w, _, _ in self._levels]
        native, why = native_hierarchy(levels, self.posture_diag, self._w_q, self.lm_damping)
        self.why_qp_python = why_qp
        native.set_qp(not why_qp)
        self._native_ineq = any(lv[3] for lv in self._levels)
        return native, why

    @property
    def qp_path(self) -> dict:
        """{'qp': 'native'} when the levels' QPs (a tick with an active bound or inequality) are solved in
        the compiled call too, else {'qp': 'python', 'why_qp_python': why}."""
        if self._native is not None and not self.why_qp_python:
            return {"qp": "native"}
        return {"qp": "python", "why_qp_python": self.why_qp_python or self.why_python}

    @property
    def laws_path(self) -> dict:
        """{'laws': 'native'} when the laws, bounds and posture rate run compiled with the hierarchy, else
        {'laws': 'python', 'why_laws_python': why}."""
        if self._native_laws is not None:
            return {"laws": "native"}
        return {"laws": "python", "why_laws_python": self.why_laws_python}

    def posture_rate(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        diff = pin.difference(self.task.model, q, self.task.q_rest)
        if self.order == 1:
            return self.posture_gain * diff
        return feedback(2, diff, 0.0, 0.0, qdot, self.posture_gain, self.posture_gain_d)

    def levels(self, ctx) -> list[LevelProblem]:
        """The QP of every level at this tick (after the laws ran)."""
        J = ctx.kin.J
        out = self.out
        posture_rate = None
        problems = []
        dot = np.dot  # the BLAS calls of `@` (bit-identical), with less call overhead
        for eq_rows, n_eq, in_rows, n_in, with_posture, H0, w, w_full, trace in self._levels:
            Je = None
            if n_eq:
                Je = J[eq_rows]
                WJ = w_full * Je
                H = dot(Je.T, WJ)
                H += H0  # = H0 + Je^T W Je (IEEE addition commutes: the same numbers, one array less)
                g = dot(WJ.T, out.rate[eq_rows])
                np.negative(g, g)
                if self.lm_damping:
                    ez = out.err_z[eq_rows]
                    # H's diagonal as a strided view of H (H[i, i] += ..., as H[diag_indices] += did)
                    diag = H.reshape(-1)[:: len(H) + 1]
                    diag += (self.lm_damping * float(dot(ez, w * ez))) * self._w_q
            else:
                H = H0  # never written to: the solvers copy what they factorise
                g = None
            if with_posture:
                if posture_rate is None:
                    posture_rate = self.posture_rate(ctx.q, ctx.qdot)
                if g is None:
                    g = -(self.posture_diag * posture_rate)
                else:
                    g -= self.posture_diag * posture_rate
            elif g is None:
                g = np.zeros(len(H))
            hold = Je
            if with_posture and self._posture_rows is not None:
                # a posture above other levels is held like any other row (lexicographic order)
                hold = self._posture_rows if Je is None else np.vstack((Je, self._posture_rows))
            if n_in:
                problems.append(LevelProblem(H, g, hold, J[in_rows], out.rate_lo[in_rows], out.rate_hi[in_rows],
                                             trace))
            else:
                problems.append(LevelProblem(H, g, hold, trace=trace))
        return problems

    def step(self, ctx) -> None:
        """Laws, levels, hierarchy: sets ctx.x, ctx.tau, ctx.status, ctx.flags.
        Never raises: a failure commands the mode's safe stop with status error."""
        try:
            if self._native_laws is not None:  # laws, bounds, posture and the levels in one native call
                if self._native_tick(ctx):
                    return
                lb, ub = self._native_bounds
                return self._python_hierarchy(ctx, lb, ub)
            order = self.order
            for law in self.laws:
                law.evaluate(ctx, order)
            if self._feedforward and ctx.zdot_u is not None:  # J_Z x = zdot_d + K_P e - J_u chi_hat'
                zu, out, eq, ineq = ctx.zdot_u, self.out, self._ff_eq, self._ff_ineq
                out.rate[eq] -= zu[eq]
                out.rate_lo[ineq] -= zu[ineq]
                out.rate_hi[ineq] -= zu[ineq]
            lb, ub = self.mode.bounds(ctx.q, ctx.qdot)
            if self._native is not None:  # the levels in one native call; a tick it hands back in Python below
                x = np.empty(self.task.nv)
                pr = self.posture_rate(ctx.q, ctx.qdot) if self._native_posture else None
                out = self.out
                lo, hi = (out.rate_lo, out.rate_hi) if self._native_ineq else (None, None)
                hard = self._hard(ctx)
                settled, flags = self._native.solve(ctx.kin.J, out.rate, out.err_z, lo, hi, pr, lb, ub, x,
                                                    *((None,) * 3 if hard is None else (hard.C, hard.l, hard.u)))
                if settled:
                    return self._finish(ctx, x, 0, flags)
                return self._python_hierarchy(ctx, lb, ub, hard)
            self._python_hierarchy(ctx, lb, ub)
        except Exception as e:  # the loop must survive anything: report, stand still
            self._failed(ctx, e)

    def _native_tick(self, ctx) -> bool:
        """The compiled tick after the targets (which run here, in Python): True if it settled the tick
        (the command is set); else the laws' rows and the bounds are in place for the Python QP."""
        t = ctx.t
        for targets in self._targets:
            targets(t)
        nl = self._native_laws
        lb = ub = pr = None
        if not nl.bounds:
            lb, ub = self.mode.bounds(ctx.q, ctx.qdot)
        if self._native_posture and not nl.posture:
            pr = self.posture_rate(ctx.q, ctx.qdot)
        x = np.empty(self._nv)
        settled, flags = self._native.tick(nl, t, ctx.kin.z, ctx.F_m if self._force_laws else None, ctx.q,
                                           ctx.zdot_u if self._feedforward else None, ctx.kin.J, pr, lb, ub, x)
        if settled:
            self._finish(ctx, x, 0, flags)
            return True
        self._native_bounds = (lb, ub) if lb is not None else nl.state()[:2]
        return False

    def _hard(self, ctx) -> HardRows | None:
        """This tick's hard rows: the mode's (torque limits) and the laws' (hard collision rows), or None."""
        if self._hold is not None:  # torque mode: the drives hold the measured contact forces
            self._hold(ctx.kin.J, ctx.F_m)
        hard = self._hard_rows(ctx.q, ctx.qdot) if self._hard_rows is not None else None
        if self._law_hard:
            hard = _stack_hard([hard] + [law.hard_rows(ctx) for law in self._law_hard])
        return hard

    def _python_hierarchy(self, ctx, lb, ub, hard=False) -> None:
        """The levels' QPs in Python (the reference path, and the ticks the compiled one hands over, with
        the hard rows it was given: ``hard``, False to make them here)."""
        try:
            if hard is False:
                hard = self._hard(ctx)
            x, status, flags = solve_raw(self.levels(ctx), lb, ub, self.backend, hard, self.shortcut)
            self._finish(ctx, x, status, flags)
        except Exception as e:  # the loop must survive anything: report, stand still
            self._failed(ctx, e)

    def _finish(self, ctx, x, status: int, flags: int) -> None:
        ctx.x = x
        if self._torque is not None:
            ctx.tau = self._torque(x)
        ctx.status = status
        ctx.flags |= flags
        if self._overload is not None:
            msg = self._overload()
            if msg is not None:
                ctx.status = int(Status.ERROR)
                ctx.message = msg

    def _failed(self, ctx, e: Exception) -> None:
        """The tick failed: the mode's safe stop, status error, the exception as the message."""
        ctx.x, ctx.tau = self.mode.stop(ctx.q, ctx.qdot), None
        ctx.status = int(Status.ERROR)
        ctx.message = f"{type(e).__name__}: {e}"
        if self._torque is not None:  # brake through the drives: tau = M qddot_stop + h, saturated
            try:
                if self._hold is not None and ctx.kin is not None:
                    self._hold(ctx.kin.J, ctx.F_m)
                self._hard_rows(ctx.q, ctx.qdot)
                tau = self._torque(ctx.x)
                ctx.tau = tau if np.isfinite(tau).all() else None
            except Exception:
                ctx.tau = None
