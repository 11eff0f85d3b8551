"""Specification analysis: what each priority level can still get, live.

:func:`analyze` looks at the stacked constraint Jacobian J_Z of a task at one
configuration (a :class:`Kinematics` already updated at q) and says, per
priority level (0 first):

- how many rows it has (equality rows; inequality rows counted apart, and
  analysed only when they are *active*, which needs the controller's
  :class:`RowTargets`);
- its **rank**: the number of new independent directions of joint velocity
  it fixes, i.e. the rank of its rows projected into the null space of every
  higher level's rows;
- which of its rows add no rank (**dependent**) and on what; a dependent row
  is **redundant** when it is compatible (its error is driven to zero anyway
  when the rows it depends on reach their targets) and **conflicting** when it
  is not (it can only be met as well as the rows it depends on allow);

and how many joint-space degrees of freedom are left for the posture:
``free_dof = nv - sum of the level ranks`` (the dimension of the joint-space
null space of all analysed rows; the posture is not counted, it *uses* them).

The maths
---------
Let A_p (m_p x nv) be the analysed rows of level p, and Z_p (nv x f_p) an
orthonormal basis of the null space of the rows of all levels above p
(Z_0 = I, f_0 = nv). The projected rows are P_p = A_p Z_p: what level p can
still act on. With the SVD P_p = U S W^T,

    rank_p  = #{ s_i > tol },        tol = rtol * sigma_ref,
    Z_{p+1} = Z_p W[:, rank_p:]      (the directions still free below p),

where sigma_ref is the largest singular value of all analysed rows of the
task (the 2-norm of the stacked J_Z): the tolerance is relative to the task
as a whole, so a level whose rows are all tiny compared with the rest
(e.g. a lever arm of a micrometre) counts as not moving the robot. Rows are
in their own units (m, rad per unit of joint velocity). rtol = 1e-6 counts
a singularity only very close to it: the planar 3R arm's x/y reach within
~1e-5 rad of stretched. An arm reaching for an unreachable point never gets
that close (the controller's damping holds it at ~3 mrad, sigma ratio 4e-4):
``sigma_min`` (each level's smallest counted singular value over sigma_ref)
says how close a level is to losing rank, and the summary calls a level
"nearly singular" below NEAR = 1e-3.

Which rows are dependent: the rows of a level are taken in task order
(equality rows, then active inequality rows) and row i is dependent when it
does not raise the rank of the rows before it, rank(P_p[:i+1]) =
rank(P_p[:i]) (singular values of a matrix never decrease when a row is
added, so the prefix ranks rise by 0 or 1 and the dependent rows number
exactly m_p - rank_p). So of two rows asking for the same direction the
later one in the file is named, and a lower level's row is named rather than
a higher one's. For a dependent row a_i the least-squares decomposition

    a_i = sum_k c_k a_k + sum_j w_j h_j

over the independent earlier rows a_k of its level and the rows h_j of the
levels above names what it depends on (the constraints whose coefficients
contribute more than 1e-6 |a_i|).

Compatibility is tested on the errors, to first order. Let e be the error
each row still has to make up (z_d - z, angles the short way; for a force row
its geometric equivalent (F_d - F_m) / (k sign); for an active inequality the
signed distance to its bound, 0 when it holds). The levels above, solved
lexicographically without weights, damping or limits, give a joint
displacement dq_<p (dq = sum_p Z_p P_p^+ (e_p - A_p dq_<p)). What level p
still has to make up is d = e_p - A_p dq_<p; it meets its independent rows
exactly, and then the dependent row i is left with

    rho_i = (d_i - sum_k c_k d_k) / sqrt(1 + sum_k c_k^2)      [m or rad]

(the higher rows are held at what they reached, so their part of a_i moves
by exactly what the higher levels moved it): the error along the unit
combination of the level's coordinates, (row i - sum_k c_k row k) / norm, that
the level cannot move (for conflict_priorities at convergence: how far the
tool's tail stays from its goal, 13 cm). |rho_i| <= etol: redundant; else
conflicting. For an active inequality row the test is one-sided: it conflicts
only when rho_i lies on the infeasible side of its bound. A higher level's
active bound is taken as held at its bound (a lower level moving away from
it, into the feasible side, may show as a conflict). The same computation on
the desired rates (``RowTargets.rate``; for an active inequality the allowed
rate nearest 0) gives ``rate_residual``: what this tick's QP cannot give the row
[m/s, rad/s, or per s^2 in second order]. Far from the targets a redundancy
through a non-linear coordinate (a distance and a position, say) can show as a
conflict until the errors shrink: the test is first order.

Without ``out`` there are no targets: dependent rows are reported as
``dependent`` (neither redundant nor conflicting) and inequality rows are
counted, not analysed. Joint limits (variable bounds) are not part of the
analysis.

Cost: one SVD per level; for a rank-deficient level one more per row (of
its prefixes) and one least-squares solve. Measured (2-core machine, median):
75 us for seam_following (nv 7), 170 us for conflict_priorities, 200 us for
Talos with both soles and both hands held (nv 38, 24 rows), 0.7-1 ms with a
6-row constraint duplicated at a lower level: fine at a few Hz beside the
simulation. :func:`analyze_at` simulates to a time t first. The result is a tree of frozen dataclasses with
``to_dict()`` (JSON-ready) and ``summary()``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..compile.task import CompiledTask, Level
from ..spec.relations import EQ
from ..spec.taskfile import load_task
from .simulation import Simulation

if TYPE_CHECKING:
    from ..control.kinematics import Kinematics
    from ..control.laws import RowTargets
    from ..spec.task import TaskSpec

RTOL = 1e-6
"""default rank tolerance, relative to the largest singular value of the stacked J_Z"""
ETOL = 1e-5
"""default compatibility tolerance on the first-order residual of a dependent row [m or rad]"""
ACTIVE_TOL = 1e-4
"""an inequality row is active when a bound of its rate interval is within this of 0 or beyond
(at gain K: within ACTIVE_TOL / K of its bound, or violated) [m/s, rad/s]"""
NEAR = 1e-3
"""a level whose smallest counted singular value is below NEAR times the task's largest is reported nearly
singular (the hierarchy holds directions below 1e-4 of the largest by a penalty rather than exactly)"""
COEF_TOL = 1e-6
"""a row contributes to a dependent row when |coefficient| |row| > COEF_TOL |dependent row|"""

REDUNDANT, CONFLICT, DEPENDENT = "redundant", "conflict", "dependent"


@dataclass(frozen=True, slots=True)
class DependentRow:
    """A row of a level that adds no rank."""

    constraint: str
    coord: str
    row: int
    """its index in the task's flat row order"""
    kind: str
    """'redundant' (compatible), 'conflict' (not), or 'dependent' (unknown: no targets given)"""
    on: tuple[str, ...]
    """the other constraints it depends on, levels above first; when it depends only on rows of its own
    constraint, those rows' labels ('reach.x')"""
    coefficients: dict[str, float]
    """row label -> c in a_i = sum c_k a_k (rows of its level and of the levels above)"""
    residual: float | None
    """first-order error it is left with when the rows it depends on meet theirs, along the unit combination
    of its level's coordinates that cannot move [m or rad]"""
    rate_residual: float | None
    """the same on this tick's desired rates"""
    inequality: bool = False
    limited_by: tuple[str, ...] = ()
    """the inequality constraints among ``on`` (a conflict with an active bound: that bound limits the row)"""

    @property
    def label(self) -> str:
        return f"{self.constraint}.{self.coord}"

    def to_dict(self) -> dict:
        return {"constraint": self.constraint, "coord": self.coord, "label": self.label, "row": self.row,
                "kind": self.kind, "on": list(self.on), "coefficients": dict(self.coefficients),
                "residual": self.residual, "rate_residual": self.rate_residual, "inequality": self.inequality,
                "limited_by": list(self.limited_by)}


@dataclass(frozen=True, slots=True)
class LevelAnalysis:
    """One priority level."""

    priority: int
    posture: bool
    """the posture (joint-space rest) is solved in this level"""
    constraints: tuple[str, ...]
    n_eq: int
    """equality rows"""
    n_ineq: int
    """inequality rows (all)"""
    n_active: int | None
    """active inequality rows, analysed with the equality rows (None: unknown, not analysed)"""
    rank: int
    """rank of the analysed rows projected into the null space of the levels above"""
    sigma_min: float | None
    """smallest singular value counted in ``rank``, relative to the task's largest (how near it is to losing one)"""
    dependent: tuple[DependentRow, ...]
    free_after: int
    """joint-space DOF left below this level"""
    sizes: tuple[int, ...] = ()
    """rows of each of ``constraints``"""

    @property
    def n_rows(self) -> int:
        """The analysed rows: equality rows and active inequality rows."""
        return self.n_eq + (self.n_active or 0)

    @property
    def redundant(self) -> tuple[DependentRow, ...]:
        return tuple(d for d in self.dependent if d.kind == REDUNDANT)

    @property
    def conflicts(self) -> tuple[DependentRow, ...]:
        return tuple(d for d in self.dependent if d.kind == CONFLICT)

    @property
    def posture_only(self) -> bool:
        return self.posture and not self.constraints

    def findings(self) -> list[str]:
        """'tail_to_goal.z conflicts with tip_at_target', one per group of rows of one constraint. A
        conflict with an active bound names the bound as what limits: 'arm_to_box limits tip_at_target'
        (the bound's row depends on the rows it stops), 'reach.z is limited by floor_clearance' (a
        lower-priority row depends on a bound above it)."""
        groups: dict[tuple, list[str]] = {}
        for d in self.dependent:
            groups.setdefault((d.constraint, d.kind, d.on, d.inequality, d.limited_by), []).append(d.coord)
        out = []
        size = dict(zip(self.constraints, self.sizes))
        for (name, kind, on, ineq, limited_by), coords in groups.items():
            if kind == CONFLICT and on and ineq:  # an active bound that the rows it depends on push against
                out.append(f"{name} limits {', '.join(on)}")
                continue
            many = len(coords) > 1
            if many and len(coords) == size.get(name):
                rows, many = f"{name} (all {len(coords)} rows)", False
            else:
                rows = ", ".join(f"{name}.{c}" for c in coords)
            if not on:
                out.append(f"{rows} {'are' if many else 'is'} moved by no joint here"
                           + (" (cannot be met)" if kind == CONFLICT else ""))
                continue
            if kind == CONFLICT and limited_by:
                others = [o for o in on if o not in limited_by]
                out.append(f"{rows} {'are' if many else 'is'} limited by {', '.join(limited_by)}"
                           + (f" and conflict{'' if many else 's'} with {', '.join(others)}" if others else ""))
                continue
            verb = {CONFLICT: "conflict" if many else "conflicts",
                    REDUNDANT: "are redundant" if many else "is redundant",
                    DEPENDENT: "depend" if many else "depends"}[kind]
            prep = "on" if kind == DEPENDENT else "with"
            out.append(f"{rows} {verb} {prep} {', '.join(on)}")
        return out

    def summary(self) -> str:
        if self.posture_only:
            return f"posture (level {self.priority}): {self.free_after_above} free DOF"
        rows = f"{self.n_eq} row{'s' if self.n_eq != 1 else ''}"
        if self.n_ineq:
            act = "not analysed" if self.n_active is None else f"{self.n_active} active"
            rows += f" + {self.n_ineq} inequality row{'s' if self.n_ineq != 1 else ''} ({act})"
        head = f"level {self.priority}{' (+ posture)' if self.posture else ''}: {rows}, rank {self.rank}"
        if self.sigma_min is not None and self.sigma_min < NEAR:
            head += f" (nearly singular, sigma_min {self.sigma_min:.0e})"
        f = self.findings()
        return head + (": " + "; ".join(f) if f else "")

    @property
    def free_after_above(self) -> int:
        """For a posture-only level: the DOF it has (it fixes none)."""
        return self.free_after + self.rank

    def meaning(self) -> str:
        """What :meth:`summary` means, in one line."""
        if self.posture_only:
            n = self.free_after_above
            return (f"the rest posture steers the {n} joint-space direction{'s' if n != 1 else ''} "
                    f"no constraint fixes" if n else "the constraints fix every joint: the posture has no effect")
        parts = []
        if self.sigma_min is not None and self.sigma_min < NEAR:
            parts.append(f"nearly singular: the weakest direction it fixes has sigma_min {self.sigma_min:.1e} of the "
                         f"task's largest (large joint velocities for small moves)")
        if not self.dependent:
            parts.append("every row independent of the levels above: each can be met exactly (within joint limits)"
                         if self.n_rows else "nothing to analyse")
        for d in self.conflicts:
            parts.append(_conflict_meaning(d, self.constraints))
        for d in self.redundant:
            parts.append(f"{d.label} asks again what {', '.join(d.on)} fix{'es' if len(d.on) == 1 else ''}, "
                         f"consistently: met, but it takes no DOF" if d.on else
                         f"{d.label} is moved by no joint here, and needs no motion")
        for d in self.dependent:
            if d.kind == DEPENDENT:
                parts.append(f"{d.label} adds no direction (compatibility unknown without targets)")
        return "; ".join(parts)

    def to_dict(self) -> dict:
        return {"priority": self.priority, "posture": self.posture, "constraints": list(self.constraints),
                "n_rows": self.n_rows, "n_eq": self.n_eq, "n_ineq": self.n_ineq, "n_active": self.n_active,
                "rank": self.rank, "sigma_min": self.sigma_min, "free_after": self.free_after,
                "sizes": list(self.sizes), "dependent": [d.to_dict() for d in self.dependent],
                "summary": self.summary()}


@dataclass(frozen=True, slots=True)
class SpecAnalysis:
    """The whole task at one configuration."""

    task: str
    nv: int
    levels: tuple[LevelAnalysis, ...]
    rank: int
    """rank of all analysed rows of all levels (the posture excluded)"""
    free_dof: int
    """nv - rank: the dimension of the joint-space null space of every analysed row"""
    posture_priority: int
    sigma_ref: float
    """largest singular value of the stacked analysed rows (the rank tolerance is rtol times this)"""
    rtol: float
    etol: float
    targets: bool
    """compatibility was tested (RowTargets given)"""
    chart_singular: bool
    """some row is at a singular point of its chart (e.g. Euler angles at beta = +-pi/2)"""
    t: float | None = None
    elapsed_us: float = field(default=0.0, compare=False)

    @property
    def conflicts(self) -> tuple[DependentRow, ...]:
        return tuple(d for lv in self.levels for d in lv.conflicts)

    @property
    def redundant(self) -> tuple[DependentRow, ...]:
        return tuple(d for lv in self.levels for d in lv.redundant)

    def level(self, priority: int) -> LevelAnalysis:
        """The analysis of priority level ``priority`` (KeyError if the task has none)."""
        for lv in self.levels:
            if lv.priority == priority:
                return lv
        raise KeyError(priority)

    def signature(self) -> tuple:
        """What the status line reports, as a hashable value: compare two analyses' signatures to tell
        whether something changed (ranks, dependent rows and their kinds, free DOF)."""
        return (self.free_dof, tuple((lv.priority, lv.n_rows, lv.rank,
                                      tuple((d.row, d.kind, d.on) for d in lv.dependent)) for lv in self.levels))

    def notices(self) -> list[str]:
        """The summary lines worth a status line: levels with dependent rows or nearly singular."""
        return [lv.summary() for lv in self.levels
                if lv.dependent or (lv.sigma_min is not None and lv.sigma_min < NEAR)]

    def lines(self) -> list[str]:
        """:meth:`summary` as a list."""
        out = [lv.summary() for lv in self.levels]
        out.append(f"free: {self.free_dof} of {self.nv} DOF (rank {self.rank})")
        return out

    def summary(self) -> str:
        """One line per level, then the free DOF."""
        return "\n".join(self.lines())

    def meanings(self) -> list[str]:
        """One line per line of :meth:`summary`: what it means."""
        out = [lv.meaning() for lv in self.levels]
        n = self.free_dof
        out.append(f"{n} joint-space direction{'s' if n != 1 else ''} left for the posture (redundancy)"
                   if n else "no redundancy left: the constraints determine the joint velocity")
        return out

    def to_dict(self) -> dict:
        """The analysis as JSON-ready data (``taskspec analyze --json``)."""
        return {"task": self.task, "t": self.t, "nv": self.nv, "rank": self.rank, "free_dof": self.free_dof,
                "posture_priority": self.posture_priority, "sigma_ref": self.sigma_ref, "rtol": self.rtol,
                "etol": self.etol, "targets": self.targets, "chart_singular": self.chart_singular,
                "levels": [lv.to_dict() for lv in self.levels],
                "conflicts": [d.label for d in self.conflicts], "redundant": [d.label for d in self.redundant],
                "summary": self.lines(), "elapsed_us": self.elapsed_us}


def _conflict_meaning(d: DependentRow, level_constraints: tuple[str, ...]) -> str:
    res = f"first-order residual {d.residual:.3g}"
    if not d.on:
        return f"{d.label} cannot be met: no joint moves it here ({res})"
    if all(o.startswith(d.constraint + ".") for o in d.on):
        return (f"{d.label} moves only together with {', '.join(d.on)} here (a singular configuration): "
                f"the error along that combination cannot be reduced now ({res})")
    if d.inequality:
        return (f"{d.constraint} is at its bound and {', '.join(d.on)} would take it past: the bound holds, "
                f"{', '.join(d.on)} stops short ({res})")
    if d.limited_by:
        return f"{d.label} cannot be met: {', '.join(d.limited_by)} is at its bound in the way ({res})"
    if all(o in level_constraints for o in d.on):
        return f"{d.label} and {', '.join(d.on)} ask for the same direction differently: a weighted compromise ({res})"
    return f"{d.label} cannot be met: it is only as good as {', '.join(d.on)} allows ({res})"


def _rank(s: np.ndarray, tol: float) -> int:
    return int(np.count_nonzero(s > tol))


class _Tick:
    """What :func:`analyze` reads of a tick, once: J_Z, each row's coordinate and relation, and (with
    the controller's targets) the errors, equality rates and inequality rate bounds."""

    def __init__(self, task: CompiledTask, kin: Kinematics, out: RowTargets | None):
        self.J = np.array(kin.J, dtype=float)
        self.coord_of = np.empty(task.n_rows, dtype=object)
        self.is_eq = np.zeros(task.n_rows, dtype=bool)
        for c in task.constraints:
            self.coord_of[c.rows] = c.coords
            self.is_eq[c.rows] = c.relation == EQ
        self.known = out is not None
        if self.known:
            self.err_z, self.err = np.array(out.err_z, dtype=float), np.array(out.err, dtype=float)
            self.rate = np.array(out.rate, dtype=float)
            self.lo, self.hi = np.array(out.rate_lo, dtype=float), np.array(out.rate_hi, dtype=float)

    def rows(self, lv: Level, active_tol: float) -> tuple[list[int], list[int], list[int], dict[int, int]]:
        """(equality rows, inequality rows, the active inequalities, their side: 1 lower, -1 upper, 0 both)."""
        eq = [int(r) for r in lv.rows if self.is_eq[r]]
        ineq = [int(r) for r in lv.rows if not self.is_eq[r]]
        active: list[int] = []
        side: dict[int, int] = {}
        if self.known:
            for r in ineq:
                at_lo, at_hi = self.lo[r] > -active_tol, self.hi[r] < active_tol
                if at_lo or at_hi:
                    active.append(r)
                    side[r] = 0 if (at_lo and at_hi) else (1 if at_lo else -1)
        return eq, ineq, active, side

    def targets(self, eq: list[int], active: list[int], side: dict[int, int]) -> np.ndarray:
        """Columns (error to make up, desired rate) of the analysed rows (zeros without the targets)."""
        if not self.known:
            return np.zeros((len(eq) + len(active), 2))
        e = [-self.err_z[r] for r in eq]
        v = [self.rate[r] for r in eq]
        for r in active:
            e.append(side[r] * self.err[r] if side[r] else 0.0)  # violated: move back by the violation
            v.append(float(np.clip(0.0, self.lo[r], self.hi[r])))
        return np.column_stack((np.array(e), np.array(v)))


def _independent(P: np.ndarray, tol: float) -> tuple[list[int], list[int]]:
    """The rows of P that add to the rank of the rows before them, and the others."""
    indep, dep, prev = [], [], 0
    for i in range(len(P)):
        ri = _rank(np.linalg.svd(P[: i + 1], compute_uv=False), tol)
        if ri > prev:
            indep.append(i)
            prev = ri
        else:
            dep.append(i)
    return indep, dep


class _Walk:
    """Down the levels: Z spans the joint directions still free, dq what the levels above already
    command (columns: errors, rates), ``higher`` their analysed rows, ``total`` their rank."""

    def __init__(self, task: CompiledTask, tick: _Tick, tol: float, sigma_ref: float, etol: float):
        nv = task.nv
        self.task, self.tick, self.tol, self.sigma_ref, self.etol = task, tick, tol, sigma_ref, etol
        self.Z, self.dq = np.eye(nv), np.zeros((nv, 2))
        self.higher: list[int] = []
        self.total = 0

    def level(self, lv: Level, eq, ineq, active, side) -> LevelAnalysis:
        task, tick, J = self.task, self.tick, self.tick.J
        cons, rc = task.constraints, task.row_constraint
        rows = eq + active
        m = len(rows)
        members = [cons[j] for j in dict.fromkeys(int(x) for x in rc[lv.rows])]
        dependent: list[DependentRow] = []
        rank, smin = 0, None
        d_known = None
        if m:
            d = tick.targets(eq, active, side) - J[rows] @ self.dq  # what this level still has to make up
            d_known = d if tick.known else None
        if m and self.Z.shape[1]:
            P = J[rows] @ self.Z
            U, S, Wt = np.linalg.svd(P, full_matrices=True)
            rank = _rank(S, self.tol)
            if rank:
                smin = float(S[rank - 1] / self.sigma_ref)
            if rank < m:
                indep, dep = _independent(P, self.tol)
                dependent = _dependents(J, rows, dep, indep, self.higher, d_known, side, self.etol, cons, rc,
                                        tick.coord_of)
            if rank:
                self.dq = self.dq + self.Z @ (Wt[:rank].T @ ((U[:, :rank].T @ d) / S[:rank, None]))
            self.Z = self.Z @ Wt[rank:].T
        elif m:  # nothing left to move: every row is dependent on the levels above
            dependent = _dependents(J, rows, list(range(m)), [], self.higher, d_known, side, self.etol, cons, rc,
                                    tick.coord_of)
        self.total += rank
        self.higher.extend(rows)
        return LevelAnalysis(lv.priority, lv.posture, tuple(c.name for c in members), len(eq), len(ineq),
                             len(active) if tick.known else None, rank, smin, tuple(dependent), task.nv - self.total,
                             tuple(len(c.coords) for c in members))


def analyze(task: CompiledTask, kin: Kinematics, *, rtol: float = RTOL, out: RowTargets | None = None,
            etol: float = ETOL, active_tol: float = ACTIVE_TOL, t: float | None = None,
            levels: Sequence[Level] | None = None) -> SpecAnalysis:
    """Analyse ``task`` at the configuration ``kin`` was last updated at (see the module docstring).

    ``out``: the controller's :class:`RowTargets` of the same tick (``Simulation.qp.out`` after a
    step): with it, active inequalities are analysed and dependent rows are classified redundant or
    conflicting. ``t`` is only recorded. Reads kin.J, kin.z and ``out`` once, at the start (call it
    between ticks: from the simulation's thread, or under the lock that guards its steps). ``levels``:
    the priority levels to analyse (default ``task.levels``; a plan that activates a subset of the
    constraints, e.g. a task phase, passes its own: each level's rows name its constraints)."""
    t0 = time.perf_counter()
    tick = _Tick(task, kin, out)
    levels_in = task.levels if levels is None else levels
    plans = [(lv, *tick.rows(lv, active_tol)) for lv in levels_in]
    analysed = [r for _, eq, _, act, _ in plans for r in eq + act]
    sigma_ref = float(np.linalg.norm(tick.J[analysed], 2)) if analysed else 0.0
    walk = _Walk(task, tick, rtol * sigma_ref, sigma_ref, etol)
    result = [walk.level(*plan) for plan in plans]
    posture_priority = next((lv.priority for lv in levels_in if lv.posture), -1)
    nv = task.nv
    return SpecAnalysis(task.spec.name, nv, tuple(result), walk.total, nv - walk.total, posture_priority, sigma_ref,
                        rtol, etol, out is not None, bool(kin.singular), t, (time.perf_counter() - t0) * 1e6)


def _dependents(J, rows, dep, indep, higher, d, side, etol, cons, rc, coord_of) -> list[DependentRow]:
    """The dependent rows rows[i], i in ``dep``, of a level: what each depends on (one least-squares solve
    over the level's independent rows and the rows above), and whether it is compatible (``d``: what the
    level still has to make up, errors and rates; None: unknown)."""
    basis = [rows[k] for k in indep] + higher
    ni = len(indep)
    inequality_names = {c.name for c in cons if c.relation != EQ}
    if basis:
        B = J[basis]
        coef = np.linalg.lstsq(B.T, J[[rows[i] for i in dep]].T, rcond=None)[0]  # (len(basis), len(dep))
        contrib = np.abs(coef) * np.linalg.norm(B, axis=1)[:, None]
        # levels above first, then this level
        order = list(range(ni, len(basis))) + list(range(ni))
        labels = [f"{cons[rc[rr]].name}.{coord_of[rr]}" for rr in basis]
    out = []
    for j, i in enumerate(dep):
        r = rows[i]
        name, coord = cons[rc[r]].name, str(coord_of[r])
        na = float(np.linalg.norm(J[r]))
        coefficients: dict[str, float] = {}
        on_other: list[str] = []
        on_own: list[str] = []
        c_level = np.zeros(ni)
        if basis and na > 0.0:
            c_level = coef[:ni, j]
            for k in order:
                if contrib[k, j] <= COEF_TOL * na:
                    continue
                other = cons[rc[basis[k]]].name
                coefficients[labels[k]] = float(coef[k, j])
                if other == name:
                    on_own.append(labels[k])
                elif other not in on_other:
                    on_other.append(other)
        on = tuple(on_other) if on_other else tuple(on_own)
        s = side.get(r)
        if d is None:
            out.append(DependentRow(name, coord, int(r), DEPENDENT, on, coefficients, None, None, s is not None))
            continue
        res = (d[i] - c_level @ d[indep]) / math.sqrt(1.0 + float(c_level @ c_level)) if ni else d[i]
        rho, rho_rate = float(res[0]), float(res[1])
        if s is None or s == 0:  # an equality (or a degenerate range): two-sided
            bad = abs(rho) > etol
        else:  # an active bound: it conflicts only if what is left is on the infeasible side
            bad = s * rho > etol
        limited = tuple(o for o in on_other if o in inequality_names) if bad else ()
        out.append(DependentRow(name, coord, int(r), CONFLICT if bad else REDUNDANT, on, coefficients, rho,
                                rho_rate, s is not None, limited))
    return out


def analyze_simulation(sim: Simulation, **kw) -> SpecAnalysis:
    """:func:`analyze` of a running :class:`Simulation` at its last tick (its kinematics and the controller's
    targets of that tick; in a task with phases, the constraints, priorities and levels of the phase that
    commands the next tick: a constraint no phase activates is not analysed). Before its first tick, a private copy takes one tick from the same state, so the
    targets are known (the simulation itself is not touched). Call it between steps."""
    if sim.n == 0:
        other = Simulation(sim.task)
        other.reset(sim.q)
        other.step()
        sim = other
        t = 0.0
    else:
        t = (sim.n - 1) * sim.task.dt
    return analyze(sim.task, sim.kin, out=sim.qp.out, t=t, levels=sim.qp.task.levels, **kw)


def analyze_at(spec_or_task: TaskSpec | CompiledTask | str | Path, t: float | None = None, **kw) -> SpecAnalysis:
    """Simulate the task (a spec, a compiled task or a file path) from its initial state to time ``t``
    (default 0: the initial configuration) and :func:`analyze` it there, with the targets of the tick at t
    (t is rounded to a whole number of ticks). Raises :class:`TaskError` for an invalid task, ValueError
    for a negative or non-finite t."""
    t = 0.0 if t is None else float(t)
    if not math.isfinite(t) or t < 0.0:
        raise ValueError(f"t must be a finite time >= 0 (got {t})")
    if isinstance(spec_or_task, (str, Path)):
        spec_or_task = load_task(spec_or_task)
    sim = Simulation(spec_or_task)
    n = int(round(t / sim.task.dt))
    for _ in range(n + 1):  # the last tick is the one at n dt: its kinematics and targets are analysed
        sim.step()
    return analyze(sim.task, sim.kin, out=sim.qp.out, t=n * sim.task.dt, levels=sim.qp.task.levels, **kw)


__all__ = ["ACTIVE_TOL", "CONFLICT", "DEPENDENT", "DependentRow", "ETOL", "LevelAnalysis", "NEAR", "REDUNDANT", "RTOL",
           "SpecAnalysis", "analyze", "analyze_at", "analyze_simulation"]
